//! The driver: one run from set-up to `summary.json` — restart, signals, the time loop with its
//! output schedule (steps land on output and spectrum times), stop checks, checkpoints, the
//! output-folder policy and the summary. The physics of a step is the scheme's (`Sim`); what
//! a flow's errors are is the flow's (`flow/`).

use crate::analysis::diagnostics::{diagnostics, Diag};
use crate::analysis::spectrum;
use crate::case::LoadedCase;
use crate::closures::Plugin;
use crate::io::energy::EnergyCsv;
use crate::io::summary::{Provenance, SpectrumEntry, Status, Summary};
use crate::io::vtk::Snapshots;
use crate::io::{self as output, checkpoint};
use crate::sim::{self, Sim};
use crate::{flow, RunError, RunOptions};
use serde_json::Value;
use std::path::Path;
use std::time::Instant;
use tsph_sdk::Dim;

mod summary;

fn prepare_out(out: &Path, force: bool) -> Result<(), String> {
    if out.exists() {
        let used = [
            "summary.json",
            "energy.csv",
            "snapshots.pvd",
            checkpoint::FILE,
        ]
        .iter()
        .any(|f| out.join(f).exists());
        if used && !force {
            return Err(format!("{} holds an earlier run's output; choose another --out or pass --force to overwrite", out.display()));
        }
        if used {
            for e in std::fs::read_dir(out).map_err(|e| e.to_string())?.flatten() {
                let p = e.path();
                let name = p
                    .file_name()
                    .map(|n| n.to_string_lossy().into_owned())
                    .unwrap_or_default();
                let ours = name == "summary.json"
                    || name == "energy.csv"
                    || name == "snapshots.pvd"
                    || name == checkpoint::FILE
                    || name.starts_with("spectrum_")
                    || name.ends_with(".vtu")
                    || name.ends_with(".partial");
                if ours && p.is_file() {
                    let _ = std::fs::remove_file(&p);
                }
            }
        }
    }
    std::fs::create_dir_all(out)
        .map_err(|e| format!("cannot create output folder {}: {e}", out.display()))
}

/// The exact kinetic energy of the case at time t, where one is known.
fn exact_energy(case: &crate::case::Case, t: f64) -> Option<f64> {
    flow::of(case).exact_energy(case, t)
}

/// Counters of the time loop (saved in checkpoints).
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
pub(crate) struct LoopState {
    next_out: u64,
    next_snap: u64,
    next_spec: usize,
    /// Saved in the array `scalars` with `closure_dt` (JSON has no infinity).
    #[serde(skip)]
    dt0: f64,
    #[serde(skip)]
    closure_dt: f64,
    rebuilds: u64,
    pair_interactions: u64,
    /// Saved as the array `rows` (JSON has no NaN).
    #[serde(skip)]
    rows: Vec<[f64; Diag::ROW]>,
    spectra: Vec<SpectrumEntry>,
    pub(crate) case_dir: String,
    /// The working directory the run started in, against which a relative `case_dir` (and so
    /// the case's reference files) resolves when a restart starts elsewhere. Empty in
    /// checkpoints written before it was saved.
    #[serde(default)]
    pub(crate) start_dir: String,
}

/// How the time loop ended early.
struct Stop {
    status: Status,
    message: String,
    instability: Option<sim::Instability>,
}

impl Stop {
    fn failed(message: String) -> Stop {
        let status = if message.starts_with("unstable") {
            Status::Unstable
        } else {
            Status::Failed
        };
        Stop {
            status,
            message,
            instability: None,
        }
    }
}

impl From<String> for Stop {
    fn from(m: String) -> Stop {
        Stop::failed(m)
    }
}

/// A checkpoint to continue from: its header and arrays.
pub(crate) type Restart = (checkpoint::Header, Vec<(String, checkpoint::Array)>);

