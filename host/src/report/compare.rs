//! `tsph compare` (one case, several closures): run each variant in turn, collect cost and
//! accuracy from its typed summary, write tables and PNG plots. A variant that fails or goes
//! unstable gets its row with the reason; the others carry on. The variant machinery here
//! (options, requirements, `--resume`) is shared with `tsph sweep` ([`super::sweep`]).

use super::figures::plots;
use super::table::write_tables;
use crate::io::summary::Summary;
use crate::{case, run, sim, RunError, RunOptions};
use serde_json::Value;
use std::path::{Path, PathBuf};

/// How `compare` and `sweep` treat an output folder that already holds runs, and when a
/// complete run counts as accurate.
#[derive(Clone, Debug)]
pub struct Batch {
    /// Overwrite earlier runs in the output folder.
    pub force: bool,
    /// Reuse variants whose folder holds a complete run of the same effective case.
    pub resume: bool,
    /// A complete run whose |error| exceeds this (in any of [`super::table::ACCURACY_ERRORS`]) is marked `wrong`.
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
    pub summary: Option<Summary>,
    /// Output folder.
    pub out: PathBuf,
}

/// Refuses an output folder that holds earlier runs unless `--force` or `--resume` says what to
/// do with them.
pub(super) fn prepare_batch_out(out: &Path, stem: &str, batch: &Batch) -> Result<(), String> {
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

/// A stored effective case read back with today's case format: keys it lacks take their
/// defaults. None when it no longer reads (a key renamed or removed since).
fn with_defaults(stored: &Value) -> Option<Value> {
    let table: toml::Table = toml::Value::try_from(stored).ok()?.try_into().ok()?;
    let case: case::Case = toml::Value::Table(table).try_into().ok()?;
    let t = toml::from_str::<toml::Table>(&toml::to_string(&case).ok()?).ok()?;
    serde_json::to_value(t).ok()
}

/// Dotted paths of the keys in `filled` that `stored` lacks.
fn added_keys(stored: &Value, filled: &Value, prefix: &str) -> Vec<String> {
    let Value::Object(f) = filled else {
        return Vec::new();
    };
    let mut keys = Vec::new();
    for (k, v) in f {
        let path = format!("{prefix}{k}");
        match stored.get(k) {
            None => keys.push(path),
            Some(sv) => keys.extend(added_keys(sv, v, &format!("{path}."))),
        }
    }
    keys
}

/// Runs one variant into `out`.
pub(super) fn run_variant(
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
    // What the run left on disk, as any later reader sees it.
    let summary = Summary::read(&out.join("summary.json")).ok();
    let (status, reason) = match &result {
        Ok(s) => (s.status.as_str().to_string(), None),
        Err(RunError::Input(e)) => ("refused".to_string(), Some(e.clone())),
        Err(RunError::Run(e)) => (
            summary
                .as_ref()
                .map_or("failed", |s| s.status.as_str())
                .to_string(),
            Some(e.clone()),
        ),
    };
    let closure_name = closure
        .map(|c| c.to_string())
        .or_else(|| summary.as_ref().map(|s| s.closure_name().to_string()))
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

/// A complete earlier run of a variant in `dir` whose effective case (every key, overrides and
/// closure parameters included) equals the one this variant would run (for `--resume`).
pub(super) fn finished(
    label: &str,
    case_path: &Path,
    closure: Option<&str>,
    sets: &[String],
    plugin_dirs: &[PathBuf],
    dir: &Path,
) -> Option<Row> {
    let s = Summary::read(&dir.join("summary.json")).ok()?;
    if !s.complete() {
        return None;
    }
    let (opts, _) = variant_opts(case_path, closure, sets, plugin_dirs, dir, true);
    let wanted = effective_case(case_path, &opts)?;
    if wanted != s.effective_case {
        // A run made before a case key existed stores no value for it. Keys are added with the
        // old behaviour as their default, so such a run is the same case when its stored case,
        // read with today's defaults, equals this one.
        let added = with_defaults(&s.effective_case)
            .filter(|filled| *filled == wanted)
            .map(|filled| added_keys(&s.effective_case, &filled, ""));
        let Some(added) = added else {
            eprintln!(
                "tsph: {label}: the run in {} was made with another case or other settings; running it again",
                dir.display()
            );
            return None;
        };
        eprintln!(
            "tsph: {label}: the run in {} predates key(s) {}; it ran with what are now their defaults",
            dir.display(),
            added.join(", ")
        );
    }
    Some(Row {
        label: label.to_string(),
        closure: s.closure_name().to_string(),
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
        batch.tolerance,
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
pub(super) fn all_failed(rows: &[Row], out: &Path) -> Result<(), String> {
    if !rows.is_empty() && rows.iter().all(|r| r.status != "complete") {
        return Err(format!(
            "no variant completed (tables with the reasons in {})",
            out.display()
        ));
    }
    Ok(())
}
