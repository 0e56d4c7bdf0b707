//! `tsph collect` (finished runs, any settings): the tables and plots of `tsph compare` for run
//! folders that already exist, so that runs made with different host settings, cases of the
//! same flow or at different times (a scheme switched off with `--set`, a restarted run) can
//! be set side by side. Nothing is run; each folder's `summary.json` and `energy.csv` are read.

use super::compare::{Batch, Row};
use super::figures::plots;
use super::table::write_tables;
use crate::io::summary::Summary;
use std::path::{Path, PathBuf};

/// One `RUN[=LABEL]` argument: the folder, and the label (default: the folder's name).
pub fn parse_run(arg: &str) -> (PathBuf, String) {
    match arg.rsplit_once('=') {
        Some((dir, label)) if !label.is_empty() => (PathBuf::from(dir), label.to_string()),
        _ => {
            let dir = PathBuf::from(arg);
            let label = dir
                .file_name()
                .map_or_else(|| arg.to_string(), |n| n.to_string_lossy().into_owned());
            (dir, label)
        }
    }
}

/// The row of a finished run folder, from its summary.
fn row_of(dir: &Path, label: &str) -> Result<(Row, Summary), String> {
    let s = Summary::read(&dir.join("summary.json"))
        .map_err(|e| format!("{e} ({} is not a finished tsph run folder)", dir.display()))?;
    let row = Row {
        label: label.to_string(),
        closure: s.closure_name().to_string(),
        sets: Vec::new(),
        adjusted: Vec::new(),
        status: s.status.as_str().to_string(),
        // A restarted run's wall time and throughput are the restart's alone: say so.
        reason: s.error.clone().or_else(|| {
            let r = s.restarted_from.as_ref()?;
            Some(format!(
                "restarted from t = {:.4}: wall_s is the restart's",
                r.t
            ))
        }),
        summary: Some(s.clone()),
        out: dir.to_path_buf(),
    };
    Ok((row, s))
}

/// The ε(t) reference curve of the first run that names one: its path as the run resolved it
/// (relative to the folder the run was started from) and its columns.
fn reference_of(summaries: &[Summary]) -> Option<(PathBuf, usize, usize)> {
    summaries.iter().find_map(|s| {
        let path = PathBuf::from(s.reference.as_ref()?);
        let r = s.effective_case.get("reference")?;
        let col = |k: &str| r.get(k).and_then(|v| v.as_u64()).map(|v| v as usize);
        Some((path, col("time_column")?, col("dissipation_column")?))
    })
}

/// `tsph collect`: `compare.csv`, `compare.md` and the plots of the given run folders in `out`.
/// Errors on a folder without a readable summary (naming it), on runs of different dimensions
/// and on an `out` that holds earlier tables unless `force`.
pub fn collect(runs: &[String], out: &Path, batch: &Batch) -> Result<Vec<Row>, String> {
    if runs.is_empty() {
        return Err("no run folders given".into());
    }
    let mut rows = Vec::new();
    let mut summaries = Vec::new();
    for arg in runs {
        let (dir, label) = parse_run(arg);
        let (row, s) = row_of(&dir, &label)?;
        rows.push(row);
        summaries.push(s);
    }
    let dim = summaries[0].dimension;
    if let Some(s) = summaries.iter().find(|s| s.dimension != dim) {
        return Err(format!(
            "the runs mix dimensions ({dim}D and {}D: {})",
            s.dimension, s.case
        ));
    }
    if out.join("compare.csv").exists() && !batch.force {
        return Err(format!(
            "{} holds earlier tables; pass --force to overwrite them or choose another --out",
            out.display()
        ));
    }
    std::fs::create_dir_all(out).map_err(|e| format!("cannot create {}: {e}", out.display()))?;
    let mut cases: Vec<&str> = Vec::new();
    for s in &summaries {
        if !cases.contains(&s.case.as_str()) {
            cases.push(&s.case);
        }
    }
    let title = format!("tsph collect: {} ({dim}D)", cases.join(", "));
    let slope = if dim == 2 { -3.0 } else { -5.0 / 3.0 };
    write_tables(out, "compare", &title, &rows, slope, batch.tolerance)?;
    plots(out, &rows, dim, reference_of(&summaries));
    Ok(rows)
}

/// The last spectrum of a finished run folder, `E[k]` for k = 0, 1, … (its file's `k,energy`
/// rows; lines starting with `#` skipped), and the summary's entry for it.
fn last_spectrum(dir: &Path) -> Result<(Vec<f64>, crate::io::summary::SpectrumEntry), String> {
    let s = Summary::read(&dir.join("summary.json"))
        .map_err(|e| format!("{e} ({} is not a finished tsph run folder)", dir.display()))?;
    let sp = s
        .spectrum
        .ok_or_else(|| format!("{} wrote no spectrum", dir.display()))?;
    let path = dir.join(&sp.file);
    let text = std::fs::read_to_string(&path)
        .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let mut e = Vec::new();
    for (n, line) in text.lines().enumerate().skip(1) {
        if line.starts_with('#') || line.trim().is_empty() {
            continue;
        }
        let mut cols = line.split(',');
        let (k, v) = (cols.next(), cols.next());
        let parsed = k
            .and_then(|k| k.trim().parse::<usize>().ok())
            .zip(v.and_then(|v| v.trim().parse::<f64>().ok()));
        match parsed {
            Some((k, v)) if k == e.len() => e.push(v),
            _ => {
                return Err(format!(
                    "{}:{}: not a `k,energy` row",
                    path.display(),
                    n + 1
                ))
            }
        }
    }
    Ok((e, sp))
}

/// `tsph slope`: each run's last spectrum refitted over `k_min ≤ k ≤ k_max` (runs at different
/// resolutions fit different bands by default, k up to N/4, so their own slopes do not compare),
/// written to `out` as CSV: `label,t,k_min,k_max,slope,own_k_min,own_k_max,own_slope`.
/// Returns the refitted slopes (`None` with fewer than two points in the band).
pub fn refit_slopes(
    runs: &[String],
    band: (usize, usize),
    out: &Path,
) -> Result<Vec<(String, Option<f64>)>, String> {
    if runs.is_empty() {
        return Err("no run folders given".into());
    }
    if band.0 < 1 || band.1 <= band.0 {
        return Err(format!(
            "--k must be K_MIN-K_MAX with 1 <= K_MIN < K_MAX, got {}-{}",
            band.0, band.1
        ));
    }
    let fmt = |x: Option<f64>| x.map_or(String::new(), |x| format!("{x:e}"));
    let mut csv = String::from("label,t,k_min,k_max,slope,own_k_min,own_k_max,own_slope\n");
    let mut res = Vec::new();
    for arg in runs {
        let (dir, label) = parse_run(arg);
        let (e, sp) = last_spectrum(&dir)?;
        let slope = crate::analysis::spectrum::slope(&e, band.0, band.1);
        csv += &format!(
            "{label},{:e},{},{},{},{},{},{}\n",
            sp.t,
            band.0,
            band.1,
            fmt(slope),
            sp.k_min,
            sp.k_max,
            fmt(sp.slope)
        );
        res.push((label, slope));
    }
    crate::io::write_atomic(out, csv.as_bytes())
        .map_err(|e| format!("cannot write {}: {e}", out.display()))?;
    Ok(res)
}