/// One run in progress: the state, its counters and the open outputs.
struct Driver<'a, D: Dim> {
    lc: &'a LoadedCase,
    out: &'a Path,
    sim: Sim<D>,
    st: LoopState,
    rows: Vec<Diag>,
    energy: EnergyCsv,
    snaps: Snapshots,
    prov: Provenance,
    spec_times: Vec<f64>,
    closure_name: String,
    stop_flag: std::sync::Arc<std::sync::atomic::AtomicBool>,
    last_ckpt: Instant,
    /// Profile accumulators (`[statistics]`).
    profiles: Option<crate::analysis::statistics::Profiles>,
    /// Steps and pair interactions at the start of this process's part of the run (those of
    /// the checkpoint after a restart): the throughput divides what this process did by its
    /// own wall time.
    since: (u64, u64),
}

/// The whole pipeline of one run (new or restarted): set up, step to `t_end`, summarise.
pub(crate) fn run_dim<D: Dim>(
    lc: &LoadedCase,
    plugin: Option<Plugin>,
    opts: &RunOptions,
    restart: Option<Restart>,
) -> Result<Summary, RunError> {
    let mut d = Driver::<D>::new(lc, plugin, opts, restart.as_ref())?;
    let wall0 = Instant::now();
    let failure = (|| -> Result<(), Stop> {
        if restart.is_none() {
            d.start()?;
        }
        d.time_loop(opts.progress)
    })();
    d.finish(failure, wall0.elapsed().as_secs_f64(), restart.as_ref())
}

