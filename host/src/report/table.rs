//! One table model ([`Table`]) with two renderers (RFC 4180 CSV and Markdown), and the
//! comparison table of `compare`/`sweep` built on it: one row per variant, one column per
//! [`Metric`], the best figure of each column marked.

use super::compare::Row;
use crate::io::summary::Summary;
use std::fmt::Write as _;
use std::path::Path;

/// One CSV field, quoted when it holds a comma, a quote or a line break (RFC 4180: inner quotes
/// doubled).
pub fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// A table: a title, headers, rows of cells (a cell's CSV text may differ from its Markdown
/// text: full precision in the CSV, a readable rounding in the Markdown), and a footnote.
#[derive(Clone, Debug, Default)]
pub struct Table {
    pub title: String,
    pub headers: Vec<String>,
    pub rows: Vec<Vec<Cell>>,
    /// Markdown only (the CSV is data).
    pub footnote: String,
}

/// One cell of a [`Table`].
#[derive(Clone, Debug, Default)]
pub struct Cell {
    /// The CSV field (unquoted).
    pub csv: String,
    /// The Markdown text.
    pub md: String,
    /// Bold in the Markdown.
    pub best: bool,
}

impl Cell {
    /// A text cell, the same in both renderings.
    pub fn text(s: &str) -> Cell {
        Cell {
            csv: s.into(),
            md: s.replace('|', "/").replace('\n', " "),
            best: false,
        }
    }
}

impl Table {
    /// RFC 4180 CSV: a header line, then one line per row.
    pub fn to_csv(&self) -> String {
        let mut out = self
            .headers
            .iter()
            .map(|h| csv_field(h))
            .collect::<Vec<_>>()
            .join(",");
        out.push('\n');
        for r in &self.rows {
            let line: Vec<String> = r.iter().map(|c| csv_field(&c.csv)).collect();
            out.push_str(&line.join(","));
            out.push('\n');
        }
        out
    }

    /// A Markdown table under a `#` title, best cells in bold, the footnote after it.
    pub fn to_markdown(&self) -> String {
        let mut md = format!("# {}\n\n|", self.title);
        for h in &self.headers {
            let _ = write!(md, " {h} |");
        }
        md.push_str("\n|");
        for _ in &self.headers {
            md.push_str("---|");
        }
        md.push('\n');
        for r in &self.rows {
            md.push('|');
            for c in r {
                if c.best {
                    let _ = write!(md, " **{}** |", c.md);
                } else {
                    let _ = write!(md, " {} |", c.md);
                }
            }
            md.push('\n');
        }
        if !self.footnote.is_empty() {
            let _ = write!(md, "\n{}\n", self.footnote);
        }
        md
    }
}

/// Errors the accuracy verdict reads: relative errors of the state (not `decay_rate`, whose
/// exact value tends to 0 as Re → ∞, so its relative error grows without the flow being wrong).
/// `u_plus` is the channel's error against its reference profile (its `log_law` error is the
/// closure model's distance from the log law, not the solver's, and is left out).
pub const ACCURACY_ERRORS: [&str; 4] =
    ["kinetic_energy", "velocity_l2", "dissipation_l2", "u_plus"];

/// Errors against reference data the verdict reads where a flow has none of
/// [`ACCURACY_ERRORS`] (no exact solution: the 3D channel against its DNS).
pub const REFERENCE_ERRORS: [&str; 2] = ["u_plus_reference", "reynolds_stress"];

/// A figure of a run that a table column shows or a plot reads.
#[derive(Clone, Debug, PartialEq)]
pub enum Metric {
    WallSeconds,
    Steps,
    ParticleStepsPerSecond,
    /// One of `errors` by name.
    Error(String),
    MomentumDrift,
    SpectrumSlope,
    /// The time reached.
    TEnd,
}

impl Metric {
    /// Its value in a summary, where it has one.
    pub fn of(&self, s: &Summary) -> Option<f64> {
        match self {
            Metric::WallSeconds => Some(s.wall_seconds),
            Metric::Steps => Some(s.steps as f64),
            Metric::ParticleStepsPerSecond => Some(s.particle_steps_per_second),
            Metric::Error(k) => s.error(k),
            Metric::MomentumDrift => s.conservation.momentum_drift,
            Metric::SpectrumSlope => s.spectrum.as_ref().and_then(|x| x.slope),
            Metric::TEnd => Some(s.t_end),
        }
    }

