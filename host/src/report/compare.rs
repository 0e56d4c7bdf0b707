//! `tsph compare` (one case, several closures) and `tsph sweep` (the product of listed `--set`
//! values): run each variant in turn, collect cost and accuracy, write tables and PNG plots.
//! A variant that fails or goes unstable gets its row with the reason; the others carry on.

use crate::io as output;
use crate::report::plot::{xy_plot, Series, Style};
use crate::{case, run, sim, RunError, RunOptions};
use serde_json::Value;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// How `compare` and `sweep` treat an output folder that already holds runs, and when a
/// complete run counts as accurate.
#[derive(Clone, Debug)]
pub struct Batch {
    /// Overwrite earlier runs in the output folder.
    pub force: bool,
    /// Reuse variants whose folder holds a complete run of the same effective case.
    pub resume: bool,
    /// A complete run whose |error| exceeds this (in any of `ACCURACY_KEYS`) is marked `wrong`.
    pub tolerance: f64,
}

impl Default for Batch {
    fn default() -> Self {
        Batch {
            force: false,
            resume: false,
            tolerance: 0.1,
        }
    }
}

/// Errors the accuracy verdict reads: relative errors of the state (not `decay_rate`, whose
/// exact value tends to 0 as Re → ∞, so its relative error grows without the flow being wrong).
/// `u_plus` is the channel's error against its reference profile (its `log_law` error is the
/// closure model's distance from the log law, not the solver's, and is left out).
pub const ACCURACY_KEYS: [&str; 4] = [
    "errors.kinetic_energy",
    "errors.velocity_l2",
    "errors.dissipation_l2",
    "errors.u_plus",
];

/// One finished (or failed) variant.
#[derive(Clone, Debug)]
pub struct Row {
    /// Label (closure name, or the swept settings).
    pub label: String,
    /// Closure name or "none".
    pub closure: String,
    /// The `--set` values of this variant (sweep) .
    pub sets: Vec<String>,
    /// Settings changed to meet the closure's requirements.
    pub adjusted: Vec<String>,
    /// "complete", "unstable", "failed", "refused".
    pub status: String,
    /// Why it failed.
    pub reason: Option<String>,
    /// summary.json, if written.
    pub summary: Option<Value>,
    /// Output folder.
    pub out: PathBuf,
}

impl Row {
    fn num(&self, key: &str) -> Option<f64> {
        let s = self.summary.as_ref()?;
        let v = key.split('.').try_fold(s, |v, k| v.get(k))?;
        v.as_f64()
    }

    /// Stability and accuracy in one word: `accurate`, `wrong (<key> = …)`, or the status of a
    /// run that did not complete. Stable but wrong is its own class.
    pub fn verdict(&self, tolerance: f64) -> String {
        if self.status != "complete" {
            return self.status.clone();
        }
        let worst = ACCURACY_KEYS
            .iter()
            .filter_map(|k| self.num(k).map(|v| (k, v)))
            .filter(|(_, v)| !(v.abs() <= tolerance))
            .max_by(|a, b| a.1.abs().total_cmp(&b.1.abs()));
        match worst {
            Some((k, v)) => format!("wrong ({} = {v:+.3})", k.trim_start_matches("errors.")),
            None if ACCURACY_KEYS.iter().any(|k| self.num(k).is_some()) => "accurate".into(),
            None => "no reference".into(),
        }
    }
}

/// One CSV field, quoted when it holds a comma, a quote or a line break (RFC 4180: inner quotes
/// doubled).
pub fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// Refuses an output folder that holds earlier runs unless `--force` or `--resume` says what to
/// do with them.
fn prepare_batch_out(out: &Path, stem: &str, batch: &Batch) -> Result<(), String> {
    let used = out.join(format!("{stem}.csv")).exists()
        || std::fs::read_dir(out)
            .map(|d| d.flatten().any(|e| e.path().join("summary.json").exists()))
            .unwrap_or(false);
    if used && !batch.force && !batch.resume {
        return Err(format!(
            "{} holds earlier runs; pass --force to overwrite them, --resume to reuse the complete ones, or choose another --out",
            out.display()
        ));
    }
    std::fs::create_dir_all(out).map_err(|e| format!("cannot create {}: {e}", out.display()))
}

