//! The end of a run: outputs closed, profiles written, and the typed [`Summary`] built from the
//! state, the energy rows and the flow's errors, then written last and atomically.

use super::{Driver, Restart, Stop};
use crate::analysis::diagnostics::Diag;
use crate::analysis::reference;
use crate::case::LoadedCase;
use crate::closures;
use crate::flow;
use crate::io::checkpoint;
use crate::io::summary::*;
use crate::sim::Sim;
use crate::RunError;
use serde_json::{json, Value};
use std::collections::BTreeMap;
use tsph_sdk::{Dim, Vector};

/// Provenance of this build and run: versions, commit, case hash, closure library hash.
pub(super) fn provenance(lc: &LoadedCase, closure: Option<&closures::Instance>) -> Provenance {
    Provenance {
        tsph_version: env!("CARGO_PKG_VERSION").into(),
        git_commit: env!("TSPH_GIT_COMMIT").into(),
        rustc: env!("TSPH_RUSTC_VERSION").into(),
        sdk_abi_version: tsph_sdk::SDK_VERSION.into(),
        case_file: lc.path.display().to_string(),
        case_sha256: checkpoint::file_sha256(&lc.path),
        closure: closure.map(|c| ClosureReport {
            name: c.info.name.to_string(),
            version: c.info.version.to_string(),
            sdk_version: c.info.sdk_version.to_string(),
            library: c.path.as_ref().map(|p| p.display().to_string()),
            sha256: c.path.as_ref().and_then(|p| checkpoint::file_sha256(p)),
            params: toml::from_str::<toml::Table>(&c.effective_params)
                .ok()
                .and_then(|t| serde_json::to_value(t).ok())
                .unwrap_or(Value::Null),
        }),
    }
}