impl<'a, D: Dim> Driver<'a, D> {
    /// Builds the particles, attaches the closure, restores a checkpoint and opens the outputs.
    fn new(
        lc: &'a LoadedCase,
        plugin: Option<Plugin>,
        opts: &'a RunOptions,
        restart: Option<&Restart>,
    ) -> Result<Self, RunError> {
        let case = &lc.case;
        let mut sim = Sim::<D>::new(case).map_err(RunError::Input)?;
        if let Some(p) = &plugin {
            let inst = p
                .create(&case.closure.as_ref().unwrap().params, &sim.scene)
                .map_err(RunError::Input)?;
            sim.attach(inst).map_err(RunError::Input)?;
        }
        let mut st = LoopState {
            next_out: 1,
            next_snap: 1,
            case_dir: lc.dir.display().to_string(),
            start_dir: std::env::current_dir()
                .map(|d| d.display().to_string())
                .unwrap_or_default(),
            ..Default::default()
        };
        let mut rows: Vec<Diag> = Vec::new();
        let mut profiles = case.statistics.as_ref().map(|s| {
            let across = sim
                .layout
                .walls
                .map_or(1, |w| sim.layout.lattice[w.spec.axis]);
            crate::analysis::statistics::Profiles::new(if s.bins > 0 {
                s.bins as usize
            } else {
                across
            })
        });
        if let Some(r) = restart {
            (st, rows) = restore(&mut sim, r).map_err(RunError::Input)?;
            if let Some(p) = &mut profiles {
                let a = r.1.iter().find(|a| a.0 == "statistics");
                let Some((_, checkpoint::Array::F64(v))) = a else {
                    return Err(RunError::Input(
                        "checkpoint lacks array `statistics` (the case has a [statistics] table)"
                            .into(),
                    ));
                };
                *p = crate::analysis::statistics::Profiles::from_array(p.bins, v)
                    .map_err(RunError::Input)?;
            }
        }
        let out = opts.out.as_path();
        prepare_out(out, opts.force).map_err(RunError::Input)?;
        let prov = summary::provenance(lc, sim.closure.as_ref());
        let monitors = sim.closure.as_ref().map_or(Vec::new(), |c| {
            c.spec.monitors.iter().map(|m| m.name.clone()).collect()
        });
        let mut energy = EnergyCsv::create(out, D::D, monitors).map_err(RunError::Input)?;
        for r in &rows {
            energy.row(r).map_err(RunError::Input)?;
        }
        let snaps = Snapshots::new(
            out,
            format!(
                "tsph {} ({}), case {} sha256 {}",
                env!("CARGO_PKG_VERSION"),
                env!("TSPH_GIT_COMMIT"),
                lc.path.display(),
                prov.case_sha256.as_deref().unwrap_or("?")
            ),
        );
        let stop_flag = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
            let _ = signal_hook::flag::register(sig, stop_flag.clone());
        }
        let closure_name = sim
            .closure
            .as_ref()
            .map(|c| format!(" (closure `{}`)", c.info.name))
            .unwrap_or_default();
        let mut spec_times: Vec<f64> = case
            .spectrum
            .times
            .iter()
            .copied()
            .filter(|&t| t <= case.t_end)
            .collect();
        spec_times.sort_by(f64::total_cmp);
        let since = (sim.step, sim.pair_interactions);
        Ok(Driver {
            since,
            lc,
            out,
            sim,
            st,
            rows,
            energy,
            snaps,
            prov,
            spec_times,
            closure_name,
            stop_flag,
            last_ckpt: Instant::now(),
            profiles,
        })
    }

    /// Writes the checkpoint of the current state.
    fn save(&self) -> Result<(), String> {
        let sim = &self.sim;
        let mut st = self.st.clone();
        st.closure_dt = sim.closure_dt;
        st.rebuilds = sim.rebuilds;
        st.pair_interactions = sim.pair_interactions;
        st.rows = self.rows.iter().map(Diag::to_row).collect();
        let header = checkpoint::Header {
            provenance: serde_json::to_value(&self.prov).unwrap_or(Value::Null),
            case_toml: self.lc.effective_toml.clone(),
            closure: serde_json::to_value(&self.prov.closure).unwrap_or(Value::Null),
            dim: D::D as u32,
            n: sim.n() as u64,
            step: sim.step,
            t: sim.t,
            state: serde_json::to_value(&st).map_err(|e| e.to_string())?,
        };
        use checkpoint::Section;
        let rows: Vec<f64> = st.rows.iter().flatten().copied().collect();
        let monitors: Vec<f64> = self.rows.iter().flat_map(|r| r.monitors.clone()).collect();
        let stats = self.profiles.as_ref().map(|p| p.to_array());
        let scalars = [st.dt0, st.closure_dt, sim.t];
        let mut arrays = sim.save_arrays();
        arrays.push(("energy_rows_15".into(), Section::F64(&rows)));
        arrays.push(("energy_monitors".into(), Section::F64(&monitors)));
        if let Some(p) = &stats {
            arrays.push(("statistics".into(), Section::F64(p)));
        }
        arrays.push(("scalars".into(), Section::F64(&scalars)));
        checkpoint::write(self.out, &header, &arrays)
    }

    /// A blow-up or a bad closure time-step bound after step `step` (0: the initial state).
    fn check(&self) -> Result<(), Stop> {
        let sim = &self.sim;
        let with_t = sim.step != 0;
        if let Some(bad) = sim.check_state() {
            return Err(Stop {
                status: Status::Unstable,
                message: format!("unstable at {}: {}", self.at(with_t), bad.detail),
                instability: Some(bad),
            });
        }
        if !(sim.closure_dt > 0.0) {
            return Err(Stop::failed(format!(
                "failed at {}: the closure's time-step bound is {} (must be > 0)",
                self.at(with_t),
                sim.closure_dt
            )));
        }
        Ok(())
    }

    /// Where the run is, for messages: "step N, t = … (closure `x`)" (only built on an error,
    /// not on every step).
    fn at(&self, with_t: bool) -> String {
        if with_t {
            format!(
                "step {}, t = {:.6}{}",
                self.sim.step, self.sim.t, self.closure_name
            )
        } else {
            format!("step {}{}", self.sim.step, self.closure_name)
        }
    }

    /// The evaluation before the first step, the first energy row, snapshot and spectra.
    fn start(&mut self) -> Result<(), Stop> {
        self.sim.evaluate(0.0)?;
        self.check()?;
        let d = diagnostics(&self.sim, exact_energy(&self.lc.case, 0.0), 0.0);
        self.energy.row(&d)?;
        self.rows.push(d);
        if self.lc.case.output.snapshots {
            self.snaps.write(&self.sim)?;
        }
        self.st.dt0 = self.sim.compute_dt();
        self.spectra_due()
    }

    /// Writes the spectra whose times have been reached.
    fn spectra_due(&mut self) -> Result<(), Stop> {
        while self.st.next_spec < self.spec_times.len()
            && self.sim.t >= self.spec_times[self.st.next_spec] - 1e-12
        {
            self.st.spectra.push(write_spectrum(&self.sim, self.out)?);
            self.st.next_spec += 1;
        }
        Ok(())
    }

    /// The next step's size: the stable dt, shortened to land exactly on output times,
    /// spectrum times and t_end (two equal steps rather than a full step and a sliver).
    fn next_dt(&self) -> Result<f64, Stop> {
        let (sim, st, case) = (&self.sim, &self.st, &self.lc.case);
        let mut dt = sim.compute_dt();
        if !dt.is_finite() || dt <= 0.0 {
            return Err(Stop::failed(format!(
                "unstable at {}: non-finite velocity or acceleration (dt = {dt})",
                self.at(true)
            )));
        }
        if dt < 1e-6 * st.dt0 {
            return Err(Stop::failed(format!(
                "unstable at {}: dt collapsed to {dt:.3e} (initial {:.3e})",
                self.at(true),
                st.dt0
            )));
        }
        let mut target = ((st.next_out as f64) * case.output.every).min(case.t_end);
        if let Some(&ts) = self.spec_times.get(st.next_spec) {
            target = target.min(ts);
        }
        if sim.t + dt >= target - 1e-12 * target.max(1.0) {
            dt = target - sim.t;
        } else if sim.t + 2.0 * dt > target {
            dt = 0.5 * (target - sim.t);
        }
        Ok(dt)
    }

    /// The energy row at an output time, with the energy-growth and finiteness checks.
    fn energy_row(&mut self, dt: f64) -> Result<(), Stop> {
        let (sim, case) = (&self.sim, &self.lc.case);
        let every = case.output.every;
        let at_out = sim.t >= (self.st.next_out as f64) * every - 1e-12
            || sim.t >= case.t_end * (1.0 - 1e-12);
        if !at_out {
            return Ok(());
        }
        while (self.st.next_out as f64) * every <= sim.t + 1e-12 {
            self.st.next_out += 1;
        }
        let d = diagnostics(sim, exact_energy(case, sim.t), dt);
        let e0 = self
            .rows
            .first()
            .map(|r| r.kinetic_energy)
            .unwrap_or(d.kinetic_energy);
        // A flow started from rest has no initial energy to grow beyond: its bound is the
        // exact energy at the same time where one is known (else only the finiteness and
        // blow-up checks apply).
        let (e_ref, what) = if e0 > 0.0 {
            (e0, "its initial value")
        } else {
            (d.kinetic_energy_exact, "the exact energy")
        };
        let limit = case.time.energy_growth_limit;
        if limit > 0.0 && e_ref > 0.0 && d.kinetic_energy > limit * e_ref {
            return Err(Stop::failed(format!(
                "unstable at {}: kinetic energy grew to {:.3}× {what} (limit time.energy_growth_limit = {limit})",
                self.at(true),
                d.kinetic_energy / e_ref
            )));
        }
        if !d.kinetic_energy.is_finite() {
            return Err(Stop::failed(format!(
                "unstable at {}: kinetic energy is not finite",
                self.at(true)
            )));
        }
        self.energy.row(&d)?;
        self.rows.push(d);
        if let (Some(p), Some(s)) = (&mut self.profiles, &case.statistics) {
            if sim.t >= s.start - 1e-12 {
                p.add(sim);
            }
        }
        Ok(())
    }

    /// Snapshots and checkpoints that are due after a step.
    fn snapshots_and_checkpoints(&mut self) -> Result<(), Stop> {
        let (sim, case) = (&self.sim, &self.lc.case);
        let snap_every = case.output.snapshot_every;
        if case.output.snapshots
            && snap_every > 0.0
            && sim.t >= (self.st.next_snap as f64) * snap_every - 1e-12
            && sim.t < case.t_end * (1.0 - 1e-12)
        {
            while (self.st.next_snap as f64) * snap_every <= sim.t + 1e-12 {
                self.st.next_snap += 1;
            }
            self.snaps.write(&self.sim)?;
        }
        let ck = &case.checkpoint;
        if (ck.every_steps > 0 && self.sim.step % ck.every_steps == 0)
            || (ck.every_minutes > 0.0
                && self.last_ckpt.elapsed().as_secs_f64() >= 60.0 * ck.every_minutes)
        {
            self.save()?;
            self.last_ckpt = Instant::now();
        }
        Ok(())
    }

    /// Steps to `t_end` (or `max_steps`, or a signal); always ends with a checkpoint.
    fn time_loop(&mut self, progress: bool) -> Result<(), Stop> {
        let case = &self.lc.case;
        let progress = ProgressLazy::new(progress, case.t_end);
        while self.sim.t < case.t_end * (1.0 - 1e-12) {
            if case.time.max_steps > 0 && self.sim.step >= case.time.max_steps {
                break;
            }
            if self.stop_flag.load(std::sync::atomic::Ordering::Relaxed) {
                self.save()?;
                return Err(Stop {
                    status: Status::Interrupted,
                    message: format!("interrupted at step {}, t = {:.6}; checkpoint written (resume with --restart)", self.sim.step, self.sim.t),
                    instability: None,
                });
            }
            let dt = self.next_dt()?;
            self.sim.advance(dt)?;
            self.check()?;
            let t_out = Instant::now();
            self.spectra_due()?;
            self.energy_row(dt)?;
            self.snapshots_and_checkpoints()?;
            self.sim.times.output += t_out.elapsed().as_secs_f64();
            progress.tick(self.sim.t, self.sim.step);
        }
        progress.finish();
        if case.output.snapshots {
            self.snaps.write(&self.sim)?;
        }
        // Always a checkpoint at the end, so the run can be extended with --restart.
        self.save()?;
        Ok(())
    }
}

