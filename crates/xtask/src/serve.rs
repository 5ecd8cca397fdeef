//! `cargo xtask serve`: a small static file server for the playground (`www/`), with the
//! MIME types browsers insist on (`application/wasm` for streaming compilation, a
//! JavaScript type for module workers) and the two headers that make the page
//! cross-origin isolated, which "Connect a board" needs for its `SharedArrayBuffer`
//! (web/src/board.rs). The end-to-end tests use it too.

use std::io::{BufRead, BufReader, Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::path::{Component, Path, PathBuf};
use std::thread;
use std::time::Duration;

use anyhow::{Context, Result};

use crate::setup;
use crate::web::{self, PAGE_DIR};

/// The port `cargo xtask serve` listens on unless told otherwise.
pub const DEFAULT_PORT: u16 = 8080;

/// Sets up, builds the wasm package in release, and serves the page until stopped.
pub fn serve(port: u16) -> Result<()> {
    let toolchain = setup::setup().context("setup failed")?;
    web::build(toolchain.wasm_mode()?)?;
    let server = Server::start(Path::new(PAGE_DIR), &format!("127.0.0.1:{port}"))?;
    println!("serving the playground at {} (Ctrl-C stops)", server.url());
    loop {
        thread::park();
    }
}

/// A server running on its own thread for as long as the process lives.
pub struct Server {
    address: SocketAddr,
}

impl Server {
    /// Binds `address` (port 0 picks a free one) and serves the files under `root`.
    pub fn start(root: &Path, address: &str) -> Result<Server> {
        let listener = TcpListener::bind(address).with_context(|| {
            format!("cannot listen on {address}; is another server using the port? (`--port` picks another)")
        })?;
        let address = listener.local_addr().context("cannot read the listening address")?;
        let root = root.canonicalize().with_context(|| format!("cannot find the page folder {}", root.display()))?;
        thread::spawn(move || {
            for stream in listener.incoming().flatten() {
                let root = root.clone();
                thread::spawn(move || {
                    // A client that goes away mid-request is its own business.
                    let _ = handle(&root, stream);
                });
            }
        });
        Ok(Server { address })
    }

    /// The page's address, e.g. `http://127.0.0.1:8080/`.
    pub fn url(&self) -> String {
        format!("http://{}/", self.address)
    }
}

/// Answers the requests of one connection (keep-alive until the client closes).
fn handle(root: &Path, stream: TcpStream) -> std::io::Result<()> {
    stream.set_read_timeout(Some(Duration::from_secs(30)))?;
    let mut reader = BufReader::new(stream.try_clone()?);
    let mut stream = stream;
    loop {
        let mut request_line = String::new();
        if reader.read_line(&mut request_line)? == 0 {
            return Ok(());
        }
        let mut content_length = 0usize;
        loop {
            let mut header = String::new();
            if reader.read_line(&mut header)? == 0 || header == "\r\n" || header == "\n" {
                break;
            }
            if let Some((name, value)) = header.split_once(':')
                && name.eq_ignore_ascii_case("content-length")
            {
                content_length = value.trim().parse().unwrap_or(0);
            }
        }
        // Bodies are not used, but must be read past to reach the next request.
        std::io::copy(&mut (&mut reader).take(content_length as u64), &mut std::io::sink())?;
        let mut words = request_line.split_whitespace();
        let (method, target) = (words.next().unwrap_or(""), words.next().unwrap_or("/"));
        let response = respond(root, method, target);
        stream.write_all(&response)?;
    }
}

/// The whole HTTP response to one request.
fn respond(root: &Path, method: &str, target: &str) -> Vec<u8> {
    if method != "GET" && method != "HEAD" {
        return response(405, "text/plain; charset=utf-8", b"only GET and HEAD are served\n", method == "HEAD");
    }
    let Some(path) = file_path(root, target) else {
        return response(404, "text/plain; charset=utf-8", b"not found\n", method == "HEAD");
    };
    match std::fs::read(&path) {
        Ok(body) => response(200, mime_type(&path), &body, method == "HEAD"),
        Err(_) => response(404, "text/plain; charset=utf-8", b"not found\n", method == "HEAD"),
    }
}

/// The file a request target names under `root`: the query and fragment dropped,
/// `/` meaning `index.html`, and anything that climbs out of `root` refused.
fn file_path(root: &Path, target: &str) -> Option<PathBuf> {
    let path = target.split(['?', '#']).next().unwrap_or("/");
    let relative = Path::new(path.trim_start_matches('/'));
    if relative.components().any(|c| !matches!(c, Component::Normal(_))) {
        return None;
    }
    let full = root.join(relative);
    let full = if path.ends_with('/') || full.is_dir() { full.join("index.html") } else { full };
    full.is_file().then_some(full)
}

/// The Content-Type of a served file.
fn mime_type(path: &Path) -> &'static str {
    match path.extension().and_then(|e| e.to_str()).unwrap_or("") {
        "html" => "text/html; charset=utf-8",
        "js" | "mjs" => "text/javascript; charset=utf-8",
        "css" => "text/css; charset=utf-8",
        "wasm" => "application/wasm",
        "json" => "application/json",
        "png" => "image/png",
        "svg" => "image/svg+xml",
        "ico" => "image/x-icon",
        "toml" | "txt" | "md" => "text/plain; charset=utf-8",
        _ => "application/octet-stream",
    }
}