impl<D: Dim> Driver<'_, D> {
    /// Closes the outputs and writes `summary.json` (last, atomically).
    pub(super) fn finish(
        mut self,
        failure: Result<(), Stop>,
        wall: f64,
        restart: Option<&Restart>,
    ) -> Result<Summary, RunError> {
        self.energy.sync();
        if let Err(e) = self.energy.finish(&mut self.rows) {
            eprintln!("tsph: warning: {e}");
        }
        // On a blow-up: a snapshot of the offending particles and their neighbours.
        let mut unstable_file = None;
        if let Err(Stop {
            instability: Some(bad),
            ..
        }) = &failure
        {
            let idx = self.sim.with_neighbours(&bad.indices);
            if self
                .snaps
                .write_subset(&self.sim, &idx, "unstable_particles.vtu")
                .is_ok()
            {
                unstable_file = Some("unstable_particles.vtu");
            }
        }
        let mut summary = self.summary(&failure, wall, unstable_file, restart);
        if summary.complete() {
            summary.statistics = self.write_profiles();
        }
        // The profile's error against its reference is an error of the run like the flow's.
        if let Some(l2) = summary
            .statistics
            .as_ref()
            .and_then(|s| s.reference["u_plus_l2"].as_f64())
        {
            summary.errors.insert("u_plus_reference".into(), l2);
        }
        if let Some(l2) = summary
            .statistics
            .as_ref()
            .and_then(|s| s.reference_stress["l2"].as_f64())
        {
            summary.errors.insert("reynolds_stress".into(), l2);
        }
        summary
            .write(&self.out.join("summary.json"))
            .map_err(RunError::Run)?;
        match failure {
            Ok(()) => Ok(summary),
            Err(e) => Err(RunError::Run(e.message)),
        }
    }

    /// `profiles.csv`/`.png` of a complete run with `[statistics]`, and the summary's block:
    /// samples, bins, the u_τ of the force balance and Re_τ (none without statistics).
    fn write_profiles(&self) -> Option<StatisticsSummary> {
        let (Some(p), Some(w)) = (&self.profiles, self.sim.layout.walls) else {
            return None;
        };
        let (sim, case) = (&self.sim, &self.lc.case);
        let height = sim.layout.fluid_box[w.spec.axis];
        let u_tau = (sim.body_force.get(0).abs() * 0.5 * height).sqrt();
        let nu = sim.pr.nu;
        let rows = p.rows(height, u_tau, nu);
        let mut refs: Vec<(String, Vec<(f64, f64)>)> = Vec::new();
        if let Some((label, t)) = flow::of(case).reference_profile(case) {
            refs.push((label.into(), t));
        }
        let sel = case.statistics.as_ref()?;
        let mut dns = Value::Null;
        if let Some(file) = &sel.reference {
            let path = self.lc.dir.join(file);
            match crate::analysis::statistics::read_profile(&path, sel.reference_columns) {
                Ok(t) => {
                    let (l2, n) = crate::analysis::statistics::reference_error(&rows, &t);
                    dns = json!({"file": path.display().to_string(), "u_plus_l2": l2, "bins": n});
                    refs.push((file.clone(), t));
                }
                Err(e) => dns = json!({ "unreadable": e }),
            }
        }
        let written = p.write(self.out, height, u_tau, nu, &refs);
        if let Err(e) = &written {
            eprintln!("tsph: warning: profiles: {e}");
        }
        let stress = self.stress_against_reference(&rows, height, u_tau);
        Some(StatisticsSummary {
            samples: p.samples as u64,
            bins: p.bins,
            u_tau_force: u_tau,
            re_tau: (nu > 0.0).then(|| u_tau * 0.5 * height / nu),
            profiles: written.is_ok().then(|| "profiles.csv".into()),
            reference: dns,
            reference_stress: stress,
        })
    }

    /// `stresses.png`, and `{file, uu, vv, ww, uv, l2, bins}` (relative L2 errors of the
    /// Reynolds stresses in wall units) against the case's `statistics.reference_stress`,
    /// `{unreadable}`, or null without one.
    fn stress_against_reference(&self, rows: &[[f64; 12]], height: f64, u_tau: f64) -> Value {
        use crate::analysis::statistics::{read_table, stress_error, write_stress_plot};
        let Some(sel) = self.lc.case.statistics.as_ref() else {
            return Value::Null;
        };
        let table = sel.reference_stress.as_ref().map(|file| {
            let path = self.lc.dir.join(file);
            (
                path.clone(),
                read_table(&path, &sel.reference_stress_columns),
            )
        });
        let t = match &table {
            Some((_, Ok(t))) => Some(t.as_slice()),
            _ => None,
        };
        if let Err(e) = write_stress_plot(rows, self.out, height, u_tau, t) {
            eprintln!("tsph: warning: stresses: {e}");
        }
        match table {
            None => Value::Null,
            Some((_, Err(e))) => json!({ "unreadable": e }),
            Some((path, Ok(t))) => {
                let (each, all, n) = stress_error(rows, &t, height, u_tau);
                json!({"file": path.display().to_string(), "uu": each[0], "vv": each[1],
                       "ww": each[2], "uv": each[3], "l2": all, "bins": n})
            }
        }
    }

    /// The flow's errors and the reference errors of a complete run, and why the reference
    /// could not be read, if it could not.
    fn errors(&self) -> (Errors, Option<String>) {
        let (sim, case, rows) = (&self.sim, &self.lc.case, &self.rows);
        let e_rows: Vec<(f64, f64)> = rows.iter().map(|r| (r.t, r.kinetic_energy)).collect();
        let (pos, vel) = sim.state3();
        let end = flow::State {
            t: sim.t,
            pos: &pos,
            vel: &vel,
        };
        let mut errors = flow::of(case).errors(case, &e_rows, &end);
        let Some(r) = &case.reference else {
            return (errors, None);
        };
        let path = self.lc.dir.join(&r.dissipation);
        match reference::Curve::read(&path, r.time_column, r.dissipation_column) {
            Ok(curve) => {
                let t: Vec<f64> = rows.iter().map(|r| r.t).collect();
                let e: Vec<f64> = rows.iter().map(|r| r.dissipation).collect();
                if let Some((l2, pk, pt)) = reference::dissipation_errors(&t, &e, &curve) {
                    errors.insert("dissipation_l2".into(), l2);
                    errors.insert("dissipation_peak".into(), pk);
                    errors.insert("dissipation_peak_time".into(), pt);
                }
                (errors, None)
            }
            // Checked before the run; a file removed during the run is reported, not hidden.
            Err(e) => (errors, Some(e)),
        }
    }

    /// `summary.json`'s content (without the statistics block, which `finish` adds).
    fn summary(
        &self,
        failure: &Result<(), Stop>,
        wall: f64,
        unstable_file: Option<&str>,
        restart: Option<&Restart>,
    ) -> Summary {
        let (sim, case, lc, out, st) = (&self.sim, &self.lc.case, self.lc, self.out, &self.st);
        let n = sim.n() as f64;
        // This process's steps (a restart's throughput is its own, not the whole run's steps
        // over the last part's wall time).
        let steps = (sim.step - self.since.0) as f64;
        let pairs = (sim.pair_interactions - self.since.1) as f64;
        let complete = failure.is_ok() && sim.t >= case.t_end * (1.0 - 1e-12);
        let (errors, reference_unreadable) = if complete {
            self.errors()
        } else {
            (Errors::new(), None)
        };
        let status = match failure {
            Ok(()) if complete => Status::Complete,
            Ok(()) => Status::Incomplete,
            Err(s) => s.status,
        };
        let checkpoint = out
            .join(checkpoint::FILE)
            .exists()
            .then(|| checkpoint::FILE.to_string());
        let instability = match failure {
            Err(Stop {
                instability: Some(b),
                message,
                ..
            }) => Some(InstabilityReport {
                step: sim.step,
                t: sim.t,
                check: b.check.clone(),
                field: b.field.clone(),
                particles: b.particles.clone(),
                closure: sim.closure.as_ref().map(|c| c.info.name.to_string()),
                message: message.clone(),
                snapshot: unstable_file.map(String::from),
                last_checkpoint: checkpoint.clone(),
            }),
            _ => None,
        };
        let per_second = |x: f64| if wall > 0.0 { x / wall } else { 0.0 };
        let peak = crate::io::process_memory("VmHWM:");
        let cons = conservation(&self.rows, sim.fluid_mass(), case.flow.velocity);
        Summary {
            case: case.name.clone(),
            case_file: lc.path.display().to_string(),
            status,
            error: failure.as_ref().err().map(|s| s.message.clone()),
            instability,
            closure: self.prov.closure.clone(),
            dimension: D::D,
            particles: sim.n(),
            fluid_particles: sim.n_fluid(),
            steps: sim.step,
            t_end: sim.t,
            restarted_from: restart.map(|(h, _)| StepTime {
                step: h.step,
                t: h.t,
            }),
            wall_seconds: wall,
            threads: rayon::current_num_threads(),
            simd: crate::simd().to_string(),
            machine: crate::bench::machine(),
            particle_steps_per_second: per_second(n * steps),
            pair_interactions_per_second: per_second(pairs),
            pairs_per_step: sim.nb.pairs(),
            pair_passes_per_step: sim.pair_passes,
            neighbour_rebuilds: sim.rebuilds,
            pair_geometry: sim.pair_geometry_layout().into(),
            force_terms: sim.force_terms.into(),
            peak_rss_bytes: peak,
            peak_rss_bytes_per_particle: peak.map(|b| b as f64 / n),
            phase_seconds: sim.times.clone(),
            errors,
            reference_unreadable,
            warnings: warnings(&cons),
            conservation: cons,
            closure_monitors: monitors_summary(sim, &self.rows),
            walls: walls_summary(sim),
            relaxation: sim.relaxed,
            spectrum: st.spectra.last().cloned(),
            spectra: st.spectra.clone(),
            reference: case
                .reference
                .as_ref()
                .map(|r| lc.dir.join(&r.dissipation).display().to_string()),
            checkpoint,
            statistics: None,
            provenance: self.prov.clone(),
            effective_case: toml::from_str::<toml::Table>(&lc.effective_toml)
                .ok()
                .and_then(|t| serde_json::to_value(t).ok())
                .unwrap_or(Value::Null),
        }
    }
}

