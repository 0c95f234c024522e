//! SVG plots of a run (plotters' SVG backend, no system fonts needed): reward per step, each
//! test task's total per method with its interval, the totals against the paper's, and the
//! reward the adapted model predicted for each executed step against what the step earned.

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
        Method::FmpcEnsemble => RGBColor(0x94, 0x67, 0xbd),
        Method::MacEnsemble => RGBColor(0x17, 0xbe, 0xcf),
    }
}

/// The drawing area of one SVG page.
type Page<'a> = DrawingArea<SVGBackend<'a>, plotters::coord::Shift>;

/// Draws an SVG page of `size` pixels with `draw` on white and writes it to `path`.
fn write_svg(
    path: &Path,
    size: (u32, u32),
    draw: impl FnOnce(&Page<'_>) -> Result<(), String>,
) -> RunnerResult<()> {
    let mut svg = String::new();
    {
        let page = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        page.fill(&WHITE)
            .map_err(|e| e.to_string())
            .and_then(|()| draw(&page))
            .and_then(|()| page.present().map_err(|e| e.to_string()))
            .map_err(|message| RunnerError::Plot {
                path: path.to_path_buf(),
                message,
            })?;
    }
    write_text(path, &svg)
}

/// The legend of a chart's labelled series at `position`.
fn legend<'a, DB: DrawingBackend + 'a, CT: plotters::coord::CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
    position: SeriesLabelPosition,
) -> Result<(), String> {
    chart
        .configure_series_labels()
        .position(position)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(|e| e.to_string())
}

/// Draws one line per method (reward per step, smoothed over `smooth_width` steps) into an SVG.
pub fn plot_rewards(
    path: &Path,
    caption: &str,
    series: &[(Method, Vec<f64>)],
    smooth_width: usize,
) -> RunnerResult<()> {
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
    write_svg(path, (960, 540), |root| {
        let mut chart = ChartBuilder::on(root)
            .caption(caption, ("sans-serif", 16))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(0f64..(steps - 1) as f64, lo..hi)
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc("control step")
            .y_desc("reward per step")
            .draw()
            .map_err(|e| e.to_string())?;
        for (m, v) in &lines {
            let c = color(*m);
            chart
                .draw_series(LineSeries::new(
                    v.iter().enumerate().map(|(i, y)| (i as f64, *y)),
                    c.stroke_width(2),
                ))
                .map_err(|e| e.to_string())?
                .label(m.label())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c));
        }
        legend(&mut chart, SeriesLabelPosition::MiddleRight)
    })
}

/// One bar: a value and, when there are enough seeds, its 95 % interval.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bar {
    /// The bar's height.
    pub value: f64,
    /// Its interval's ends, drawn as a whisker.
    pub interval: Option<(f64, f64)>,
}

/// Value range of bars and their whiskers (and of `extra` values), padded, always holding 0.
fn bar_range<'a>(bars: impl Iterator<Item = &'a Bar>, extra: &[f64]) -> (f64, f64) {
    let (mut lo, mut hi) = (0.0f64, 0.0f64);
    for b in bars {
        for v in [
            Some(b.value),
            b.interval.map(|i| i.0),
            b.interval.map(|i| i.1),
        ]
        .into_iter()
        .flatten()
        .filter(|v| v.is_finite())
        {
            (lo, hi) = (lo.min(v), hi.max(v));
        }
    }
    for v in extra.iter().filter(|v| v.is_finite()) {
        (lo, hi) = (lo.min(*v), hi.max(*v));
    }
    let pad = ((hi - lo) * 0.08).max(1e-3);
    (if lo < 0.0 { lo - pad } else { 0.0 }, hi + pad)
}

/// Grouped bars: one group per label (`groups`), one bar per method in it with its whisker;
/// `marks` adds a black tick per (group, method) where another figure belongs (the paper's
/// totals).
pub fn plot_bars(
    path: &Path,
    caption: &str,
    y_desc: &str,
    groups: &[String],
    bars: &[(Method, Vec<Bar>)],
    marks: &[(usize, usize, f64)],
) -> RunnerResult<()> {
    let n = groups.len().max(1);
    let k = bars.len().max(1);
    let marked: Vec<f64> = marks.iter().map(|m| m.2).collect();
    let (lo, hi) = bar_range(bars.iter().flat_map(|(_, v)| v.iter()), &marked);
    // Bar j of group i spans [i - 0.4 + j w, i - 0.4 + (j + 1) w].
    let w = 0.8 / k as f64;
    let left = |i: usize, j: usize| i as f64 - 0.4 + j as f64 * w;
    write_svg(path, (960, 540), |root| {
        let mut chart = ChartBuilder::on(root)
            .caption(caption, ("sans-serif", 16))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(70)
            .build_cartesian_2d(-0.5f64..(n as f64 - 0.5), lo..hi)
            .map_err(|e| e.to_string())?;
        let label = |x: &f64| {
            let i = x.round();
            if (x - i).abs() < 1e-6 && i >= 0.0 {
                groups.get(i as usize).cloned().unwrap_or_default()
            } else {
                String::new()
            }
        };
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(n + 1)
            .x_label_formatter(&label)
            .y_desc(y_desc)
            .draw()
            .map_err(|e| e.to_string())?;
        for (j, (m, v)) in bars.iter().enumerate() {
            let c = color(*m);
            chart
                .draw_series(v.iter().enumerate().map(|(i, b)| {
                    let x0 = left(i, j);
                    Rectangle::new([(x0, 0.0), (x0 + w * 0.9, b.value)], c.filled())
                }))
                .map_err(|e| e.to_string())?
                .label(m.label())
                .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 12, y + 5)], c.filled()));
            chart
                .draw_series(v.iter().enumerate().filter_map(|(i, b)| {
                    let (a, z) = b.interval?;
                    let x = left(i, j) + w * 0.45;
                    Some(PathElement::new(
                        vec![(x, a), (x, z)],
                        BLACK.stroke_width(1),
                    ))
                }))
                .map_err(|e| e.to_string())?;
        }
        chart
            .draw_series(marks.iter().map(|&(i, j, y)| {
                let x0 = left(i, j);
                PathElement::new(vec![(x0, y), (x0 + w * 0.9, y)], BLACK.stroke_width(3))
            }))
            .map_err(|e| e.to_string())?;
        legend(&mut chart, SeriesLabelPosition::UpperMiddle)
    })
}