/// Restores the state and loop counters of a checkpoint into a freshly built `sim`.
fn restore<D: Dim>(
    sim: &mut Sim<D>,
    (h, arrays): &Restart,
) -> Result<(LoopState, Vec<Diag>), String> {
    if h.dim as usize != D::D || h.n as usize != sim.n() {
        return Err(format!(
            "checkpoint holds {} particles in {}D; the case gives {} in {}D",
            h.n,
            h.dim,
            sim.n(),
            D::D
        ));
    }
    sim.load_arrays(arrays)?;
    let mut st: LoopState = serde_json::from_value(h.state.clone())
        .map_err(|e| format!("checkpoint state unreadable: {e}"))?;
    match arrays.iter().find(|a| a.0 == "scalars") {
        Some((_, checkpoint::Array::F64(v))) if v.len() == 3 => {
            st.dt0 = v[0];
            st.closure_dt = v[1];
            // The exact time (the JSON header's copy is for people).
            sim.t = v[2];
        }
        _ => return Err("checkpoint lacks its scalars".into()),
    }
    sim.step = h.step;
    sim.closure_dt = st.closure_dt;
    sim.rebuilds = st.rebuilds;
    sim.pair_interactions = st.pair_interactions;
    let mut rows: Vec<Diag> = match arrays.iter().find(|a| a.0 == "energy_rows_15") {
        Some((_, checkpoint::Array::F64(v))) if v.len() % Diag::ROW == 0 => v
            .chunks(Diag::ROW)
            .map(|c| Diag::from_row(c.try_into().unwrap()))
            .collect(),
        _ => return Err(format!("checkpoint lacks its energy rows ({} columns each; a checkpoint of an older tsph has 14 or fewer: start a new run)", Diag::ROW)),
    };
    let nm = sim.closure.as_ref().map_or(0, |c| c.spec.monitors.len());
    match arrays.iter().find(|a| a.0 == "energy_monitors") {
        Some((_, checkpoint::Array::F64(v))) if v.len() == nm * rows.len() => {
            if nm > 0 {
                for (r, m) in rows.iter_mut().zip(v.chunks(nm)) {
                    r.monitors = m.to_vec();
                }
            }
        }
        _ => {
            return Err(format!(
                "checkpoint lacks its closure monitors ({nm} per energy row)"
            ))
        }
    }
    Ok((st, rows))
}