    /// The column header.
    pub fn header(&self) -> String {
        match self {
            Metric::WallSeconds => "wall_s".into(),
            Metric::Steps => "steps".into(),
            Metric::ParticleStepsPerSecond => "particle_steps_per_s".into(),
            Metric::Error(k) => format!("error_{k}"),
            Metric::MomentumDrift => "momentum_drift".into(),
            Metric::SpectrumSlope => "spectrum_slope".into(),
            Metric::TEnd => "t_end".into(),
        }
    }

    /// How good a value is (lower is better): |x| for errors and costs, −x for throughput,
    /// the distance from the target for a spectrum slope.
    fn score(&self, x: f64, target_slope: f64) -> f64 {
        match self {
            Metric::ParticleStepsPerSecond => -x,
            Metric::SpectrumSlope => (x - target_slope).abs(),
            _ => x.abs(),
        }
    }

    /// The Markdown rendering.
    fn format(&self, x: f64) -> String {
        match self {
            Metric::Steps => format!("{x:.0}"),
            Metric::WallSeconds => format!("{x:.2}"),
            Metric::ParticleStepsPerSecond | Metric::MomentumDrift => format!("{x:.3e}"),
            _ => format!("{x:+.4}"),
        }
    }
}

impl Row {
    /// A metric of this row's run, if it wrote a summary that has it.
    pub fn metric(&self, m: &Metric) -> Option<f64> {
        m.of(self.summary.as_ref()?)
    }

    /// Stability and accuracy in one word: `accurate`, `wrong (<key> = …)`, or the status of a
    /// run that did not complete. Stable but wrong is its own class.
    pub fn verdict(&self, tolerance: f64) -> String {
        if self.status != "complete" {
            return self.status.clone();
        }
        verdict_of(|k| self.metric(&Metric::Error(k.to_string())), tolerance)
    }
}

/// `accurate` or `wrong (<key> = …)` from a complete run's errors by name: those of
/// [`ACCURACY_ERRORS`] it has or, with none of them, those of [`REFERENCE_ERRORS`];
/// `no reference` with neither.
fn verdict_of(error: impl Fn(&str) -> Option<f64>, tolerance: f64) -> String {
    let read = |keys: &[&'static str]| -> Vec<(&'static str, f64)> {
        keys.iter().filter_map(|k| Some((*k, error(k)?))).collect()
    };
    let mut errors = read(&ACCURACY_ERRORS);
    if errors.is_empty() {
        errors = read(&REFERENCE_ERRORS);
    }
    let worst = errors
        .iter()
        .filter(|(_, v)| !(v.abs() <= tolerance))
        .max_by(|a, b| a.1.abs().total_cmp(&b.1.abs()));
    match worst {
        Some((k, v)) => format!("wrong ({k} = {v:+.3})"),
        None if !errors.is_empty() => "accurate".into(),
        None => "no reference".into(),
    }
}

