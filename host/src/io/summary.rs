//! `summary.json`, typed: the driver builds a [`Summary`], writes it last and atomically
//! (its presence with `status` marks a run as finished), and `compare`, `sweep` and `--resume`
//! read it back with [`Summary::read`], never by key strings. Free-form parts stay JSON values:
//! the effective case and the closure's parameters (TOML tables whose keys belong to the case
//! format and to each plugin), and the statistics' reference block.
//!
//! JSON has no NaN or infinity: a non-finite figure is written as `null` and read back as NaN
//! (errors) or `None` (the optional figures).

use crate::analysis::spectrum::Interpolation;
use crate::case::Slip;
use crate::sim::PhaseTimes;
use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::Path;

/// A flow's error measures by name (`errors` in `summary.json`).
pub type Errors = BTreeMap<String, f64>;

/// How a run ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    /// Reached `t_end`.
    Complete,
    /// Stopped cleanly before `t_end` (`time.max_steps`).
    Incomplete,
    /// A stability check failed (the instability block says which).
    Unstable,
    /// Stopped by a signal; the last checkpoint is kept.
    Interrupted,
    /// Any other error (a closure's, an output file's).
    Failed,
}

impl Status {
    /// The word `summary.json` and the tables use.
    pub fn as_str(self) -> &'static str {
        match self {
            Status::Complete => "complete",
            Status::Incomplete => "incomplete",
            Status::Unstable => "unstable",
            Status::Interrupted => "interrupted",
            Status::Failed => "failed",
        }
    }
}

/// The whole of `summary.json`.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Summary {
    pub case: String,
    pub case_file: String,
    pub status: Status,
    pub error: Option<String>,
    pub instability: Option<InstabilityReport>,
    /// The closure that ran (as in `provenance`), `null` without one.
    pub closure: Option<ClosureReport>,
    pub dimension: usize,
    pub particles: usize,
    /// Wall particles are listed and sorted but get no force pass; throughput counts all.
    /// (Absent from files written before walls existed: read as `particles`.)
    #[serde(default)]
    pub fluid_particles: usize,
    pub steps: u64,
    /// The time reached.
    pub t_end: f64,
    pub restarted_from: Option<StepTime>,
    pub wall_seconds: f64,
    pub threads: usize,
    /// The pair passes' instruction set ([`crate::simd`]: `baseline`, `avx2`, `avx2+lanes`,
    /// `avx512vl+lanes`, `avx512+lanes8`; empty in summaries written before it was recorded).
    #[serde(default)]
    pub simd: String,
    /// The host ([`crate::bench::machine`]: CPU, family and model, vector extensions, caches):
    /// wall times of different hosts are not comparable. Null in summaries written before it.
    #[serde(default)]
    pub machine: Value,
    pub particle_steps_per_second: f64,
    pub pair_interactions_per_second: f64,
    pub pairs_per_step: usize,
    pub pair_passes_per_step: u64,
    pub neighbour_rebuilds: u64,
    /// The active list's layout as the run ended (`Sim::pair_geometry_layout`: `stored`,
    /// `indexed`, `indices` or `computed`; `sph.pair_geometry` resolved); empty in summaries
    /// older than it.
    #[serde(default)]
    pub pair_geometry: String,
    /// The force loop's term set as the run ended (`physics::forces`: `default`, `plain`,
    /// `eddy`, `inviscid`, `own_continuity`, `none`, or `general`, the scalar loop that tests
    /// each term per pair); empty in summaries older than it.
    #[serde(default)]
    pub force_terms: String,
    /// Peak resident memory of the process (Linux `VmHWM`), and per particle.
    #[serde(default)]
    pub peak_rss_bytes: Option<u64>,
    #[serde(default)]
    pub peak_rss_bytes_per_particle: Option<f64>,
    pub phase_seconds: PhaseTimes,
    /// The flow's errors and those against the case's reference (complete runs only).
    #[serde(with = "nan_as_null")]
    pub errors: Errors,
    /// Why the case's reference could not be read at the end (checked before the run).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reference_unreadable: Option<String>,
    pub conservation: Conservation,
    /// What makes a complete run's results doubtful though nothing stopped it (printed at the
    /// end of `tsph run` too): today a Mach number above [`MACH_WARN`].
    #[serde(default)]
    pub warnings: Vec<String>,
    /// The closure's monitors (`Spec::monitors`): last and largest value over the energy rows.
    #[serde(default)]
    pub closure_monitors: BTreeMap<String, MonitorSummary>,
    pub walls: Option<WallsSummary>,
    /// The particle relaxation before the run (`flow.relax`; absent when not run, and on a
    /// restarted run, which starts from the checkpoint's positions).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub relaxation: Option<crate::sim::RelaxReport>,
    /// The last spectrum written (also the last of `spectra`).
    pub spectrum: Option<SpectrumEntry>,
    pub spectra: Vec<SpectrumEntry>,
    /// The dissipation reference file, where the case names one.
    pub reference: Option<String>,
    pub checkpoint: Option<String>,
    /// Profiles of a statistically steady run (complete runs with `[statistics]` and walls).
    pub statistics: Option<StatisticsSummary>,
    pub provenance: Provenance,
    /// The case as it ran: every key, overrides applied (compared by `--resume`).
    pub effective_case: Value,
}

