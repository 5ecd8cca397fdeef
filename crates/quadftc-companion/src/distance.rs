//! The exact Euclidean distance transform of Felzenszwalb and Huttenlocher
//! ("Distance Transforms of Sampled Functions", Theory of Computing 8,
//! 2012): for every pixel, the squared distance in pixels to the nearest
//! pixel of a mask, in two passes of the 1-D lower envelope of parabolas.
//! Linear in the pixel count, so a 64 × 64 frame costs microseconds.

use alloc::vec;
use alloc::vec::Vec;

/// Stands for "no mask pixel on this line" in the squared distances.
const FAR: f64 = 1e20;

/// The 1-D transform of `f` (0 on the mask, [`FAR`] elsewhere) into `out`.
fn transform_line(f: &[f64], out: &mut [f64], vertices: &mut [usize], bounds: &mut [f64]) {
    let n = f.len();
    if n == 0 {
        return;
    }
    let mut k = 0usize;
    vertices[0] = 0;
    bounds[0] = -FAR;
    bounds[1] = FAR;
    let intersection = |q: usize, p: usize| {
        let (q_f, p_f) = (q as f64, p as f64);
        ((f[q] + q_f * q_f) - (f[p] + p_f * p_f)) / (2.0 * (q_f - p_f))
    };
    for q in 1..n {
        let mut s = intersection(q, vertices[k]);
        while k > 0 && s <= bounds[k] {
            k -= 1;
            s = intersection(q, vertices[k]);
        }
        k += 1;
        vertices[k] = q;
        bounds[k] = s;
        bounds[k + 1] = FAR;
    }
    k = 0;
    for (q, slot) in out.iter_mut().enumerate() {
        while bounds[k + 1] < q as f64 {
            k += 1;
        }
        let d = q as f64 - vertices[k] as f64;
        *slot = d * d + f[vertices[k]];
    }
}

/// Squared distance `[px²]` from every pixel of a `width` × `height` grid to
/// the nearest pixel where `mask` is true (row-major); about 1e20
/// everywhere when the mask is empty.
pub fn squared_distance_px2(mask: &[bool], width: usize, height: usize) -> Vec<f64> {
    let n = width.max(height);
    let (mut line, mut out) = (vec![0.0; n], vec![0.0; n]);
    let (mut vertices, mut bounds) = (vec![0usize; n], vec![0.0; n + 1]);
    let mut grid: Vec<f64> = mask.iter().map(|&m| if m { 0.0 } else { FAR }).collect();
    grid.resize(width * height, FAR);
    for col in 0..width {
        for row in 0..height {
            line[row] = grid[row * width + col];
        }
        transform_line(&line[..height], &mut out[..height], &mut vertices, &mut bounds);
        for row in 0..height {
            grid[row * width + col] = out[row];
        }
    }
    for row in 0..height {
        let cells = &mut grid[row * width..(row + 1) * width];
        line[..width].copy_from_slice(cells);
        transform_line(&line[..width], &mut out[..width], &mut vertices, &mut bounds);
        cells.copy_from_slice(&out[..width]);
    }
    grid
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_brute_force_on_a_scattered_mask() {
        let (w, h) = (13, 9);
        let marked = [(0usize, 0usize), (12, 3), (5, 5), (6, 8), (2, 7)];
        let mut mask = vec![false; w * h];
        for (c, r) in marked {
            mask[r * w + c] = true;
        }
        let d2 = squared_distance_px2(&mask, w, h);
        for r in 0..h {
            for c in 0..w {
                let brute = marked
                    .iter()
                    .map(|&(mc, mr)| {
                        let (dc, dr) = (c as f64 - mc as f64, r as f64 - mr as f64);
                        dc * dc + dr * dr
                    })
                    .fold(f64::INFINITY, f64::min);
                assert_eq!(d2[r * w + c], brute, "({c}, {r})");
            }
        }
    }

    #[test]
    fn an_empty_mask_is_far_everywhere() {
        assert!(squared_distance_px2(&[false; 12], 4, 3).iter().all(|d| *d >= FAR));
    }
}