fn response(status: u16, content_type: &str, body: &[u8], head_only: bool) -> Vec<u8> {
    let reason = match status {
        200 => "OK",
        404 => "Not Found",
        _ => "Method Not Allowed",
    };
    // No caching: a rebuilt wasm package must never meet a stale page script. The
    // page loads nothing from other origins, so it can be cross-origin isolated.
    let mut out = format!(
        "HTTP/1.1 {status} {reason}\r\nContent-Type: {content_type}\r\nContent-Length: {}\r\n\
         Cache-Control: no-cache\r\nX-Content-Type-Options: nosniff\r\n\
         Cross-Origin-Opener-Policy: same-origin\r\nCross-Origin-Embedder-Policy: require-corp\r\n\r\n",
        body.len()
    )
    .into_bytes();
    if !head_only {
        out.extend_from_slice(body);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn page_root() -> PathBuf {
        let root = std::env::temp_dir().join(format!("quadftc-serve-test-{}", std::process::id()));
        std::fs::create_dir_all(root.join("pkg")).unwrap();
        std::fs::write(root.join("index.html"), "<!doctype html>").unwrap();
        std::fs::write(root.join("pkg/app_bg.wasm"), [0u8, 97, 115, 109]).unwrap();
        root
    }

    fn get(server: &Server, target: &str) -> String {
        let mut stream = TcpStream::connect(server.address).unwrap();
        write!(stream, "GET {target} HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n").unwrap();
        stream.shutdown(std::net::Shutdown::Write).unwrap();
        let mut reply = Vec::new();
        stream.read_to_end(&mut reply).unwrap();
        String::from_utf8_lossy(&reply).into_owned()
    }

    #[test]
    fn serves_the_page_wasm_with_its_type_and_refuses_escapes() {
        let server = Server::start(&page_root(), "127.0.0.1:0").unwrap();
        let index = get(&server, "/?x=1#v1.abc");
        assert!(index.starts_with("HTTP/1.1 200 OK") && index.contains("text/html"), "{index}");
        let wasm = get(&server, "/pkg/app_bg.wasm");
        assert!(wasm.contains("Content-Type: application/wasm") && wasm.contains("Content-Length: 4"), "{wasm}");
        // Cross-origin isolated, for the SharedArrayBuffer of "Connect a board".
        assert!(index.contains("Cross-Origin-Opener-Policy: same-origin"), "{index}");
        assert!(index.contains("Cross-Origin-Embedder-Policy: require-corp"), "{index}");
        assert!(get(&server, "/../Cargo.toml").starts_with("HTTP/1.1 404"));
        assert!(get(&server, "/missing.js").starts_with("HTTP/1.1 404"));
    }

    #[test]
    fn module_scripts_get_a_javascript_type() {
        assert_eq!(mime_type(Path::new("worker.js")), "text/javascript; charset=utf-8");
        assert_eq!(mime_type(Path::new("x.wasm")), "application/wasm");
    }
}
