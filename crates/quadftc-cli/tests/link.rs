//! `quadftc link` as a user meets it: the share link of a preset or a file,
//! read back with `--decode`, and one clear line for each kind of damaged link.

mod common;

use common::{TempFile, quadftc, stderr, stdout};

/// The link `quadftc link ARGS` prints, checking it printed exactly one line.
fn link(args: &[&str]) -> String {
    let output = quadftc(&[&["link"], args].concat());
    assert!(output.status.success(), "{args:?}: {}", stderr(&output));
    let text = stdout(&output);
    assert_eq!(text.lines().count(), 1, "{text}");
    text.trim_end().to_string()
}

/// The scenario TOML `quadftc link --decode LINK` prints.
fn decoded(link: &str) -> String {
    let output = quadftc(&["link", "--decode", link]);
    assert!(output.status.success(), "{link}: {}", stderr(&output));
    stdout(&output)
}

/// The one `error:` line `quadftc link --decode LINK` refuses `link` with.
fn refused(link: &str) -> String {
    let output = quadftc(&["link", "--decode", link]);
    assert_eq!(output.status.code(), Some(2), "{link} was accepted");
    let message = stderr(&output);
    assert_eq!(message.lines().count(), 1, "not one line:\n{message}");
    assert!(message.starts_with("error: share link: "), "{message}");
    message
}

/// Byte offset of the middle of the data in a link's `v1.<data>.<check>`
/// fragment.
fn middle_of_data(link: &str) -> usize {
    let start = link.find("#v1.").expect("a v1 fragment") + "#v1.".len();
    let end = link.rfind('.').expect("a check");
    (start + end) / 2
}

#[test]
fn every_preset_link_decodes_to_the_shown_preset() {
    for preset in quadftc_sim::PRESETS {
        let url = link(&["--preset", preset.name]);
        assert!(url.starts_with("http://127.0.0.1:8080/#v1."), "{url}");
        let shown = quadftc(&["presets", "--show", preset.name]);
        assert_eq!(decoded(&url), stdout(&shown), "{}", preset.name);
    }
}

#[test]
fn the_bare_fragment_decodes_too() {
    let url = link(&["--preset", "paper-fig6"]);
    let fragment = url.split_once('#').expect("fragment").1;
    assert_eq!(decoded(fragment), decoded(&format!(" #{fragment}\n")));
}

#[test]
fn a_tampered_character_is_refused_by_the_checksum() {
    let url = link(&["--preset", "paper-fig6"]);
    // Swap one data character for another of the alphabet, halfway through.
    let at = middle_of_data(&url);
    let swapped = if &url[at..=at] == "A" { "B" } else { "A" };
    let tampered = format!("{}{swapped}{}", &url[..at], &url[at + 1..]);
    let message = refused(&tampered);
    assert!(message.contains("check does not match") && message.contains("altered"), "{message}");
}

#[test]
fn a_cut_link_is_refused() {
    let url = link(&["--preset", "paper-fig6"]);
    // Cut inside the check: the check no longer matches.
    let message = refused(&url[..url.len() - 3]);
    assert!(message.contains("altered or cut short"), "{message}");
    // Cut inside the data: the check is gone altogether.
    let message = refused(&url[..middle_of_data(&url)]);
    assert!(message.contains("2 dot-separated part(s)") && message.contains("cut short"), "{message}");
    // Cut before the fragment.
    let message = refused(url.split_once('#').expect("fragment").0);
    assert!(message.contains("no scenario"), "{message}");
}

#[test]
fn an_unknown_version_is_refused_naming_both_versions() {
    let url = link(&["--preset", "hover"]).replace("#v1.", "#v7.");
    let message = refused(&url);
    assert!(message.contains("v7") && message.contains("understands v1 only"), "{message}");
}

#[test]
fn bad_base64_names_the_character() {
    let url = link(&["--preset", "hover"]).replacen("#v1.", "#v1.ab*", 1);
    let message = refused(&url);
    assert!(message.contains("not valid base64url at character 3"), "{message}");
}

#[test]
fn a_file_links_like_the_scenario_it_holds() {
    let toml = TempFile::new("tilted.toml", "duration_s = 2.5\nseed = 9\n[initial]\neuler_rad = [0.1, 0.0, 0.3]\n");
    let toml_link = link(&[toml.path()]);
    let scenario = quadftc_sim::Scenario::from_toml_str(&decoded(&toml_link)).expect("decoded TOML");
    assert_eq!((scenario.duration_s, scenario.seed, scenario.initial.euler_rad), (2.5, 9, [0.1, 0.0, 0.3]));
    // The same scenario as JSON gives the same link: the link holds the
    // whole scenario, not the file's text.
    let json = TempFile::new("tilted.json", &scenario.to_json_string());
    assert_eq!(link(&[json.path()]), toml_link);
}

#[test]
fn base_replaces_an_existing_fragment() {
    let url = link(&["--preset", "hover", "--base", "https://example.invalid/play/?x=1#v1.old.00000000"]);
    assert!(url.starts_with("https://example.invalid/play/?x=1#v1."), "{url}");
    assert_eq!(url.matches('#').count(), 1, "{url}");
    assert_eq!(url.split_once('#').map(|(_, f)| f), link(&["--preset", "hover"]).split_once('#').map(|(_, f)| f));
}

#[test]
fn input_errors_follow_the_cli_convention() {
    let output = quadftc(&["link", "/nonexistent/scenario.toml"]);
    assert_eq!(output.status.code(), Some(2));
    assert_eq!(stderr(&output).lines().count(), 1, "{}", stderr(&output));
    assert!(stderr(&output).contains("cannot read /nonexistent/scenario.toml"), "{}", stderr(&output));
    let output = quadftc(&["link", "--preset", "paper-fig99"]);
    assert_eq!(output.status.code(), Some(2));
    assert!(stderr(&output).starts_with("error: no preset named `paper-fig99`"), "{}", stderr(&output));
}
