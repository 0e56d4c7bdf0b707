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
