//! Reduces a time series to what a plot of a given width can show: in each
//! pixel column only the lowest and highest value are visible, so keeping
//! those two (in time order) draws the same picture from far fewer points.
//! A 60 s run has 6,001 points per series; a 600-pixel plot needs 1,200.

/// A point of a series: `(time [s], value)`.
type Point = (f64, f64);

/// The points of `(time_s, value)` worth drawing across `width_px` pixel
/// columns spanning `t_start_s..t_end_s`. Points whose value is NaN (a
/// quantity the controller does not compute) are left out.
pub fn min_max_per_column(time_s: &[f64], value: &[f64], t_start_s: f64, t_end_s: f64, width_px: usize) -> Vec<Point> {
    let points = time_s.iter().copied().zip(value.iter().copied()).filter(|(_, v)| !v.is_nan());
    let span_s = t_end_s - t_start_s;
    if time_s.len() <= 2 * width_px || width_px == 0 || span_s <= 0.0 {
        return points.collect();
    }
    let mut out = Vec::with_capacity(2 * width_px + 2);
    // The pixel column being filled, with its lowest and highest point.
    let mut bucket: Option<(usize, Point, Point)> = None;
    let flush = |out: &mut Vec<Point>, low: Point, high: Point| {
        if low.0 <= high.0 {
            out.push(low);
            if high != low {
                out.push(high);
            }
        } else {
            out.push(high);
            out.push(low);
        }
    };
    for (t, v) in points {
        let column = (((t - t_start_s) / span_s * width_px as f64).max(0.0) as usize).min(width_px);
        match &mut bucket {
            Some((current, low, high)) if *current == column => {
                if v < low.1 {
                    *low = (t, v);
                }
                if v > high.1 {
                    *high = (t, v);
                }
            }
            _ => {
                if let Some((_, low, high)) = bucket {
                    flush(&mut out, low, high);
                }
                bucket = Some((column, (t, v), (t, v)));
            }
        }
    }
    if let Some((_, low, high)) = bucket {
        flush(&mut out, low, high);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn series(n: usize) -> (Vec<f64>, Vec<f64>) {
        let t: Vec<f64> = (0..n).map(|i| i as f64 * 0.01).collect();
        let v: Vec<f64> =
            t.iter().map(|t| (t * 7.0).sin() + if (t * 100.0) as usize == 1234 { 5.0 } else { 0.0 }).collect();
        (t, v)
    }

    #[test]
    fn short_series_are_kept_whole() {
        let (t, v) = series(100);
        assert_eq!(min_max_per_column(&t, &v, 0.0, 1.0, 600).len(), 100);
    }

    #[test]
    fn long_series_keep_two_points_per_column_and_every_extreme() {
        let (t, v) = series(6001);
        let out = min_max_per_column(&t, &v, 0.0, 60.0, 600);
        assert!(out.len() <= 2 * 601, "{} points", out.len());
        // The one-sample spike at t = 12.34 s survives decimation.
        let highest = out.iter().map(|p| p.1).fold(f64::MIN, f64::max);
        let lowest = out.iter().map(|p| p.1).fold(f64::MAX, f64::min);
        assert_eq!(highest, v.iter().copied().fold(f64::MIN, f64::max));
        assert_eq!(lowest, v.iter().copied().fold(f64::MAX, f64::min));
        assert!(out.windows(2).all(|w| w[0].0 < w[1].0), "points stay in time order");
    }

    #[test]
    fn nan_values_are_left_out() {
        let t = [0.0, 1.0, 2.0];
        let v = [1.0, f64::NAN, 3.0];
        assert_eq!(min_max_per_column(&t, &v, 0.0, 2.0, 600), vec![(0.0, 1.0), (2.0, 3.0)]);
    }
}