/// A step and its time.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct StepTime {
    pub step: u64,
    pub t: f64,
}

/// What failed, where, and what was kept.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct InstabilityReport {
    pub step: u64,
    pub t: f64,
    pub check: String,
    pub field: String,
    /// Ids of the first particles affected.
    pub particles: Vec<u64>,
    pub closure: Option<String>,
    pub message: String,
    /// The offending particles and their neighbours.
    pub snapshot: Option<String>,
    pub last_checkpoint: Option<String>,
}

/// The closure library of a run.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ClosureReport {
    pub name: String,
    pub version: String,
    pub sdk_version: String,
    /// `null` for a closure linked in-process (tests, the boundary benchmark).
    pub library: Option<String>,
    pub sha256: Option<String>,
    /// The effective parameters (defaults filled in).
    pub params: Value,
}

/// Build and input provenance.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Provenance {
    pub tsph_version: String,
    pub git_commit: String,
    pub rustc: String,
    pub sdk_abi_version: String,
    pub case_file: String,
    pub case_sha256: Option<String>,
    pub closure: Option<ClosureReport>,
}

/// The Mach number above which a run is warned about: weak compressibility wants Ma ≲ 0.1
/// (density varies by about Ma², 1 %); at 0.3 it varies by about 10 % and the flow's
/// compressional energy is no longer small (the 8×8 field at Re = ∞ without a closure passes
/// Ma 1 at 128²), so the results describe a compressible flow the case did not ask for.
pub const MACH_WARN: f64 = 0.3;

/// Drifts of the invariants over the energy rows.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct Conservation {
    /// max_t |P(t) − P(0)| / (M U).
    pub momentum_drift: Option<f64>,
    /// max_t |E_tot(t) − E_tot(0)| / E_tot(0), kinetic + EOS + model energy (null from rest).
    pub total_energy_drift: Option<f64>,
    /// The largest Mach number |u|_max / c0 over the energy rows, and its time.
    #[serde(default)]
    pub max_mach: Option<f64>,
    #[serde(default)]
    pub max_mach_t: Option<f64>,
}

/// One closure monitor over a run.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct MonitorSummary {
    pub last: Option<f64>,
    pub max: Option<f64>,
}

/// The walls of a run.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct WallsSummary {
    pub layers: usize,
    pub wall_particles: usize,
    pub slip: Slip,
    /// Fluid particles found outside the walls.
    pub crossed: usize,
    pub fluid_mass: f64,
    /// The walls' force on the fluid.
    pub force: [f64; 3],
    /// Mean wall shear stress per unit area and density (u_τ²), with a body force along x.
    pub shear_stress: Option<f64>,
    pub u_tau: Option<f64>,
    /// F_walls,x / (g_x M) + 1 (0 once steady).
    pub force_balance: Option<f64>,
}