/// The settings a closure's declared requirements call for, as `--set` strings.
fn requirement_sets(case_path: &Path, opts: &RunOptions) -> Vec<String> {
    let Ok((lc, Some(plugin))) = crate::prepare(case_path, opts) else {
        return Vec::new();
    };
    let params = lc.case.closure.as_ref().map(|c| c.params.clone());
    let scene = sim::scene_of(&lc.case);
    match plugin.create(&params.unwrap_or_default(), &scene) {
        Ok(inst) => requirements_as_sets(&lc.case, &inst.spec.requires),
        Err(_) => Vec::new(),
    }
}

/// The `--set` strings that make `case` meet a closure's declared requirements (empty when it
/// already does). Shared by `compare`, `sweep` and `bench`.
pub fn requirements_as_sets(case: &case::Case, r: &tsph_sdk::Requires) -> Vec<String> {
    let mut sets = Vec::new();
    if r.summation_density && case.sph.density != tsph_sdk::DensityMode::Summation {
        sets.push("sph.density=\"summation\"".to_string());
    }
    if r.linear_eos && case.eos.gamma != 1.0 {
        sets.push("eos.gamma=1.0".to_string());
    }
    if r.no_background_pressure && case.eos.background_pressure != 0.0 {
        sets.push("eos.background_pressure=0.0".to_string());
    }
    sets
}

/// The run options of one variant, with the settings its closure's requirements call for
/// (`adapt`) applied; returns them with the list of those settings.
fn variant_opts(
    case_path: &Path,
    closure: Option<&str>,
    sets: &[String],
    plugin_dirs: &[PathBuf],
    out: &Path,
    adapt: bool,
) -> (RunOptions, Vec<String>) {
    let mut opts = RunOptions {
        out: out.to_path_buf(),
        sets: sets.to_vec(),
        plugin_dirs: plugin_dirs.to_vec(),
        force: true,
        progress: false,
        linked: None,
        closure_override: closure.map(|c| {
            if c == "none" {
                None
            } else {
                Some(c.to_string())
            }
        }),
    };
    let adjusted = if adapt {
        requirement_sets(case_path, &opts)
    } else {
        Vec::new()
    };
    opts.sets.extend(adjusted.iter().cloned());
    (opts, adjusted)
}

/// The effective case a variant would run, as `summary.json` stores it (for `--resume`).
fn effective_case(case_path: &Path, opts: &RunOptions) -> Option<Value> {
    let (lc, _) = crate::prepare(case_path, opts).ok()?;
    let t = toml::from_str::<toml::Table>(&lc.effective_toml).ok()?;
    serde_json::to_value(t).ok()
}

/// Runs one variant into `out`.
pub fn run_variant(
    case_path: &Path,
    label: &str,
    closure: Option<&str>,
    sets: &[String],
    plugin_dirs: &[PathBuf],
    out: &Path,
    adapt: bool,
) -> Row {
    let (opts, adjusted) = variant_opts(case_path, closure, sets, plugin_dirs, out, adapt);
    eprintln!(
        "tsph: running {label}{}",
        if adjusted.is_empty() {
            String::new()
        } else {
            format!(" (adjusted: {})", adjusted.join(", "))
        }
    );
    let result = run(case_path, &opts);
    let summary = std::fs::read_to_string(out.join("summary.json"))
        .ok()
        .and_then(|t| serde_json::from_str::<Value>(&t).ok());
    let (status, reason) = match &result {
        Ok(s) => (s["status"].as_str().unwrap_or("complete").to_string(), None),
        Err(RunError::Input(e)) => ("refused".to_string(), Some(e.clone())),
        Err(RunError::Run(e)) => (
            summary
                .as_ref()
                .and_then(|s| s["status"].as_str())
                .unwrap_or("failed")
                .to_string(),
            Some(e.clone()),
        ),
    };
    let closure_name = closure
        .map(|c| c.to_string())
        .or_else(|| {
            summary
                .as_ref()
                .and_then(|s| s["closure"]["name"].as_str().map(|s| s.to_string()))
        })
        .unwrap_or_else(|| "none".into());
    Row {
        label: label.to_string(),
        closure: closure_name,
        sets: sets.to_vec(),
        adjusted,
        status,
        reason,
        summary: if matches!(result, Err(RunError::Input(_))) {
            None
        } else {
            summary
        },
        out: out.to_path_buf(),
    }
}

