//! The comparison plots: E(t) with the exact curve, ε(t) with the exact or reference curve,
//! E(k) with the inertial-range guide line, and for wall-bounded runs U⁺(y⁺) and the Reynolds
//! stresses with the reference profiles, and each run's error against its cost (PNG, through
//! [`super::plot`]).

use super::compare::Row;
use super::plot::{xy_plot, Series, Style};
use super::table::Metric;
use std::path::{Path, PathBuf};

fn read_cols(path: &Path, x: &str, y: &str) -> Vec<(f64, f64)> {
    read_named(path, &[x, y])
        .into_iter()
        .map(|r| (r[0], r[1]))
        .collect()
}

/// The named columns of a CSV file with a header, rows that do not parse skipped (empty when
/// the file or a column is missing).
fn read_named(path: &Path, names: &[&str]) -> Vec<Vec<f64>> {
    let Ok(text) = std::fs::read_to_string(path) else {
        return Vec::new();
    };
    let mut lines = text.lines();
    let Some(h) = lines.next() else {
        return Vec::new();
    };
    let h: Vec<&str> = h.split(',').collect();
    let Some(ix) = names
        .iter()
        .map(|n| h.iter().position(|c| c == n))
        .collect::<Option<Vec<usize>>>()
    else {
        return Vec::new();
    };
    lines
        .filter_map(|l| {
            let v: Vec<&str> = l.split(',').collect();
            ix.iter().map(|&i| v.get(i)?.parse().ok()).collect()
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
        profiles_plot(dir, &ok),
        stresses_plot(dir, &ok),
        pareto_plot(dir, rows),
    ]
    .into_iter()
    .flatten()
    .collect()
}

/// `pareto.png`: each complete run's error against its wall time, the runs no other beats on
/// both marked (the Pareto front); `compare`'s closures and `sweep`'s settings alike. The error
/// is the first of these that complete runs have: the velocity-field error is a property of
/// the whole field, while the energy errors are single numbers that can cross zero as settings
/// change. Needs two complete runs.
pub fn pareto_plot(dir: &Path, rows: &[Row]) -> Option<String> {
    let complete: Vec<&Row> = rows.iter().filter(|r| r.status == "complete").collect();
    let key = [
        "velocity_l2",
        "u_plus",
        "dissipation_l2",
        "decay_rate",
        "kinetic_energy",
    ]
    .map(|k| Metric::Error(k.into()))
    .into_iter()
    .find(|k| complete.iter().any(|r| r.metric(k).is_some()))?;
    let pts: Vec<(&Row, f64, f64)> = complete
        .iter()
        .filter_map(|r| Some((*r, r.metric(&Metric::WallSeconds)?, r.metric(&key)?.abs())))
        .collect();
    if pts.len() < 2 {
        return None;
    }
    let xy: Vec<(f64, f64)> = pts.iter().map(|p| (p.1, p.2)).collect();
    let front: Vec<(f64, f64)> = pareto_front(&xy).into_iter().map(|i| xy[i]).collect();
    let mut series: Vec<Series> = pts
        .iter()
        .map(|p| Series {
            label: p.0.label.clone(),
            xy: vec![(p.1, p.2)],
            style: Style::Points,
        })
        .collect();
    series.push(Series {
        label: "Pareto front".into(),
        xy: front,
        style: Style::Highlight,
    });
    let ylabel = format!("|{}|", key.header().trim_start_matches("error_"));
    xy_plot(
        &dir.join("pareto.png"),
        "Error against cost",
        "wall time (s)",
        &ylabel,
        &series,
        true,
        true,
    )
    .ok()?;
    Some("pareto.png".into())
}

/// The points (cost, error) that no other point matches or beats on both while beating on one,
/// as indices in input order.
fn pareto_front(pts: &[(f64, f64)]) -> Vec<usize> {
    (0..pts.len())
        .filter(|&i| {
            let p = pts[i];
            !pts.iter()
                .any(|q| q.0 <= p.0 && q.1 <= p.1 && (q.0 < p.0 || q.1 < p.1))
        })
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

/// Each run's profile columns over the lower half of its channel (bins with y ≤ H/2; the bins
/// are centred, so the first and last centres add up to H), in wall units of the force's u_τ:
/// `(y⁺, [U⁺, u'u'⁺, v'v'⁺, w'w'⁺, −u'v'⁺])`.
fn lower_half(r: &Row) -> Vec<(f64, [f64; 5])> {
    let s = r.summary.as_ref().and_then(|s| s.statistics.as_ref());
    let (Some(s), true) = (s, r.out.join("profiles.csv").exists()) else {
        return Vec::new();
    };
    let cols = ["y", "y_plus", "U_plus", "uu", "vv", "ww", "uv"];
    let t = read_named(&r.out.join("profiles.csv"), &cols);
    let (Some(first), Some(last)) = (t.first(), t.last()) else {
        return Vec::new();
    };
    let (half, u2) = (0.5 * (first[0] + last[0]), s.u_tau_force * s.u_tau_force);
    t.iter()
        .filter(|c| c[0] <= half + 1e-12 * half.abs())
        .map(|c| (c[1], [c[2], c[3] / u2, c[4] / u2, c[5] / u2, -c[6] / u2]))
        .collect()
}

/// The first run's reference table named by its summary's `statistics.<key>.file` (as the run
/// resolved it, relative to the folder it was started from) with its case's `<key>_columns`,
/// and the file's name for the legend.
fn statistics_reference(ok: &[&Row], key: &str) -> Option<(Vec<Vec<f64>>, String)> {
    ok.iter().find_map(|r| {
        let s = r.summary.as_ref()?;
        let st = s.statistics.as_ref()?;
        let entry = if key == "reference" {
            &st.reference
        } else {
            &st.reference_stress
        };
        let file = Path::new(entry.get("file")?.as_str()?);
        let cols: Vec<usize> = s.effective_case["statistics"][format!("{key}_columns")]
            .as_array()?
            .iter()
            .map(|v| v.as_u64().map(|c| c as usize))
            .collect::<Option<_>>()?;
        let t = crate::analysis::statistics::read_table(file, &cols).ok()?;
        let name = file.file_name()?.to_string_lossy().into_owned();
        Some((t, name))
    })
}

/// `profiles.png` (runs with statistics): U⁺(y⁺) of each run over the lower half, with the log
/// law, the sublayer and the first run's reference profile.
fn profiles_plot(dir: &Path, ok: &[&Row]) -> Option<String> {
    let mut series: Vec<Series> = Vec::new();
    let mut top: f64 = 1.0;
    for r in ok {
        let xy: Vec<(f64, f64)> = lower_half(r).iter().map(|(y, c)| (*y, c[0])).collect();
        if xy.is_empty() {
            continue;
        }
        top = xy.iter().map(|p| p.0).fold(top, f64::max);
        series.push(Series {
            label: r.label.clone(),
            xy,
            style: Style::Line,
        });
    }
    if series.is_empty() {
        return None;
    }
    series.extend(crate::analysis::statistics::wall_laws(top));
    if let Some((t, name)) = statistics_reference(ok, "reference") {
        series.push(Series {
            label: format!("reference {name}"),
            xy: t
                .iter()
                .filter(|c| c[0] > 0.0)
                .map(|c| (c[0], c[1]))
                .collect(),
            style: Style::Reference,
        });
    }
    let path = dir.join("profiles.png");
    xy_plot(
        &path,
        "Mean velocity in wall units",
        "y+",
        "U+",
        &series,
        true,
        false,
    )
    .ok()?;
    Some("profiles.png".into())
}

/// `stresses.png` (runs with a reference stress table): u'u'⁺ and −u'v'⁺ of each run over the
/// lower half with the reference's (the energetic and the shear stress; v'v'⁺ and w'w'⁺ are
/// in each run's own `stresses.png`).
fn stresses_plot(dir: &Path, ok: &[&Row]) -> Option<String> {
    let (t, file) = statistics_reference(ok, "reference_stress")?;
    let mut series: Vec<Series> = Vec::new();
    for r in ok {
        let lh = lower_half(r);
        for (c, name) in [(1, "u'u'+"), (4, "-u'v'+")] {
            series.push(Series {
                label: format!("{} {name}", r.label),
                xy: lh.iter().map(|(y, v)| (*y, v[c])).collect(),
                style: Style::Line,
            });
        }
    }
    // The reference table's columns: y⁺, uu, vv, ww, uv.
    for (c, name, sign) in [(1, "u'u'+", 1.0), (4, "-u'v'+", -1.0)] {
        series.push(Series {
            label: format!("{file} {name}"),
            xy: t
                .iter()
                .filter(|r| r[0] > 0.0)
                .map(|r| (r[0], sign * r[c]))
                .collect(),
            style: Style::Points,
        });
    }
    let path = dir.join("stresses.png");
    let title = "Reynolds stresses in wall units";
    xy_plot(&path, title, "y+", "stress / u_tau^2", &series, true, false).ok()?;
    Some("stresses.png".into())
}

#[cfg(test)]
mod tests {
    use super::pareto_front;

    #[test]
    fn the_pareto_front_keeps_the_runs_nothing_beats_on_both() {
        // (3, 3) is beaten by (2, 2); (2, 4) by (1, 3); a tie with a front point stays.
        let pts = [
            (1.0, 3.0),
            (2.0, 2.0),
            (3.0, 1.0),
            (3.0, 3.0),
            (2.0, 4.0),
            (2.0, 2.0),
        ];
        assert_eq!(pareto_front(&pts), vec![0, 1, 2, 5]);
    }
}