/// The metric columns of a comparison: cost, every error any run reports, momentum drift and
/// spectrum slope where a run has them.
fn columns(rows: &[Row]) -> Vec<Metric> {
    let mut cols = vec![
        Metric::WallSeconds,
        Metric::Steps,
        Metric::ParticleStepsPerSecond,
    ];
    let mut keys: Vec<&String> = Vec::new();
    for s in rows.iter().filter_map(|r| r.summary.as_ref()) {
        for k in s.errors.keys() {
            if !keys.contains(&k) {
                keys.push(k);
            }
        }
    }
    cols.extend(keys.into_iter().map(|k| Metric::Error(k.clone())));
    for m in [Metric::MomentumDrift, Metric::SpectrumSlope] {
        if rows.iter().any(|r| r.metric(&m).is_some()) {
            cols.push(m);
        }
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
    tolerance: f64,
) -> Result<(), String> {
    let cols = columns(rows);
    let score = |m: &Metric, r: &Row| -> Option<f64> {
        let v = r
            .metric(m)
            .filter(|v| v.is_finite() && r.status == "complete")?;
        Some(m.score(v, target_slope))
    };
    let best: Vec<Option<usize>> = cols
        .iter()
        .map(|m| {
            (0..rows.len())
                .filter_map(|i| score(m, &rows[i]).map(|s| (i, s)))
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .map(|x| x.0)
        })
        .collect();
    let mut csv = Table::default();
    csv.headers = ["label", "closure", "status", "verdict"]
        .map(String::from)
        .to_vec();
    csv.headers.extend(cols.iter().map(Metric::header));
    let mut md = csv.clone();
    csv.headers
        .extend(["adjusted", "best_in", "reason"].map(String::from));
    md.headers[0] = "variant".into();
    md.headers.push("notes".into());
    for (i, r) in rows.iter().enumerate() {
        let verdict = r.verdict(tolerance);
        let mut cells: Vec<Cell> = [&r.label, &r.closure, &r.status, &verdict]
            .iter()
            .map(|t| Cell::text(t))
            .collect();
        let mut best_in = Vec::new();
        for (k, m) in cols.iter().enumerate() {
            let v = r.metric(m);
            let is_best = best[k] == Some(i);
            if is_best {
                best_in.push(m.header());
            }
            cells.push(Cell {
                csv: v.map(|x| format!("{x:e}")).unwrap_or_default(),
                md: v.map(|x| m.format(x)).unwrap_or_default(),
                best: is_best,
            });
        }
        let reason = r.reason.clone().unwrap_or_default().replace('\n', " ");
        let mut notes = Vec::new();
        if !r.adjusted.is_empty() {
            notes.push(format!("adjusted {}", r.adjusted.join(", ")));
        }
        if !reason.is_empty() {
            notes.push(reason.clone());
        }
        // The run's warnings (summary.json has the full text), short: the table is for scanning.
        let mach = r.summary.as_ref().and_then(|s| s.conservation.max_mach);
        if let Some(m) = mach.filter(|&m| m > crate::io::summary::MACH_WARN) {
            notes.push(format!(
                "max Mach {m:.2} > {}",
                crate::io::summary::MACH_WARN
            ));
        }
        md.rows.push(cells.clone());
        md.rows
            .last_mut()
            .unwrap()
            .push(Cell::text(&notes.join("; ")));
        cells.extend([r.adjusted.join(" "), best_in.join(" "), reason].map(|t| Cell::text(&t)));
        csv.rows.push(cells);
    }
    md.title = title.into();
    md.footnote = format!(
        "Bold: best of the column among complete runs (lowest |error|, lowest cost, highest throughput; spectrum slope closest to the inertial-range value {target_slope}). Verdict: `accurate` when |kinetic_energy|, |velocity_l2|, |dissipation_l2| and |u_plus| (those the case has; without any of them, |u_plus_reference| and |reynolds_stress|) are all ≤ {tolerance} (`--tolerance`), else `wrong` with the worst; `momentum_drift` is max_t |P(t) − P(0)| / (M U). Errors: see README, \"Outputs\"."
    );
    crate::io::write_atomic(&dir.join(format!("{stem}.csv")), csv.to_csv().as_bytes())?;
    crate::io::write_atomic(&dir.join(format!("{stem}.md")), md.to_markdown().as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The verdict reads the solution errors and falls back to the reference errors only
    /// without any: a 3D channel (no exact solution) is judged by its DNS errors, a 2D channel
    /// with an exact model solution by that alone; a NaN error is wrong, not accurate.
    #[test]
    fn verdict_falls_back_to_reference_errors() {
        let of = |e: &'static [(&'static str, f64)]| {
            verdict_of(move |k| e.iter().find(|p| p.0 == k).map(|p| p.1), 0.1)
        };
        assert_eq!(of(&[("log_law", 0.5)]), "no reference");
        assert_eq!(
            of(&[("u_plus_reference", 0.05), ("reynolds_stress", 0.4)]),
            "wrong (reynolds_stress = +0.400)"
        );
        assert_eq!(of(&[("u_plus_reference", 0.05)]), "accurate");
        assert_eq!(
            of(&[("u_plus", 0.05), ("u_plus_reference", 0.5)]),
            "accurate"
        );
        assert!(of(&[("velocity_l2", f64::NAN)]).starts_with("wrong"));
    }

    /// Both renderers: CSV quoting (RFC 4180) and Markdown bold and escaping.
    #[test]
    fn table_renders_csv_and_markdown() {
        let t = Table {
            title: "T".into(),
            headers: vec!["a".into(), "b".into()],
            rows: vec![vec![
                Cell::text("x,\"y\""),
                Cell {
                    csv: "1e0".into(),
                    md: "+1.0000".into(),
                    best: true,
                },
            ]],
            footnote: "n".into(),
        };
        assert_eq!(t.to_csv(), "a,b\n\"x,\"\"y\"\"\",1e0\n");
        assert_eq!(
            t.to_markdown(),
            "# T\n\n| a | b |\n|---|---|\n| x,\"y\" | **+1.0000** |\n\nn\n"
        );
    }
}