/// Columns of the tables: (header, summary key, better = lower |x| (true) or higher (false)).
fn columns(rows: &[Row]) -> Vec<(String, String, bool)> {
    let mut cols = vec![
        ("wall_s".to_string(), "wall_seconds".to_string(), true),
        ("steps".to_string(), "steps".to_string(), true),
        (
            "particle_steps_per_s".to_string(),
            "particle_steps_per_second".to_string(),
            false,
        ),
    ];
    let mut keys: Vec<String> = Vec::new();
    for r in rows {
        if let Some(e) = r.summary.as_ref().and_then(|s| s["errors"].as_object()) {
            for k in e.keys() {
                if !keys.contains(k) {
                    keys.push(k.clone());
                }
            }
        }
    }
    for k in keys {
        cols.push((format!("error_{k}"), format!("errors.{k}"), true));
    }
    if rows
        .iter()
        .any(|r| r.num("conservation.momentum_drift").is_some())
    {
        cols.push((
            "momentum_drift".to_string(),
            "conservation.momentum_drift".to_string(),
            true,
        ));
    }
    if rows.iter().any(|r| r.num("spectrum.slope").is_some()) {
        cols.push((
            "spectrum_slope".to_string(),
            "spectrum.slope".to_string(),
            true,
        ));
    }
    cols
}

