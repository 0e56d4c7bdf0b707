//! PNG plots for `tsph compare` and `tsph sweep` (plotters, bitmap backend, embedded DejaVu Sans
//! so no system font is needed).

use plotters::prelude::*;
use std::path::Path;
use std::sync::Once;

static FONT: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");

fn fonts() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

/// How a series is drawn.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Style {
    /// Solid line.
    Line,
    /// Dashed black line (exact or reference curve, guide line).
    Reference,
    /// Markers only.
    Points,
    /// Large red markers (highlighted points, e.g. the Pareto front).
    Highlight,
}

/// One labelled series.
pub struct Series {
    /// Legend label.
    pub label: String,
    /// Points.
    pub xy: Vec<(f64, f64)>,
    /// Drawing style.
    pub style: Style,
}

const COLORS: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
];

/// A short tick label: 4 significant digits, scientific notation for very small or large values.
fn tick(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else if v.abs() < 1e-3 || v.abs() >= 1e4 {
        format!("{v:.2e}")
    } else {
        let s = format!("{v:.4}");
        let s = s.trim_end_matches('0').trim_end_matches('.');
        s.to_string()
    }
}

/// Whether the axes can show `p`: finite, and positive on a log axis.
fn shows(p: &(f64, f64), logx: bool, logy: bool) -> bool {
    p.0.is_finite() && p.1.is_finite() && (!logx || p.0 > 0.0) && (!logy || p.1 > 0.0)
}

/// The points of `series` that the axes can show.
fn plottable(series: &[Series], logx: bool, logy: bool) -> Vec<(f64, f64)> {
    series
        .iter()
        .flat_map(|s| s.xy.iter().copied().filter(|p| shows(p, logx, logy)))
        .collect()
}

/// The padded axis ranges of the plottable points `pts`, or None if there are none.
fn axis_ranges(pts: &[(f64, f64)], logx: bool, logy: bool) -> Option<(f64, f64, f64, f64)> {
    if pts.is_empty() {
        return None;
    }
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for p in pts {
        x0 = x0.min(p.0);
        x1 = x1.max(p.0);
        y0 = y0.min(p.1);
        y1 = y1.max(p.1);
    }
    let pad = |a: f64, b: f64, log: bool| {
        if log {
            (a / 1.3, b * 1.3)
        } else if b > a {
            (a - 0.05 * (b - a), b + 0.05 * (b - a))
        } else {
            (a - 1.0, b + 1.0)
        }
    };
    let (x0, x1) = pad(x0, x1, logx);
    let (y0, y1) = pad(y0, y1, logy);
    Some((x0, x1, y0, y1))
}

/// Which of the requested log axes stay logarithmic over the padded ranges `r`: plotters labels
/// a log axis at its powers of ten and the steps of the decades it spans whole, so an axis of
/// less than a decade would carry few labels or none; it is drawn linear.
fn log_axes(r: (f64, f64, f64, f64), logx: bool, logy: bool) -> (bool, bool) {
    (logx && r.1 >= 10.0 * r.0, logy && r.3 >= 10.0 * r.2)
}

/// The corner of the plot area where the legend box covers the fewest plotted points (ties in
/// the order upper right, upper left, lower right, lower left): a fixed corner hid the curves
/// where they end (the profiles' outer layer, the energy plots' start). The box is sized from
/// the labels as plotters draws them (about 8 px per character, 22 px per row) on the
/// 900 × 620 image's plot area of about 790 × 520 px.
fn legend_corner(
    series: &[Series],
    pts: &[(f64, f64)],
    (x0, x1, y0, y1): (f64, f64, f64, f64),
    logx: bool,
    logy: bool,
) -> SeriesLabelPosition {
    let chars = series
        .iter()
        .map(|s| s.label.chars().count())
        .max()
        .unwrap_or(0);
    let w = ((chars * 8 + 50) as f64 / 790.0).min(1.0);
    let h = ((series.len() * 22 + 16) as f64 / 520.0).min(1.0);
    let unit = |v: f64, a: f64, b: f64, log: bool| {
        if log {
            (v.ln() - a.ln()) / (b.ln() - a.ln())
        } else {
            (v - a) / (b - a)
        }
    };
    let pts: Vec<(f64, f64)> = pts
        .iter()
        .map(|&(x, y)| (unit(x, x0, x1, logx), unit(y, y0, y1, logy)))
        .collect();
    let corners = [
        (SeriesLabelPosition::UpperRight, true, true),
        (SeriesLabelPosition::UpperLeft, false, true),
        (SeriesLabelPosition::LowerRight, true, false),
        (SeriesLabelPosition::LowerLeft, false, false),
    ];
    let covered = |right: bool, upper: bool| {
        pts.iter()
            .filter(|&&(u, v)| {
                (if right { u >= 1.0 - w } else { u <= w })
                    && (if upper { v >= 1.0 - h } else { v <= h })
            })
            .count()
    };
    let mut best = (usize::MAX, SeriesLabelPosition::UpperRight);
    for (pos, right, upper) in corners {
        let c = covered(right, upper);
        if c < best.0 {
            best = (c, pos);
        }
    }
    best.1
}

