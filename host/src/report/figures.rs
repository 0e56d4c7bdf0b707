//! The comparison plots: E(t) with the exact curve, ε(t) with the exact or reference curve,
//! E(k) with the inertial-range guide line (PNG, through [`super::plot`]).

use super::compare::Row;
use super::plot::{xy_plot, Series, Style};
use super::table::Metric;
use std::path::{Path, PathBuf};

fn read_cols(path: &Path, x: &str, y: &str) -> Vec<(f64, f64)> {
    let Ok(text) = std::fs::read_to_string(path) else {
        return Vec::new();
    };
    let mut lines = text.lines();
    let Some(h) = lines.next() else {
        return Vec::new();
    };
    let h: Vec<&str> = h.split(',').collect();
    let (Some(ix), Some(iy)) = (
        h.iter().position(|c| *c == x),
        h.iter().position(|c| *c == y),
    ) else {
        return Vec::new();
    };
    lines
        .filter_map(|l| {
            let v: Vec<&str> = l.split(',').collect();
            Some((v.get(ix)?.parse().ok()?, v.get(iy)?.parse().ok()?))
        })
        .collect()
}

/// The compare plots: E(t) with the exact curve, ε(t) with the reference, E(k) with the guide line.
pub fn plots(
    dir: &Path,
    rows: &[Row],
    dim: usize,
    reference: Option<(PathBuf, usize, usize)>,
) -> Vec<String> {
    let ok: Vec<&Row> = rows
        .iter()
        .filter(|r| r.out.join("energy.csv").exists() && r.summary.is_some())
        .collect();
    [
        energy_plot(dir, &ok),
        dissipation_plot(dir, &ok, reference),
        spectrum_plot(dir, &ok, dim),
    ]
    .into_iter()
    .flatten()
    .collect()
}

/// `energy.png`: E(t) of each run with the exact curve.
fn energy_plot(dir: &Path, ok: &[&Row]) -> Option<String> {
    let mut series: Vec<Series> = ok
        .iter()
        .map(|r| Series {
            label: r.label.clone(),
            xy: read_cols(&r.out.join("energy.csv"), "t", "kinetic_energy"),
            style: Style::Line,
        })
        .collect();
    if let Some(r) = ok.first() {
        let exact = read_cols(&r.out.join("energy.csv"), "t", "kinetic_energy_exact");
        if exact.iter().any(|p| p.1.is_finite()) {
            series.push(Series {
                label: "exact".into(),
                xy: exact,
                style: Style::Reference,
            });
        }
    }
    if xy_plot(
        &dir.join("energy.png"),
        "Kinetic energy",
        "t",
        "E = <|u|^2>/2",
        &series,
        false,
        true,
    )
    .is_ok()
    {
        return Some("%s".into());
    }
    None
}

/// `dissipation.png`: ε(t) of each run with the exact or reference curve.
fn dissipation_plot(
    dir: &Path,
    ok: &[&Row],
    reference: Option<(PathBuf, usize, usize)>,
) -> Option<String> {
    let mut series: Vec<Series> = ok
        .iter()
        .map(|r| Series {
            label: r.label.clone(),
            xy: read_cols(&r.out.join("energy.csv"), "t", "dissipation"),
            style: Style::Line,
        })
        .collect();
    if let Some(r) = ok.first() {
        // The exact dissipation −dE_exact/dt, where the case has an exact solution.
        let exact = read_cols(&r.out.join("energy.csv"), "t", "kinetic_energy_exact");
        if exact.len() > 2 && exact.iter().all(|p| p.1.is_finite()) {
            let mut d: Vec<crate::analysis::diagnostics::Diag> = exact
                .iter()
                .map(|p| crate::analysis::diagnostics::Diag {
                    t: p.0,
                    kinetic_energy: p.1,
                    ..Default::default()
                })
                .collect();
            crate::analysis::diagnostics::dissipation_series(&mut d);
            series.push(Series {
                label: "exact".into(),
                xy: d.iter().map(|r| (r.t, r.dissipation)).collect(),
                style: Style::Reference,
            });
        }
    }
    if let Some((path, tc, yc)) = &reference {
        if let Ok(c) = crate::analysis::reference::Curve::read(path, *tc, *yc) {
            let t_end = ok
                .iter()
                .filter_map(|r| r.metric(&Metric::TEnd))
                .fold(0.0, f64::max);
            series.push(Series {
                label: "DNS reference".into(),
                xy: c
                    .t
                    .iter()
                    .zip(&c.y)
                    .filter(|p| *p.0 <= t_end.max(1e-9))
                    .map(|(a, b)| (*a, *b))
                    .collect(),
                style: Style::Reference,
            });
        }
    }
    if xy_plot(
        &dir.join("dissipation.png"),
        "Dissipation rate",
        "t",
        "epsilon = -dE/dt",
        &series,
        false,
        false,
    )
    .is_ok()
    {
        return Some("%s".into());
    }
    None
}

/// `spectrum.png`: the last spectrum of each run with the k⁻³ or k⁻⁵ᐟ³ guide.
fn spectrum_plot(dir: &Path, ok: &[&Row], dim: usize) -> Option<String> {
    let mut series = Vec::new();
    let mut anchor: Option<(f64, f64)> = None;
    for r in ok {
        let Some(file) = r
            .summary
            .as_ref()
            .and_then(|s| s.spectrum.as_ref().map(|x| x.file.as_str()))
        else {
            continue;
        };
        let xy: Vec<(f64, f64)> = read_cols(&r.out.join(file), "k", "energy")
            .into_iter()
            .filter(|p| p.0 >= 1.0)
            .collect();
        if anchor.is_none() {
            anchor = xy.iter().find(|p| p.0 >= 3.0).copied();
        }
        series.push(Series {
            label: r.label.clone(),
            xy,
            style: Style::Line,
        });
    }
    if let Some((k0, e0)) = anchor {
        let (slope, name) = if dim == 2 {
            (-3.0, "k^-3")
        } else {
            (-5.0 / 3.0, "k^-5/3")
        };
        let kmax = series
            .iter()
            .flat_map(|s| s.xy.iter().map(|p| p.0))
            .fold(k0, f64::max);
        let guide: Vec<(f64, f64)> = (0..=20)
            .map(|i| k0 * (kmax / k0).powf(i as f64 / 20.0))
            .map(|k| (k, e0 * (k / k0).powf(slope)))
            .collect();
        series.push(Series {
            label: name.into(),
            xy: guide,
            style: Style::Reference,
        });
        if xy_plot(
            &dir.join("spectrum.png"),
            "Energy spectrum",
            "k",
            "E(k)",
            &series,
            true,
            true,
        )
        .is_ok()
        {
            return Some("%s".into());
        }
    }
    None
}