/// Writes `<stem>.csv` and `<stem>.md`, marking the best figure of each column (bold in the
/// Markdown, listed in the CSV's `best_in`). For the spectrum slope "best" means closest to
/// `target_slope`.
pub fn write_tables(
    dir: &Path,
    stem: &str,
    title: &str,
    rows: &[Row],
    target_slope: f64,
    batch: &Batch,
) -> Result<(), String> {
    let cols = columns(rows);
    let tolerance = batch.tolerance;
    let score = |c: &(String, String, bool), r: &Row| -> Option<f64> {
        let v = r.num(&c.1)?;
        if !v.is_finite() || r.status != "complete" {
            return None;
        }
        Some(if c.0 == "spectrum_slope" {
            (v - target_slope).abs()
        } else if c.2 {
            v.abs()
        } else {
            -v
        })
    };
    let best: Vec<Option<usize>> = cols
        .iter()
        .map(|c| {
            (0..rows.len())
                .filter_map(|i| score(c, &rows[i]).map(|s| (i, s)))
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .map(|x| x.0)
        })
        .collect();
    let mut csv = String::from("label,closure,status,verdict");
    let mut md = format!("# {title}\n\n| variant | closure | status | verdict |");
    for c in &cols {
        csv.push(',');
        csv.push_str(&c.0);
        let _ = write!(md, " {} |", c.0);
    }
    csv.push_str(",adjusted,best_in,reason\n");
    md.push_str(" notes |\n|");
    for _ in 0..cols.len() + 5 {
        md.push_str("---|");
    }
    md.push('\n');
    for (i, r) in rows.iter().enumerate() {
        let verdict = r.verdict(tolerance);
        let _ = write!(
            csv,
            "{},{},{},{}",
            csv_field(&r.label),
            csv_field(&r.closure),
            csv_field(&r.status),
            csv_field(&verdict)
        );
        let _ = write!(
            md,
            "| {} | {} | {} | {verdict} |",
            r.label, r.closure, r.status
        );
        let mut best_in = Vec::new();
        for (k, c) in cols.iter().enumerate() {
            let v = r.num(&c.1);
            let text = match v {
                Some(x) if c.0 == "steps" => format!("{x:.0}"),
                Some(x) if c.0 == "wall_s" => format!("{x:.2}"),
                Some(x) if c.0 == "particle_steps_per_s" || c.0 == "momentum_drift" => {
                    format!("{x:.3e}")
                }
                Some(x) => format!("{x:+.4}"),
                None => String::new(),
            };
            let _ = write!(csv, ",{}", v.map(|x| format!("{x:e}")).unwrap_or_default());
            if best[k] == Some(i) {
                best_in.push(c.0.clone());
                let _ = write!(md, " **{text}** |");
            } else {
                let _ = write!(md, " {text} |");
            }
        }
        let reason = r.reason.clone().unwrap_or_default().replace('\n', " ");
        let _ = writeln!(
            csv,
            ",{},{},{}",
            csv_field(&r.adjusted.join(" ")),
            csv_field(&best_in.join(" ")),
            csv_field(&reason)
        );
        let mut notes = Vec::new();
        if !r.adjusted.is_empty() {
            notes.push(format!("adjusted {}", r.adjusted.join(", ")));
        }
        if !reason.is_empty() {
            notes.push(reason.replace('|', "/"));
        }
        let _ = writeln!(md, " {} |", notes.join("; "));
    }
    md.push_str("\nBold: best of the column among complete runs (lowest |error|, lowest cost, highest throughput; spectrum slope closest to the ");
    let _ = writeln!(
        md,
        "inertial-range value {target_slope}). Verdict: `accurate` when |kinetic_energy|, |velocity_l2|, |dissipation_l2| and |u_plus| (those the case has) are all ≤ {tolerance} (`--tolerance`), else `wrong` with the worst; `momentum_drift` is max_t |P(t) − P(0)| / (M U). Errors: see README, \"Outputs\"."
    );
    output::write_atomic(&dir.join(format!("{stem}.csv")), csv.as_bytes())?;
    output::write_atomic(&dir.join(format!("{stem}.md")), md.as_bytes())
}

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
            let t_end = ok.iter().filter_map(|r| r.num("t_end")).fold(0.0, f64::max);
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
            .and_then(|s| s["spectrum"]["file"].as_str())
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

/// A complete earlier run of a variant in `dir` whose effective case (every key, overrides and
/// closure parameters included) equals the one this variant would run (for `--resume`).
fn finished(
    label: &str,
    case_path: &Path,
    closure: Option<&str>,
    sets: &[String],
    plugin_dirs: &[PathBuf],
    dir: &Path,
) -> Option<Row> {
    let s: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).ok()?).ok()?;
    if s["status"] != "complete" {
        return None;
    }
    let (opts, _) = variant_opts(case_path, closure, sets, plugin_dirs, dir, true);
    if effective_case(case_path, &opts)? != s["effective_case"] {
        eprintln!(
            "tsph: {label}: the run in {} was made with another case or other settings; running it again",
            dir.display()
        );
        return None;
    }
    Some(Row {
        label: label.to_string(),
        closure: s["closure"]["name"].as_str().unwrap_or("none").to_string(),
        sets: Vec::new(),
        adjusted: Vec::new(),
        status: "complete".into(),
        reason: None,
        summary: Some(s),
        out: dir.to_path_buf(),
    })
}