/// One spectrum file and its fit.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SpectrumEntry {
    pub t: f64,
    pub file: String,
    /// Slope of log E against log k over [k_min, k_max]; `null` with fewer than two points.
    pub slope: Option<f64>,
    pub k_min: usize,
    pub k_max: usize,
    pub grid: usize,
    pub interpolation: Interpolation,
}

/// Profiles of a statistically steady wall-bounded run.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct StatisticsSummary {
    pub samples: u64,
    pub bins: usize,
    /// u_τ of the force balance, √(g_x H/2).
    pub u_tau_force: f64,
    pub re_tau: Option<f64>,
    pub profiles: Option<String>,
    /// `{file, u_plus_l2, bins}` against the case's reference profile, `{unreadable}`, or null.
    pub reference: Value,
    /// `{file, uu, vv, ww, uv, l2, bins}`: relative L2 errors of the Reynolds stresses in wall
    /// units against the case's reference stresses, `{unreadable}`, or null.
    #[serde(default)]
    pub reference_stress: Value,
}

impl Summary {
    /// Reads a `summary.json`, also one written by an earlier tsph (the fields added since
    /// read as their defaults; a file without walls has only fluid particles).
    pub fn read(path: &Path) -> Result<Summary, String> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
        let mut s: Summary =
            serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?;
        if s.fluid_particles == 0 {
            s.fluid_particles = s.particles;
        }
        Ok(s)
    }

    /// Writes it atomically.
    pub fn write(&self, path: &Path) -> Result<(), String> {
        let text = serde_json::to_string_pretty(self).map_err(|e| e.to_string())?;
        super::write_atomic(path, text.as_bytes())
    }

    /// The JSON as written (for callers that print or inspect it).
    pub fn to_json(&self) -> Value {
        serde_json::to_value(self).unwrap_or(Value::Null)
    }

    /// Whether the run reached `t_end`.
    pub fn complete(&self) -> bool {
        self.status == Status::Complete
    }

    /// The closure's name, or "none".
    pub fn closure_name(&self) -> &str {
        self.closure.as_ref().map_or("none", |c| c.name.as_str())
    }

    /// An error by name, where it is a number.
    pub fn error(&self, name: &str) -> Option<f64> {
        self.errors.get(name).copied().filter(|v| !v.is_nan())
    }
}

/// f64 map values: non-finite as `null`, and `null` read back as NaN.
mod nan_as_null {
    use serde::{Deserialize, Deserializer, Serializer};
    use std::collections::BTreeMap;

    pub fn serialize<S: Serializer>(m: &BTreeMap<String, f64>, s: S) -> Result<S::Ok, S::Error> {
        s.collect_map(m.iter().map(|(k, v)| (k, v.is_finite().then_some(*v))))
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<BTreeMap<String, f64>, D::Error> {
        let m: BTreeMap<String, Option<f64>> = Deserialize::deserialize(d)?;
        Ok(m.into_iter()
            .map(|(k, v)| (k, v.unwrap_or(f64::NAN)))
            .collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Non-finite errors survive the JSON round trip as NaN; statuses as their words.
    #[test]
    fn errors_and_status_round_trip() {
        let mut e = Errors::new();
        e.insert("a".into(), 0.25);
        e.insert("b".into(), f64::NAN);
        #[derive(Serialize, Deserialize)]
        struct T {
            #[serde(with = "nan_as_null")]
            e: Errors,
            s: Status,
        }
        let text = serde_json::to_string(&T {
            e,
            s: Status::Unstable,
        })
        .unwrap();
        assert_eq!(text, r#"{"e":{"a":0.25,"b":null},"s":"unstable"}"#);
        let back: T = serde_json::from_str(&text).unwrap();
        assert_eq!(back.e["a"], 0.25);
        assert!(back.e["b"].is_nan());
        assert_eq!(back.s, Status::Unstable);
    }
}