/// The walls' block of `summary.json` (none without walls): layers, particles, the fluid
/// particles found outside the walls, the walls' force on the fluid, the mean wall shear stress
/// τ_w (along x, per unit wall area and density: the kinematic stress u_τ²) and u_τ with a
/// body force along x, and the momentum balance `F_walls,x / (g_x M) + 1` (0 once steady).
fn walls_summary<D: Dim>(sim: &Sim<D>) -> Option<WallsSummary> {
    let w = sim.layout.walls?;
    let f = sim.wall_force();
    let area: f64 = (0..D::D)
        .filter(|&d| d != w.spec.axis)
        .map(|d| sim.layout.fluid_box[d])
        .product();
    let tau = -f[0] / (2.0 * area * sim.pr.rho0);
    let gx = sim.body_force.get(0);
    let m = sim.fluid_mass();
    // A driven channel's walls carry equal stresses; with moving walls (Couette) the net force
    // says nothing about either wall, so the stress is left out.
    let driven = gx != 0.0;
    Some(WallsSummary {
        layers: w.layers,
        wall_particles: sim.n() - sim.n_fluid(),
        slip: w.slip,
        crossed: sim.crossed_walls(),
        fluid_mass: m,
        force: f,
        shear_stress: driven.then_some(tau),
        u_tau: driven.then(|| tau.abs().sqrt()),
        force_balance: driven.then(|| f[0] / (gx * m) + 1.0),
    })
}