/// `tsph compare`. Errors when nothing could be compared: an output folder with earlier runs
/// and neither `force` nor `resume`, or every variant failed.
pub fn compare(
    case_path: &Path,
    closures: &[String],
    sets: &[String],
    plugin_dirs: &[PathBuf],
    out: &Path,
    batch: &Batch,
) -> Result<Vec<Row>, String> {
    let lc = case::load(case_path, sets)?;
    prepare_batch_out(out, "compare", batch)?;
    let mut rows = Vec::new();
    for c in closures {
        let dir = out.join(variant_dir(c));
        if batch.resume {
            let cl = Some(c.as_str());
            if let Some(row) = finished(c, case_path, cl, sets, plugin_dirs, &dir) {
                eprintln!("tsph: {c}: reusing the complete run in {}", dir.display());
                rows.push(row);
                continue;
            }
        }
        rows.push(run_variant(
            case_path,
            c,
            Some(c),
            sets,
            plugin_dirs,
            &dir,
            true,
        ));
    }
    let dim = lc.case.dimension as usize;
    let title = format!(
        "tsph compare: {} ({}D, resolution {})",
        lc.case.name, dim, lc.case.resolution
    );
    write_tables(
        out,
        "compare",
        &title,
        &rows,
        if dim == 2 { -3.0 } else { -5.0 / 3.0 },
        batch,
    )?;
    let reference = lc.case.reference.as_ref().map(|r| {
        (
            lc.dir.join(&r.dissipation),
            r.time_column,
            r.dissipation_column,
        )
    });
    plots(out, &rows, dim, reference);
    all_failed(&rows, out)?;
    Ok(rows)
}

/// The folder a `--closure` variant runs in: its text with every character other than ASCII
/// letters, digits, `_`, `-` and `.` replaced by `_` (`sps:model=wale` → `sps_model_wale`).
pub fn variant_dir(label: &str) -> String {
    label
        .chars()
        .map(|ch| {
            if ch.is_ascii_alphanumeric() || matches!(ch, '_' | '-' | '.') {
                ch
            } else {
                '_'
            }
        })
        .collect()
}

/// An error (exit code ≠ 0) when no variant completed; the tables are written first.
fn all_failed(rows: &[Row], out: &Path) -> Result<(), String> {
    if !rows.is_empty() && rows.iter().all(|r| r.status != "complete") {
        return Err(format!(
            "no variant completed (tables with the reasons in {})",
            out.display()
        ));
    }
    Ok(())
}

/// Splits `key=a,b,c` into one `key=v` per value (commas inside brackets or quotes stay).
pub fn expand_set(set: &str) -> Result<Vec<String>, String> {
    let (key, vals) = set
        .split_once('=')
        .ok_or_else(|| format!("--set `{set}`: expected KEY=VALUE[,VALUE...]"))?;
    let mut out = Vec::new();
    let (mut depth, mut quoted, mut cur) = (0i32, false, String::new());
    for ch in vals.chars() {
        match ch {
            '"' => quoted = !quoted,
            '[' | '{' if !quoted => depth += 1,
            ']' | '}' if !quoted => depth -= 1,
            ',' if depth == 0 && !quoted => {
                out.push(format!("{key}={}", cur.trim()));
                cur.clear();
                continue;
            }
            _ => {}
        }
        cur.push(ch);
    }
    out.push(format!("{key}={}", cur.trim()));
    Ok(out)
}