/// Draws an x–y plot with optional log axes, axis labels and a legend, to a PNG file.
pub fn xy_plot(
    path: &Path,
    title: &str,
    xlabel: &str,
    ylabel: &str,
    series: &[Series],
    logx: bool,
    logy: bool,
) -> Result<(), String> {
    fonts();
    let ok = |p: &(f64, f64)| shows(p, logx, logy);
    let pts = plottable(series, logx, logy);
    let Some(padded) = axis_ranges(&pts, logx, logy) else {
        return Err(format!("{}: nothing to plot", path.display()));
    };
    let (logx, logy) = log_axes(padded, logx, logy);
    let (x0, x1, y0, y1) = axis_ranges(&pts, logx, logy).unwrap_or(padded);
    let corner = legend_corner(series, &pts, (x0, x1, y0, y1), logx, logy);
    let root = BitMapBackend::new(path, (900, 620)).into_drawing_area();
    let err = |e: &dyn std::fmt::Display| format!("plot {}: {e}", path.display());
    root.fill(&WHITE).map_err(|e| err(&e))?;
    macro_rules! draw {
        ($xr:expr, $yr:expr) => {{
            let mut chart = ChartBuilder::on(&root)
                .caption(title, ("sans-serif", 24))
                .margin(14)
                .x_label_area_size(48)
                .y_label_area_size(80)
                .build_cartesian_2d($xr, $yr)
                .map_err(|e| err(&e))?;
            chart
                .configure_mesh()
                .x_label_formatter(&|v| tick(*v))
                .y_label_formatter(&|v| tick(*v))
                .x_desc(xlabel)
                .y_desc(ylabel)
                .label_style(("sans-serif", 15))
                .axis_desc_style(("sans-serif", 18))
                .draw()
                .map_err(|e| err(&e))?;
            let mut ci = 0;
            for s in series {
                let data: Vec<(f64, f64)> = s.xy.iter().copied().filter(ok).collect();
                let color = COLORS[ci % COLORS.len()];
                match s.style {
                    Style::Line => {
                        ci += 1;
                        chart
                            .draw_series(LineSeries::new(data, color.stroke_width(2)))
                            .map_err(|e| err(&e))?
                            .label(s.label.as_str())
                            .legend(move |(x, y)| {
                                PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                            });
                    }
                    Style::Reference => {
                        chart
                            .draw_series(DashedLineSeries::new(data, 8, 5, BLACK.stroke_width(2)))
                            .map_err(|e| err(&e))?
                            .label(s.label.as_str())
                            .legend(|(x, y)| {
                                PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(2))
                            });
                    }
                    Style::Points => {
                        ci += 1;
                        chart
                            .draw_series(
                                data.into_iter()
                                    .map(move |p| Circle::new(p, 4, color.filled())),
                            )
                            .map_err(|e| err(&e))?
                            .label(s.label.as_str())
                            .legend(move |(x, y)| Circle::new((x + 10, y), 4, color.filled()));
                    }
                    Style::Highlight => {
                        chart
                            .draw_series(
                                data.into_iter()
                                    .map(|p| Circle::new(p, 8, RED.stroke_width(2))),
                            )
                            .map_err(|e| err(&e))?
                            .label(s.label.as_str())
                            .legend(|(x, y)| Circle::new((x + 10, y), 7, RED.stroke_width(2)));
                    }
                }
            }
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .label_font(("sans-serif", 15))
                .position(corner.clone())
                .draw()
                .map_err(|e| err(&e))?;
        }};
    }
    match (logx, logy) {
        (false, false) => draw!(x0..x1, y0..y1),
        (false, true) => draw!(x0..x1, (y0..y1).log_scale()),
        (true, false) => draw!((x0..x1).log_scale(), y0..y1),
        (true, true) => draw!((x0..x1).log_scale(), (y0..y1).log_scale()),
    }
    root.present().map_err(|e| err(&e))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line(label: &str, xy: Vec<(f64, f64)>) -> Series {
        Series {
            label: label.into(),
            xy,
            style: Style::Line,
        }
    }

    /// A log axis of less than a decade is drawn linear (it would show no labels).
    #[test]
    fn a_log_axis_spans_a_decade_or_is_linear() {
        let r = axis_ranges(&[(0.2, 0.01), (0.3, 1.0)], true, true).unwrap();
        assert_eq!(log_axes(r, true, true), (false, true));
        assert_eq!(log_axes(r, false, false), (false, false));
    }

    /// A rising curve fills the lower-left and upper-right corners: the legend goes to the
    /// upper left; a falling one (an energy decay) leaves the upper right free; on log axes the
    /// corners are taken in log coordinates (U⁺ against y⁺).
    #[test]
    fn the_legend_takes_the_emptiest_corner() {
        let rising: Vec<_> = (0..=100).map(|k| (k as f64, k as f64)).collect();
        let falling: Vec<_> = rising.iter().map(|&(x, y)| (x, 100.0 - y)).collect();
        let r = (0.0, 100.0, 0.0, 100.0);
        let pos =
            |s: &[Series], r, logx| legend_corner(s, &plottable(s, logx, false), r, logx, false);
        assert_eq!(
            pos(&[line("a", rising.clone())], r, false),
            SeriesLabelPosition::UpperLeft
        );
        assert_eq!(
            pos(&[line("a", falling)], r, false),
            SeriesLabelPosition::UpperRight
        );
        // U⁺ = y⁺ then the log law, y⁺ from 0.1 to 1000: rising in log x.
        let profile: Vec<_> = (0..=400)
            .map(|k| {
                let yp = 0.1 * 10f64.powf(k as f64 / 100.0);
                (yp, if yp < 11.0 { yp } else { yp.ln() / 0.41 + 5.2 })
            })
            .collect();
        assert_eq!(
            pos(&[line("U⁺", profile)], (0.1, 1000.0, 0.0, 22.0), true),
            SeriesLabelPosition::UpperLeft
        );
        // With every corner covered the default stays.
        let all: Vec<_> = [(0.0, 0.0), (0.0, 100.0), (100.0, 0.0), (100.0, 100.0)].into();
        assert_eq!(
            pos(&[line("a", all)], r, false),
            SeriesLabelPosition::UpperRight
        );
    }
}