/// Computes and writes `spectrum_<t>.csv` of the current state; returns its summary entry.
fn write_spectrum<D: Dim>(sim: &Sim<D>, out: &Path) -> Result<SpectrumEntry, String> {
    let sel = &sim.case.spectrum;
    let ng = if sel.grid > 0 {
        sel.grid
    } else {
        sim.case.resolution
    } as usize;
    let dim = D::D;
    let l = sim.grid.size[0];
    let (pos, vel) = sim.state3();
    let vol: Vec<f64> = sim.mass.iter().zip(&sim.rho).map(|(m, r)| m / r).collect();
    let field = spectrum::to_grid(dim, l, ng, &pos, &vel, &vol, &sim.kernel, sel.interpolation);
    let e = spectrum::spectrum(dim, ng, &field);
    // Fit above the initial peak up to a quarter of the grid.
    let peak = flow::of(&sim.case).spectrum_peak(&sim.case);
    let k_min = if sel.k_min > 0 {
        sel.k_min as usize
    } else {
        peak + 1
    };
    let k_max = if sel.k_max > 0 {
        sel.k_max as usize
    } else {
        (ng / 4).max(k_min + 2)
    };
    let slope = spectrum::slope(&e, k_min, k_max);
    let mut csv = String::from("k,energy\n");
    for (k, v) in e.iter().enumerate() {
        csv.push_str(&format!("{k},{v:.17e}\n"));
    }
    let name = format!("spectrum_{:.4}.csv", sim.t);
    output::write_atomic(&out.join(&name), csv.as_bytes())?;
    Ok(SpectrumEntry {
        t: sim.t,
        file: name,
        slope,
        k_min,
        k_max,
        grid: ng,
        interpolation: sel.interpolation,
    })
}