/// `tsph sweep`: the product of the listed values (and closures), one row each, a table and an
/// error-versus-cost plot with the Pareto front marked.
pub fn sweep(
    case_path: &Path,
    closures: &[String],
    sets: &[String],
    plugin_dirs: &[PathBuf],
    out: &Path,
    batch: &Batch,
) -> Result<Vec<Row>, String> {
    let lc = case::load(case_path, &[])?;
    prepare_batch_out(out, "sweep", batch)?;
    let mut all_sets: Vec<String> = lc
        .case
        .sweep
        .as_ref()
        .map(|s| s.set.clone())
        .unwrap_or_default();
    all_sets.extend(sets.iter().cloned());
    let mut combos: Vec<Vec<String>> = vec![Vec::new()];
    for s in &all_sets {
        let vals = expand_set(s)?;
        combos = combos
            .into_iter()
            .flat_map(|c| {
                vals.iter()
                    .map(move |v| [c.clone(), vec![v.clone()]].concat())
            })
            .collect();
    }
    let closures: Vec<Option<String>> = if closures.is_empty() {
        vec![None]
    } else {
        closures.iter().map(|c| Some(c.clone())).collect()
    };
    let mut rows = Vec::new();
    let mut k = 0;
    for cl in &closures {
        for combo in &combos {
            let mut label = combo.join(" ");
            if let Some(c) = cl {
                label = format!("{c} {label}");
            }
            let label = label.trim().to_string();
            let dir = out.join(format!("run{k:03}"));
            k += 1;
            if batch.resume {
                let reuse = finished(&label, case_path, cl.as_deref(), combo, plugin_dirs, &dir);
                if let Some(mut row) = reuse {
                    eprintln!(
                        "tsph: {label}: reusing the complete run in {}",
                        dir.display()
                    );
                    row.sets = combo.clone();
                    rows.push(row);
                    continue;
                }
            }
            rows.push(run_variant(
                case_path,
                &label,
                cl.as_deref(),
                combo,
                plugin_dirs,
                &dir,
                true,
            ));
        }
    }
    let dim = lc.case.dimension as usize;
    write_tables(
        out,
        "sweep",
        &format!("tsph sweep: {}", lc.case.name),
        &rows,
        if dim == 2 { -3.0 } else { -5.0 / 3.0 },
        batch,
    )?;
    // Error against cost: the first of these errors that complete runs have (the velocity-field
    // error is a property of the whole field; the energy errors are single numbers that can
    // cross zero as settings change).
    let key = [
        "errors.velocity_l2",
        "errors.u_plus",
        "errors.dissipation_l2",
        "errors.decay_rate",
        "errors.kinetic_energy",
    ]
    .into_iter()
    .find(|k| {
        rows.iter()
            .any(|r| r.status == "complete" && r.num(k).is_some())
    });
    if let Some(key) = key {
        let pts: Vec<(usize, f64, f64)> = rows
            .iter()
            .enumerate()
            .filter(|(_, r)| r.status == "complete")
            .filter_map(|(i, r)| Some((i, r.num("wall_seconds")?, r.num(key)?.abs())))
            .collect();
        let front: Vec<(f64, f64)> = pts
            .iter()
            .filter(|p| {
                !pts.iter()
                    .any(|q| q.1 <= p.1 && q.2 <= p.2 && (q.1 < p.1 || q.2 < p.2))
            })
            .map(|p| (p.1, p.2))
            .collect();
        let mut series: Vec<Series> = pts
            .iter()
            .map(|p| Series {
                label: rows[p.0].label.clone(),
                xy: vec![(p.1, p.2)],
                style: Style::Points,
            })
            .collect();
        series.push(Series {
            label: "Pareto front".into(),
            xy: front,
            style: Style::Highlight,
        });
        let ylabel = format!("|{}|", key.trim_start_matches("errors."));
        let _ = xy_plot(
            &out.join("pareto.png"),
            "Error against cost",
            "wall time (s)",
            &ylabel,
            &series,
            true,
            true,
        );
    }
    all_failed(&rows, out)?;
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sweep_values_split_outside_brackets() {
        assert_eq!(
            expand_set("resolution=25,50").unwrap(),
            vec!["resolution=25", "resolution=50"]
        );
        assert_eq!(
            expand_set("spectrum.times=[1,2],[3]").unwrap(),
            vec!["spectrum.times=[1,2]", "spectrum.times=[3]"]
        );
        assert_eq!(
            expand_set("flow.reynolds=inf").unwrap(),
            vec!["flow.reynolds=inf"]
        );
    }
}
