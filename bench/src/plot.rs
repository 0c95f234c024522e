//! SVG plots of reward per step (plotters' SVG backend, no system fonts needed).

use std::path::Path;

use plotters::prelude::*;

use super::store::write_text;
use super::{Method, RunnerError, RunnerResult};

/// Centred moving average of width `w` (shrinking at the ends).
pub fn smooth(xs: &[f64], w: usize) -> Vec<f64> {
    if w <= 1 || xs.is_empty() {
        return xs.to_vec();
    }
    let half = w / 2;
    (0..xs.len())
        .map(|i| {
            let lo = i.saturating_sub(half);
            let hi = (i + w - half).min(xs.len());
            xs[lo..hi].iter().sum::<f64>() / (hi - lo) as f64
        })
        .collect()
}

fn color(m: Method) -> RGBColor {
    match m {
        Method::Rmpc => RGBColor(0x1f, 0x77, 0xb4),
        Method::Fmpc => RGBColor(0xff, 0x7f, 0x0e),
        Method::MacPaper => RGBColor(0xd6, 0x27, 0x28),
        Method::Mac => RGBColor(0x2c, 0xa0, 0x2c),
        Method::Reference => RGBColor(0x7f, 0x7f, 0x7f),
    }
}

/// Draws one line per method (reward per step, smoothed over `smooth_width` steps) into an SVG.
pub fn plot_rewards(
    path: &Path,
    caption: &str,
    series: &[(Method, Vec<f64>)],
    smooth_width: usize,
) -> RunnerResult<()> {
    let err = |e: String| RunnerError::Plot {
        path: path.to_path_buf(),
        message: e,
    };
    let lines: Vec<(Method, Vec<f64>)> = series
        .iter()
        .map(|(m, v)| (*m, smooth(v, smooth_width)))
        .collect();
    let steps = lines.iter().map(|(_, v)| v.len()).max().unwrap_or(0).max(2);
    let (mut lo, mut hi) = lines
        .iter()
        .flat_map(|(_, v)| v.iter().copied())
        .filter(|x| x.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
            (a.min(x), b.max(x))
        });
    if !(lo.is_finite() && hi.is_finite()) {
        (lo, hi) = (-1.0, 1.0);
    }
    let pad = ((hi - lo) * 0.05).max(1e-3);
    let (lo, hi) = (lo - pad, hi + pad);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (960, 540)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
        let mut chart = ChartBuilder::on(&root)
            .caption(caption, ("sans-serif", 16))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(0f64..(steps - 1) as f64, lo..hi)
            .map_err(|e| err(e.to_string()))?;
        chart
            .configure_mesh()
            .x_desc("control step")
            .y_desc("reward per step")
            .draw()
            .map_err(|e| err(e.to_string()))?;
        for (m, v) in &lines {
            let c = color(*m);
            chart
                .draw_series(LineSeries::new(
                    v.iter().enumerate().map(|(i, y)| (i as f64, *y)),
                    c.stroke_width(2),
                ))
                .map_err(|e| err(e.to_string()))?
                .label(m.label())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c));
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|e| err(e.to_string()))?;
        root.present().map_err(|e| err(e.to_string()))?;
    }
    write_text(path, &svg)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn moving_average_keeps_length_and_constants() {
        let x = vec![1.0, 1.0, 1.0, 1.0];
        assert_eq!(smooth(&x, 3), x);
        let y = smooth(&[0.0, 3.0, 0.0], 3);
        assert_eq!(y.len(), 3);
        assert!((y[1] - 1.0).abs() < 1e-12);
        assert!((y[0] - 1.5).abs() < 1e-12);
    }
}