/// Most points drawn per method in [`plot_promises`] (evenly thinned beyond it), which keeps
/// the SVG small.
pub const MAX_PROMISE_POINTS: usize = 1000;

/// Predicted against obtained reward per executed step, one colour per method, with the
/// diagonal: points above it are steps the model promised more than they earned (the planner
/// exploiting the model's errors).
pub fn plot_promises(
    path: &Path,
    caption: &str,
    series: &[(Method, Vec<(f64, f64)>)],
) -> RunnerResult<()> {
    let thin = |v: &[(f64, f64)]| -> Vec<(f64, f64)> {
        let finite: Vec<(f64, f64)> = v
            .iter()
            .copied()
            .filter(|(a, b)| a.is_finite() && b.is_finite())
            .collect();
        let stride = finite.len().div_ceil(MAX_PROMISE_POINTS).max(1);
        finite.into_iter().step_by(stride).collect()
    };
    let points: Vec<(Method, Vec<(f64, f64)>)> =
        series.iter().map(|(m, v)| (*m, thin(v))).collect();
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for (_, v) in &points {
        for &(a, b) in v {
            (lo, hi) = (lo.min(a.min(b)), hi.max(a.max(b)));
        }
    }
    if !(lo.is_finite() && hi.is_finite()) {
        (lo, hi) = (-1.0, 1.0);
    }
    let pad = ((hi - lo) * 0.05).max(1e-3);
    let (lo, hi) = (lo - pad, hi + pad);
    write_svg(path, (720, 720), |root| {
        let mut chart = ChartBuilder::on(root)
            .caption(caption, ("sans-serif", 15))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(lo..hi, lo..hi)
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc("reward the step earned")
            .y_desc("reward the adapted model predicted")
            .draw()
            .map_err(|e| e.to_string())?;
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![(lo, lo), (hi, hi)],
                BLACK.stroke_width(1),
            )))
            .map_err(|e| e.to_string())?;
        for (m, v) in &points {
            let c = color(*m);
            chart
                .draw_series(
                    v.iter()
                        .map(|&(pred, obt)| Circle::new((obt, pred), 2, c.mix(0.5).filled())),
                )
                .map_err(|e| e.to_string())?
                .label(m.label())
                .legend(move |(x, y)| Circle::new((x + 6, y), 4, c.filled()));
        }
        legend(&mut chart, SeriesLabelPosition::UpperLeft)
    })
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

    #[test]
    fn bar_ranges_hold_zero_whiskers_and_marks() {
        let bars = [
            Bar {
                value: 10.0,
                interval: Some((8.0, 14.0)),
            },
            Bar {
                value: -2.0,
                interval: None,
            },
        ];
        let (lo, hi) = bar_range(bars.iter(), &[20.0]);
        assert!(lo < -2.0 && hi > 20.0, "{lo} {hi}");
        let (lo, _) = bar_range(bars[..1].iter(), &[]);
        assert_eq!(lo, 0.0, "positive bars start at zero");
    }

    #[test]
    fn plots_draw_every_bar_and_thin_many_points() {
        let dir = std::env::temp_dir().join(format!("mac-bench-plot-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let bar = |v| Bar {
            value: v,
            interval: Some((v - 1.0, v + 1.0)),
        };
        let groups = vec!["task a".to_string(), "task b".to_string()];
        let bars = vec![
            (Method::Fmpc, vec![bar(3.0), bar(4.0)]),
            (Method::Mac, vec![bar(5.0), bar(6.0)]),
        ];
        let path = dir.join("bars.svg");
        plot_bars(&path, "bars", "total", &groups, &bars, &[(0, 1, 7.0)]).unwrap();
        let svg = std::fs::read_to_string(&path).unwrap();
        assert!(svg.contains("task a") && svg.contains("task b") && svg.contains("MAC"));
        // Four filled bars in the two method colours.
        assert_eq!(svg.matches("fill=\"#2CA02C\"").count(), 2 + 1, "{svg}");
        let many: Vec<(f64, f64)> = (0..10_000).map(|i| (i as f64, i as f64)).collect();
        let path = dir.join("promise.svg");
        plot_promises(&path, "promise", &[(Method::Mac, many)]).unwrap();
        let svg = std::fs::read_to_string(&path).unwrap();
        let circles = svg.matches("<circle").count();
        assert!(
            circles <= MAX_PROMISE_POINTS + 1 && circles > MAX_PROMISE_POINTS / 2,
            "{circles}"
        );
        std::fs::remove_dir_all(&dir).ok();
    }
}