/// A progress bar that appears only once a run has taken more than two seconds, and only on a
/// terminal.
struct ProgressLazy {
    enabled: bool,
    t_end: f64,
    start: Instant,
    bar: std::cell::RefCell<Option<indicatif::ProgressBar>>,
}

impl ProgressLazy {
    fn new(enabled: bool, t_end: f64) -> Self {
        use std::io::IsTerminal;
        ProgressLazy {
            enabled: enabled && std::io::stderr().is_terminal(),
            t_end,
            start: Instant::now(),
            bar: Default::default(),
        }
    }
    fn tick(&self, t: f64, step: u64) {
        if !self.enabled || self.start.elapsed().as_secs_f64() < 2.0 {
            return;
        }
        let mut b = self.bar.borrow_mut();
        let bar = b.get_or_insert_with(|| {
            let pb = indicatif::ProgressBar::new(1000);
            pb.set_style(
                indicatif::ProgressStyle::with_template(
                    "{bar:40} t = {msg} [{elapsed_precise} < {eta}]",
                )
                .unwrap(),
            );
            pb
        });
        bar.set_position((t / self.t_end * 1000.0) as u64);
        bar.set_message(format!("{t:.4}/{}, step {step}", self.t_end));
    }
    fn finish(&self) {
        if let Some(b) = self.bar.borrow().as_ref() {
            b.finish_and_clear();
        }
    }
}
