//! `tsph sweep`: the product of listed `--set` values (and closures), one run each, a table and
//! an error-against-cost plot with the Pareto front marked.

use super::compare::{all_failed, finished, prepare_batch_out, run_variant, Batch, Row};
use super::figures::pareto_plot;
use super::table::write_tables;
use crate::case;
use std::path::{Path, PathBuf};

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
        batch.tolerance,
    )?;
    pareto_plot(out, &rows);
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