/// Conservation figures of the energy rows: the largest drift of total momentum from its initial
/// value, relative to M U (M the total mass, U the flow's velocity scale). Round-off for a
/// scheme whose pair terms are antisymmetric; a closure that acts on particles alone (GLM) shows
/// its drift here.
fn conservation(rows: &[Diag], total_mass: f64, u: f64) -> Conservation {
    let Some(first) = rows.first() else {
        return Conservation::default();
    };
    let drift = rows
        .iter()
        .map(|r| {
            (0..3)
                .map(|d| (r.momentum[d] - first.momentum[d]).powi(2))
                .sum::<f64>()
                .sqrt()
        })
        .fold(0.0, f64::max);
    let e0 = first.total_energy();
    let e_drift = rows
        .iter()
        .map(|r| (r.total_energy() - e0).abs())
        .fold(0.0, f64::max)
        / e0;
    let finite = |x: f64| x.is_finite().then_some(x);
    let mach = rows
        .iter()
        .filter(|r| r.max_mach.is_finite())
        .max_by(|a, b| a.max_mach.total_cmp(&b.max_mach));
    Conservation {
        momentum_drift: finite(drift / (total_mass * u)),
        // Kinetic + EOS + model energy, the invariant of an inviscid run (none from rest).
        total_energy_drift: if e0 > 0.0 { finite(e_drift) } else { None },
        max_mach: mach.map(|r| r.max_mach),
        max_mach_t: mach.map(|r| r.t),
    }
}

/// The summary's warnings from its conservation figures.
fn warnings(c: &Conservation) -> Vec<String> {
    match (c.max_mach, c.max_mach_t) {
        (Some(m), Some(t)) if m > MACH_WARN => vec![format!(
            "max Mach {m:.2} at t = {t:.3} exceeds {}: the density varies by about Ma², so \
             the weakly compressible model no longer holds; raise sph.c0",
            MACH_WARN
        )],
        _ => Vec::new(),
    }
}

/// The closure's monitors (`Spec::monitors`): last and largest value over the energy rows.
fn monitors_summary<D: Dim>(sim: &Sim<D>, rows: &[Diag]) -> BTreeMap<String, MonitorSummary> {
    let Some(c) = &sim.closure else {
        return BTreeMap::new();
    };
    let finite = |x: f64| x.is_finite().then_some(x);
    c.spec
        .monitors
        .iter()
        .enumerate()
        .map(|(k, mon)| {
            let v: Vec<f64> = rows
                .iter()
                .filter_map(|r| r.monitors.get(k).copied())
                .collect();
            let summary = MonitorSummary {
                last: v.last().copied().and_then(finite),
                max: finite(v.iter().copied().fold(f64::NAN, f64::max)),
            };
            (mon.name.clone(), summary)
        })
        .collect()
}
