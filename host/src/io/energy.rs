//! `energy.csv`: one row of [`Diag`] per output interval.

use super::write_atomic;
use crate::analysis::diagnostics::{dissipation_series, Diag};
use std::fmt::Write as _;
use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};

/// The energy table: rows are appended as the run goes (so a crash keeps them), and the file is
/// rewritten atomically at the end with central-difference dissipation.
pub struct EnergyCsv {
    file: File,
    path: PathBuf,
    dim: usize,
    monitors: Vec<String>,
    last: Option<(f64, f64)>,
}

impl EnergyCsv {
    fn header(dim: usize, monitors: &[String]) -> String {
        let mut h = String::from(
            "t,kinetic_energy,kinetic_energy_exact,dissipation,enstrophy,dissipation_enstrophy,dissipation_model,momentum_x,momentum_y",
        );
        if dim == 3 {
            h.push_str(",momentum_z");
        }
        h.push_str(",max_mach,step,dt,compressional_energy,model_energy,total_energy");
        for m in monitors {
            let _ = write!(h, ",closure_{m}");
        }
        h.push('\n');
        h
    }

    fn line(dim: usize, d: &Diag) -> String {
        let mut s = format!(
            "{:.17e},{:.17e},{:.17e},{:.17e},{:.17e},{:.17e},{:.17e},{:.17e},{:.17e}",
            d.t,
            d.kinetic_energy,
            d.kinetic_energy_exact,
            d.dissipation,
            d.enstrophy,
            d.dissipation_enstrophy,
            d.dissipation_model,
            d.momentum[0],
            d.momentum[1]
        );
        if dim == 3 {
            let _ = write!(s, ",{:.17e}", d.momentum[2]);
        }
        let _ = write!(
            s,
            ",{:.17e},{},{:.17e},{:.17e},{:.17e},{:.17e}",
            d.max_mach,
            d.step,
            d.dt,
            d.compressional_energy,
            d.model_energy,
            d.total_energy()
        );
        for m in &d.monitors {
            let _ = write!(s, ",{m:.17e}");
        }
        s.push('\n');
        s
    }

    /// Creates `energy.csv` with its header (`monitors`: the closure's monitor names).
    pub fn create(dir: &Path, dim: usize, monitors: Vec<String>) -> Result<EnergyCsv, String> {
        let path = dir.join("energy.csv");
        let mut file =
            File::create(&path).map_err(|e| format!("cannot create {}: {e}", path.display()))?;
        file.write_all(Self::header(dim, &monitors).as_bytes())
            .map_err(|e| e.to_string())?;
        Ok(EnergyCsv {
            file,
            path,
            dim,
            monitors,
            last: None,
        })
    }

    /// Appends a row (dissipation by backward difference).
    pub fn row(&mut self, d: &Diag) -> Result<(), String> {
        let mut d = d.clone();
        if let Some((t, e)) = self.last {
            d.dissipation = -(d.kinetic_energy - e) / (d.t - t);
        }
        self.last = Some((d.t, d.kinetic_energy));
        self.file
            .write_all(Self::line(self.dim, &d).as_bytes())
            .map_err(|e| format!("cannot write energy.csv: {e}"))
    }

    /// Flushes to disk.
    pub fn sync(&mut self) {
        let _ = self.file.sync_data();
    }

    /// Rewrites the file atomically from all rows, with central-difference dissipation.
    pub fn finish(&mut self, rows: &mut [Diag]) -> Result<(), String> {
        dissipation_series(rows);
        let mut s = Self::header(self.dim, &self.monitors);
        for r in rows.iter() {
            s.push_str(&Self::line(self.dim, r));
        }
        write_atomic(&self.path, s.as_bytes())
    }
}
