//! tsph host library: the run pipeline (case → particles → neighbours → phases → integrate →
//! output). `main.rs` is only the CLI; tests drive this library in-process.

pub mod bench;
pub mod case;
pub mod checkpoint;
pub mod closures;
pub mod compare;
pub mod kernel;
pub mod neighbours;
pub mod output;
pub mod physics;
pub mod plot;
pub mod reference;
pub mod sim;
pub mod spectrum;

use case::{FlowKind, LoadedCase};
use closures::{library_file, Plugin, SearchPath};
use output::{diagnostics, Diag, EnergyCsv, Snapshots};
use serde_json::{json, Value};
use sim::Sim;
use std::path::{Path, PathBuf};
use std::time::Instant;
use tsph_sdk::abi::ClosureLib_Ref;
use tsph_sdk::{Dim, Vector, D2, D3};

/// Options of `tsph run`.
#[derive(Clone, Default)]
pub struct RunOptions {
    /// Output folder.
    pub out: PathBuf,
    /// `--set` overrides.
    pub sets: Vec<String>,
    /// `--plugin-dir` folders.
    pub plugin_dirs: Vec<PathBuf>,
    /// Overwrite an earlier run's output.
    pub force: bool,
    /// Show a progress bar (when stderr is a terminal).
    pub progress: bool,
    /// A closure module linked in-process, used instead of searching for the case's library.
    pub linked: Option<ClosureLib_Ref>,
    /// Replace the case's closure: `Some(None)` runs standard SPH, `Some(Some(name))` loads that
    /// closure (keeping the case's parameters only if it names the same closure).
    pub closure_override: Option<Option<String>>,
}

/// How a run ended.
#[derive(Debug)]
pub enum RunError {
    /// Bad input (case, plugin, parameters): nothing was run.
    Input(String),
    /// The run started and failed (blow-up, closure error); outputs so far are kept and
    /// `summary.json` says `status: "unstable"` or `"failed"`.
    Run(String),
}

impl std::fmt::Display for RunError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RunError::Input(s) | RunError::Run(s) => f.write_str(s),
        }
    }
}

/// Finds and loads the closure a case names (None: standard SPH).
pub fn resolve_plugin(
    lc: &LoadedCase,
    plugin_dirs: &[PathBuf],
    linked: Option<ClosureLib_Ref>,
) -> Result<Option<Plugin>, String> {
    let Some(sel) = &lc.case.closure else {
        return Ok(None);
    };
    if let Some(m) = linked {
        let p = Plugin::from_module(m, None)?;
        if let Some(name) = &sel.name {
            if &p.info.name != name {
                return Err(format!(
                    "case names closure `{name}` but the linked module is `{}`",
                    p.info.name
                ));
            }
        }
        return Ok(Some(p));
    }
    let search = SearchPath::new(Some(&lc.dir), plugin_dirs);
    let path = match (&sel.name, &sel.library) {
        (Some(name), _) => search.find(&library_file(name))?,
        (None, Some(lib)) if lib.contains('/') => {
            let p = lc.dir.join(lib);
            if !p.is_file() {
                return Err(format!("plugin {} not found (library paths with a folder are relative to the case file)", p.display()));
            }
            p
        }
        (None, Some(lib)) => search.find(&closures::platform_library(lib))?,
        (None, None) => return Err("table `closure` needs `name` or `library`".into()),
    };
    let p = Plugin::load(&path)?;
    if let Some(name) = &sel.name {
        if &p.info.name != name {
            return Err(format!(
                "{} provides closure `{}`, not `{name}`",
                path.display(),
                p.info.name
            ));
        }
    }
    Ok(Some(p))
}

/// Loads a case and its closure and builds the initial state, without running.
pub fn prepare(
    case_path: &Path,
    opts: &RunOptions,
) -> Result<(LoadedCase, Option<Plugin>), String> {
    let mut lc = case::load(case_path, &opts.sets)?;
    if let Some(ov) = &opts.closure_override {
        lc.case.closure = ov.as_ref().map(|name| {
            let same = lc.case.closure.as_ref().is_some_and(|c| {
                c.name.as_deref() == Some(name.as_str())
                    || c.library.as_deref() == Some(closures::library_file(name).as_str())
            });
            let params = if same {
                lc.case.closure.as_ref().unwrap().params.clone()
            } else {
                toml::Table::new()
            };
            case::ClosureSel {
                name: Some(name.clone()),
                library: None,
                params,
            }
        });
        lc.effective_toml = toml::to_string(&lc.case).unwrap_or_default();
    }
    check_reference(&lc)?;
    let plugin = resolve_plugin(&lc, &opts.plugin_dirs, opts.linked)?;
    Ok((lc, plugin))
}

/// A case that names a reference curve must be able to read it before anything runs: a run
/// without its reference would report no reference errors, which reads as "no comparison made".
fn check_reference(lc: &LoadedCase) -> Result<(), String> {
    let Some(r) = &lc.case.reference else {
        return Ok(());
    };
    let path = lc.dir.join(&r.dissipation);
    reference::Curve::read(&path, r.time_column, r.dissipation_column)
        .map(|_| ())
        .map_err(|e| {
            format!(
                "{}: key `reference.dissipation`: {e} (the repository ships its reference files in `reference/`; see reference/README.md)",
                lc.path.display()
            )
        })
}

/// Validates a case completely (case keys, plugin, parameters, requirements) without running.
pub fn check(case_path: &Path, opts: &RunOptions) -> Result<String, String> {
    let (lc, plugin) = prepare(case_path, opts)?;
    match lc.case.dimension {
        2 => check_dim::<D2>(&lc, plugin.as_ref()),
        _ => check_dim::<D3>(&lc, plugin.as_ref()),
    }
}

fn check_dim<D: Dim>(lc: &LoadedCase, plugin: Option<&Plugin>) -> Result<String, String> {
    let mut sim = Sim::<D>::new(&lc.case)?;
    let closure = match plugin {
        Some(p) => {
            let inst = p.create(&lc.case.closure.as_ref().unwrap().params, &sim.scene)?;
            let name = inst.info.name.clone();
            sim.attach(inst)?;
            name
        }
        None => "none".into(),
    };
    Ok(format!(
        "{}: ok ({}D, {} particles, closure {closure})",
        lc.path.display(),
        D::D,
        sim.n()
    ))
}

/// Runs a case to `t_end`, writing outputs to `opts.out`. Returns `summary.json`'s content.
pub fn run(case_path: &Path, opts: &RunOptions) -> Result<Value, RunError> {
    let (lc, plugin) = prepare(case_path, opts).map_err(RunError::Input)?;
    // The whole time loop runs on a pool worker: every parallel loop is then a fork-join inside
    // the pool, not a hand-off from a foreign thread (which cost ~20% at 2500 particles).
    let pool = rayon::ThreadPoolBuilder::new()
        .build()
        .map_err(|e| RunError::Input(e.to_string()))?;
    pool.install(|| match lc.case.dimension {
        2 => run_dim::<D2>(&lc, plugin, opts, None),
        _ => run_dim::<D3>(&lc, plugin, opts, None),
    })
}

/// Continues the run whose output folder is `from` (its latest checkpoint) into `opts.out`;
/// `opts.sets` apply on top of the checkpointed case (typically `t_end`). A closure library whose
/// SHA-256 differs from the checkpointed one is a warning; a different SDK version is refused.
pub fn restart(from: &Path, opts: &RunOptions) -> Result<Value, RunError> {
    restart_sets_allowed(&opts.sets).map_err(RunError::Input)?;
    let (header, arrays) = checkpoint::read(from).map_err(RunError::Input)?;
    let st: LoopState = serde_json::from_value(header.state.clone())
        .map_err(|e| RunError::Input(format!("checkpoint state unreadable: {e}")))?;
    let case_file = header.provenance["case_file"]
        .as_str()
        .map(PathBuf::from)
        .unwrap_or_else(|| from.join("case.toml"));
    let mut lc =
        case::load_str(&header.case_toml, &case_file, &opts.sets).map_err(RunError::Input)?;
    lc.dir = PathBuf::from(&st.case_dir);
    lc.path = case_file;
    check_reference(&lc).map_err(RunError::Input)?;
    let mut plugin_dirs = opts.plugin_dirs.clone();
    // Prefer the library the checkpoint was written with.
    if let Some(lib) = header.closure["library"].as_str() {
        if let Some(dir) = Path::new(lib).parent() {
            plugin_dirs.insert(0, dir.to_path_buf());
        }
    }
    let plugin = resolve_plugin(&lc, &plugin_dirs, opts.linked).map_err(RunError::Input)?;
    if let (Some(p), Some(old)) = (&plugin, header.closure.as_object()) {
        let old_sdk = old
            .get("sdk_version")
            .and_then(|v| v.as_str())
            .unwrap_or("");
        if old_sdk != p.info.sdk_version {
            return Err(RunError::Input(format!(
                "the checkpoint was written with closure `{}` built against tsph-sdk {old_sdk}; the library found ({}) is built against {}: restore the original library",
                p.info.name,
                p.path.as_ref().map(|x| x.display().to_string()).unwrap_or_default(),
                p.info.sdk_version
            )));
        }
        let old_sha = old.get("sha256").and_then(|v| v.as_str());
        let new_sha = p.path.as_ref().and_then(|x| checkpoint::file_sha256(x));
        if old_sha.is_some() && old_sha != new_sha.as_deref() {
            eprintln!(
                "tsph: warning: closure library {} differs from the one the checkpoint was written with (sha256 {} vs {}); results may not continue exactly",
                p.path.as_ref().map(|x| x.display().to_string()).unwrap_or_default(),
                new_sha.unwrap_or_default(),
                old_sha.unwrap_or_default()
            );
        }
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .build()
        .map_err(|e| RunError::Input(e.to_string()))?;
    pool.install(|| match lc.case.dimension {
        2 => run_dim::<D2>(&lc, plugin, opts, Some((header, arrays))),
        _ => run_dim::<D3>(&lc, plugin, opts, Some((header, arrays))),
    })
}

/// Keys `--restart` accepts with `--set`: those that change neither the state nor the step
/// sequence before the old `t_end`, so the continuation stays bit for bit.
pub const RESTART_SETS: [&str; 5] = [
    "t_end",
    "checkpoint.every_steps",
    "checkpoint.every_minutes",
    "output.snapshots",
    "output.snapshot_every",
];

fn restart_sets_allowed(sets: &[String]) -> Result<(), String> {
    for s in sets {
        let key = s.split_once('=').map(|(k, _)| k.trim()).unwrap_or(s);
        if !RESTART_SETS.contains(&key) {
            return Err(format!(
                "--restart continues a run bit for bit, and `--set {key}` would change it; keys allowed with --restart: {} (start a new run to change anything else)",
                RESTART_SETS.join(", ")
            ));
        }
    }
    Ok(())
}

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
fn exact_energy(case: &case::Case, t: f64) -> Option<f64> {
    match case.flow.kind {
        FlowKind::TaylorGreen2d => {
            let (_, b) = sim::tgv2d_wavenumber_and_rate(case);
            Some(case.flow.velocity.powi(2) / 4.0 * (2.0 * b * t).exp())
        }
        FlowKind::TaylorGreen3d => None,
    }
}

/// Least-squares slope of `y` against `x`.
pub fn slope(x: &[f64], y: &[f64]) -> f64 {
    let n = x.len() as f64;
    let mx = x.iter().sum::<f64>() / n;
    let my = y.iter().sum::<f64>() / n;
    let sxy: f64 = x.iter().zip(y).map(|(a, b)| (a - mx) * (b - my)).sum();
    let sxx: f64 = x.iter().map(|a| (a - mx) * (a - mx)).sum();
    sxy / sxx
}

/// Provenance of this build and run: versions, commit, case hash, closure library hash.
fn provenance(lc: &LoadedCase, closure: Option<&closures::Instance>) -> Value {
    json!({
        "tsph_version": env!("CARGO_PKG_VERSION"),
        "git_commit": env!("TSPH_GIT_COMMIT"),
        "rustc": env!("TSPH_RUSTC_VERSION"),
        "sdk_abi_version": tsph_sdk::SDK_VERSION,
        "case_file": lc.path.display().to_string(),
        "case_sha256": checkpoint::file_sha256(&lc.path),
        "closure": closure.map(|c| json!({
            "name": c.info.name, "version": c.info.version, "sdk_version": c.info.sdk_version,
            "library": c.path.as_ref().map(|p| p.display().to_string()),
            "sha256": c.path.as_ref().and_then(|p| checkpoint::file_sha256(p)),
            "params": toml::from_str::<toml::Table>(&c.effective_params).ok(),
        })),
    })
}

/// Counters of the time loop (saved in checkpoints).
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
struct LoopState {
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
    spectra: Vec<Value>,
    case_dir: String,
}

/// How the time loop ended early.
struct Stop {
    status: &'static str,
    message: String,
    instability: Option<sim::Instability>,
}

impl Stop {
    fn failed(message: String) -> Stop {
        let status = if message.starts_with("unstable") {
            "unstable"
        } else {
            "failed"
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

fn run_dim<D: Dim>(
    lc: &LoadedCase,
    plugin: Option<Plugin>,
    opts: &RunOptions,
    restart: Option<(checkpoint::Header, Vec<(String, checkpoint::Array)>)>,
) -> Result<Value, RunError> {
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
        ..Default::default()
    };
    let mut rows: Vec<Diag> = Vec::new();
    if let Some((h, arrays)) = &restart {
        if h.dim as usize != D::D || h.n as usize != sim.n() {
            return Err(RunError::Input(format!(
                "checkpoint holds {} particles in {}D; the case gives {} in {}D",
                h.n,
                h.dim,
                sim.n(),
                D::D
            )));
        }
        sim.load_arrays(arrays).map_err(RunError::Input)?;
        st = serde_json::from_value(h.state.clone())
            .map_err(|e| RunError::Input(format!("checkpoint state unreadable: {e}")))?;
        match arrays.iter().find(|a| a.0 == "scalars") {
            Some((_, checkpoint::Array::F64(v))) if v.len() == 3 => {
                st.dt0 = v[0];
                st.closure_dt = v[1];
                // The exact time (the JSON header's copy is for people).
                sim.t = v[2];
            }
            _ => return Err(RunError::Input("checkpoint lacks its scalars".into())),
        }
        sim.step = h.step;
        sim.closure_dt = st.closure_dt;
        sim.rebuilds = st.rebuilds;
        sim.pair_interactions = st.pair_interactions;
        rows = match arrays.iter().find(|a| a.0 == "rows") {
            Some((_, checkpoint::Array::F64(v))) if v.len() % Diag::ROW == 0 => v
                .chunks(Diag::ROW)
                .map(|c| Diag::from_row(c.try_into().unwrap()))
                .collect(),
            _ => return Err(RunError::Input("checkpoint lacks its energy rows".into())),
        };
    }
    prepare_out(&opts.out, opts.force).map_err(RunError::Input)?;
    let out = &opts.out;
    let prov = provenance(lc, sim.closure.as_ref());
    let mut energy = EnergyCsv::create(out, D::D).map_err(RunError::Input)?;
    for r in &rows {
        energy.row(r).map_err(RunError::Input)?;
    }
    let mut snaps = Snapshots::new(
        out,
        format!(
            "tsph {} ({}), case {} sha256 {}",
            env!("CARGO_PKG_VERSION"),
            env!("TSPH_GIT_COMMIT"),
            lc.path.display(),
            prov["case_sha256"].as_str().unwrap_or("?")
        ),
    );
    let stop_flag = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        let _ = signal_hook::flag::register(sig, stop_flag.clone());
    }
    let save = |sim: &Sim<D>, st: &LoopState, rows: &[Diag]| -> Result<(), String> {
        let mut st = st.clone();
        st.closure_dt = sim.closure_dt;
        st.rebuilds = sim.rebuilds;
        st.pair_interactions = sim.pair_interactions;
        st.rows = rows.iter().map(Diag::to_row).collect();
        let header = checkpoint::Header {
            provenance: prov.clone(),
            case_toml: lc.effective_toml.clone(),
            closure: prov["closure"].clone(),
            dim: D::D as u32,
            n: sim.n() as u64,
            step: sim.step,
            t: sim.t,
            state: serde_json::to_value(&st).map_err(|e| e.to_string())?,
        };
        let mut arrays = sim.save_arrays();
        arrays.push((
            "rows".into(),
            checkpoint::Array::F64(st.rows.iter().flatten().copied().collect()),
        ));
        arrays.push((
            "scalars".into(),
            checkpoint::Array::F64(vec![st.dt0, st.closure_dt, sim.t]),
        ));
        let refs: Vec<(&str, checkpoint::Array)> =
            arrays.into_iter().map(|(n, a)| (leak(n), a)).collect();
        checkpoint::write(out, &header, &refs)
    };

    let wall0 = Instant::now();
    let mut last_ckpt = Instant::now();
    let closure_name = sim
        .closure
        .as_ref()
        .map(|c| format!(" (closure `{}`)", c.info.name))
        .unwrap_or_default();
    let every = case.output.every;
    let snap_every = case.output.snapshot_every;
    let mut spec_times: Vec<f64> = case
        .spectrum
        .times
        .iter()
        .copied()
        .filter(|&t| t <= case.t_end)
        .collect();
    spec_times.sort_by(f64::total_cmp);
    let failure = (|| -> Result<(), Stop> {
        if restart.is_none() {
            sim.evaluate(0.0)?;
            if let Some(bad) = sim.check_state() {
                return Err(Stop {
                    status: "unstable",
                    message: format!("unstable at step 0{closure_name}: {}", bad.detail),
                    instability: Some(bad),
                });
            }
            if !(sim.closure_dt > 0.0) {
                return Err(Stop::failed(format!("failed at step 0{closure_name}: the closure's time-step bound is {} (must be > 0)", sim.closure_dt)));
            }
            let d = diagnostics(&sim, exact_energy(case, 0.0), 0.0);
            energy.row(&d)?;
            rows.push(d);
            if case.output.snapshots {
                snaps.write(&sim)?;
            }
            st.dt0 = sim.compute_dt();
            while st.next_spec < spec_times.len() && spec_times[st.next_spec] <= 0.0 {
                st.spectra.push(write_spectrum(&sim, out)?);
                st.next_spec += 1;
            }
        }
        let progress = ProgressLazy::new(opts.progress, case.t_end);
        while sim.t < case.t_end * (1.0 - 1e-12) {
            if case.time.max_steps > 0 && sim.step >= case.time.max_steps {
                break;
            }
            if stop_flag.load(std::sync::atomic::Ordering::Relaxed) {
                save(&sim, &st, &rows)?;
                return Err(Stop { status: "interrupted", message: format!("interrupted at step {}, t = {:.6}; checkpoint written (resume with --restart)", sim.step, sim.t), instability: None });
            }
            let mut dt = sim.compute_dt();
            if !dt.is_finite() || dt <= 0.0 {
                return Err(Stop::failed(format!("unstable at step {}, t = {:.6}{closure_name}: non-finite velocity or acceleration (dt = {dt})", sim.step, sim.t)));
            }
            if dt < 1e-6 * st.dt0 {
                return Err(Stop::failed(format!("unstable at step {}, t = {:.6}{closure_name}: dt collapsed to {dt:.3e} (initial {:.3e})", sim.step, sim.t, st.dt0)));
            }
            // Land exactly on output times, spectrum times and t_end.
            let mut target = ((st.next_out as f64) * every).min(case.t_end);
            if let Some(&ts) = spec_times.get(st.next_spec) {
                target = target.min(ts);
            }
            if sim.t + dt >= target - 1e-12 * target.max(1.0) {
                dt = target - sim.t;
            } else if sim.t + 2.0 * dt > target {
                // Two equal steps rather than one full step and a sliver.
                dt = 0.5 * (target - sim.t);
            }
            sim.advance(dt)?;
            if let Some(bad) = sim.check_state() {
                let message = format!(
                    "unstable at step {}, t = {:.6}{closure_name}: {}",
                    sim.step, sim.t, bad.detail
                );
                return Err(Stop {
                    status: "unstable",
                    message,
                    instability: Some(bad),
                });
            }
            if !(sim.closure_dt > 0.0) {
                return Err(Stop::failed(format!("failed at step {}, t = {:.6}{closure_name}: the closure's time-step bound is {} (must be > 0)", sim.step, sim.t, sim.closure_dt)));
            }
            let t_out = Instant::now();
            while st.next_spec < spec_times.len() && sim.t >= spec_times[st.next_spec] - 1e-12 {
                st.spectra.push(write_spectrum(&sim, out)?);
                st.next_spec += 1;
            }
            let at_out = sim.t >= (st.next_out as f64) * every - 1e-12
                || sim.t >= case.t_end * (1.0 - 1e-12);
            if at_out {
                while (st.next_out as f64) * every <= sim.t + 1e-12 {
                    st.next_out += 1;
                }
                let d = diagnostics(&sim, exact_energy(case, sim.t), dt);
                let e0 = rows
                    .first()
                    .map(|r| r.kinetic_energy)
                    .unwrap_or(d.kinetic_energy);
                let limit = case.time.energy_growth_limit;
                if limit > 0.0 && d.kinetic_energy > limit * e0 {
                    return Err(Stop::failed(format!(
                        "unstable at step {}, t = {:.6}{closure_name}: kinetic energy grew to {:.3}× its initial value (limit time.energy_growth_limit = {limit})",
                        sim.step,
                        sim.t,
                        d.kinetic_energy / e0
                    )));
                }
                if !d.kinetic_energy.is_finite() {
                    return Err(Stop::failed(format!("unstable at step {}, t = {:.6}{closure_name}: kinetic energy is not finite", sim.step, sim.t)));
                }
                energy.row(&d)?;
                rows.push(d);
            }
            if case.output.snapshots
                && snap_every > 0.0
                && sim.t >= (st.next_snap as f64) * snap_every - 1e-12
                && sim.t < case.t_end * (1.0 - 1e-12)
            {
                while (st.next_snap as f64) * snap_every <= sim.t + 1e-12 {
                    st.next_snap += 1;
                }
                snaps.write(&sim)?;
            }
            let ck = &case.checkpoint;
            if (ck.every_steps > 0 && sim.step % ck.every_steps == 0)
                || (ck.every_minutes > 0.0
                    && last_ckpt.elapsed().as_secs_f64() >= 60.0 * ck.every_minutes)
            {
                save(&sim, &st, &rows)?;
                last_ckpt = Instant::now();
            }
            sim.times.output += t_out.elapsed().as_secs_f64();
            progress.tick(sim.t, sim.step);
        }
        progress.finish();
        if case.output.snapshots {
            snaps.write(&sim)?;
        }
        // Always a checkpoint at the end, so the run can be extended with --restart.
        save(&sim, &st, &rows)?;
        Ok(())
    })();
    energy.sync();
    if let Err(e) = energy.finish(&mut rows) {
        eprintln!("tsph: warning: {e}");
    }
    // On a blow-up: a snapshot of the offending particles and their neighbours.
    let mut unstable_file = None;
    if let Err(Stop {
        instability: Some(bad),
        ..
    }) = &failure
    {
        let idx = sim.with_neighbours(&bad.indices);
        if snaps
            .write_subset(&sim, &idx, "unstable_particles.vtu")
            .is_ok()
        {
            unstable_file = Some("unstable_particles.vtu");
        }
    }
    let wall = wall0.elapsed().as_secs_f64();
    let n = sim.n() as f64;
    let steps = sim.step as f64;
    let complete = failure.is_ok() && sim.t >= case.t_end * (1.0 - 1e-12);
    let mut errors = serde_json::Map::new();
    if complete && case.flow.kind == FlowKind::TaylorGreen2d && rows.len() >= 3 {
        let t: Vec<f64> = rows.iter().map(|r| r.t).collect();
        let ln_e: Vec<f64> = rows.iter().map(|r| r.kinetic_energy.ln()).collect();
        // E ∝ e^{2bt}.
        let exact_rate = 2.0 * sim::tgv2d_wavenumber_and_rate(case).1;
        if exact_rate != 0.0 {
            // Relative error of the decay rate λ = −d ln E/dt (PySPH's convention, PEERS.md):
            // positive means the flow decays too fast.
            errors.insert(
                "decay_rate".into(),
                json!(slope(&t, &ln_e) / exact_rate - 1.0),
            );
        }
        let last = rows.last().unwrap();
        if last.kinetic_energy_exact > 0.0 {
            errors.insert(
                "kinetic_energy".into(),
                json!(last.kinetic_energy / last.kinetic_energy_exact - 1.0),
            );
        }
        let (mut num, mut den) = (0.0, 0.0);
        for i in 0..sim.n() {
            let x = sim.pos[i];
            let (a, b) = sim::tgv2d_velocity(case, x.get(0), x.get(1), sim.t);
            let v = sim.vel[i];
            num += (v.get(0) - a).powi(2) + (v.get(1) - b).powi(2);
            den += a * a + b * b;
        }
        errors.insert("velocity_l2".into(), json!((num / den).sqrt()));
    }
    if complete {
        if let Some(r) = &case.reference {
            let path = lc.dir.join(&r.dissipation);
            match reference::Curve::read(&path, r.time_column, r.dissipation_column) {
                Ok(curve) => {
                    let t: Vec<f64> = rows.iter().map(|r| r.t).collect();
                    let e: Vec<f64> = rows.iter().map(|r| r.dissipation).collect();
                    if let Some((l2, pk, pt)) = reference::dissipation_errors(&t, &e, &curve) {
                        errors.insert("dissipation_l2".into(), json!(l2));
                        errors.insert("dissipation_peak".into(), json!(pk));
                        errors.insert("dissipation_peak_time".into(), json!(pt));
                    }
                }
                // Checked before the run; a file removed during the run is reported, not hidden.
                Err(e) => {
                    errors.insert("reference_unreadable".into(), json!(e));
                }
            }
        }
    }
    let status = match &failure {
        Ok(()) if complete => "complete",
        Ok(()) => "incomplete",
        Err(s) => s.status,
    };
    let instability = match &failure {
        Err(Stop {
            instability: Some(b),
            message,
            ..
        }) => Some(json!({
            "step": sim.step, "t": sim.t, "check": b.check, "field": b.field, "particles": b.particles,
            "closure": sim.closure.as_ref().map(|c| c.info.name.clone()), "message": message,
            "snapshot": unstable_file, "last_checkpoint": out.join(checkpoint::FILE).exists().then_some(checkpoint::FILE),
        })),
        _ => None,
    };
    let summary = json!({
        "case": case.name,
        "case_file": lc.path.display().to_string(),
        "status": status,
        "error": failure.as_ref().err().map(|s| s.message.clone()),
        "instability": instability,
        "closure": prov["closure"].clone(),
        "dimension": D::D,
        "particles": sim.n(),
        "steps": sim.step,
        "t_end": sim.t,
        "restarted_from": restart.as_ref().map(|(h, _)| json!({"step": h.step, "t": h.t})),
        "wall_seconds": wall,
        "threads": rayon::current_num_threads(),
        "particle_steps_per_second": if wall > 0.0 { n * steps / wall } else { 0.0 },
        "pair_interactions_per_second": if wall > 0.0 { sim.pair_interactions as f64 / wall } else { 0.0 },
        "pairs_per_step": sim.nb.pairs(),
        "pair_passes_per_step": sim.pair_passes,
        "neighbour_rebuilds": sim.rebuilds,
        "phase_seconds": sim.times,
        "errors": errors,
        "conservation": conservation(&rows, sim.mass.iter().sum(), case.flow.velocity),
        "spectrum": st.spectra.last(),
        "spectra": st.spectra,
        "reference": case.reference.as_ref().map(|r| lc.dir.join(&r.dissipation).display().to_string()),
        "checkpoint": out.join(checkpoint::FILE).exists().then_some(checkpoint::FILE),
        "provenance": prov,
        "effective_case": toml::from_str::<toml::Table>(&lc.effective_toml).ok(),
    });
    let text = serde_json::to_string_pretty(&summary).unwrap_or_default();
    output::write_atomic(&out.join("summary.json"), text.as_bytes()).map_err(RunError::Run)?;
    match failure {
        Ok(()) => Ok(summary),
        Err(e) => Err(RunError::Run(e.message)),
    }
}

/// Conservation figures of the energy rows: the largest drift of total momentum from its initial
/// value, relative to M U (M the total mass, U the flow's velocity scale). Round-off for a
/// scheme whose pair terms are antisymmetric; a closure that acts on particles alone (GLM) shows
/// its drift here.
fn conservation(rows: &[Diag], total_mass: f64, u: f64) -> Value {
    let Some(first) = rows.first() else {
        return json!({});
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
    json!({ "momentum_drift": drift / (total_mass * u) })
}

/// Array names are few and static in practice; checkpoint::encode wants `&str`.
fn leak(s: String) -> &'static str {
    Box::leak(s.into_boxed_str())
}

/// Computes and writes `spectrum_<t>.csv` of the current state; returns its summary entry.
fn write_spectrum<D: Dim>(sim: &Sim<D>, out: &Path) -> Result<Value, String> {
    let sel = &sim.case.spectrum;
    let ng = if sel.grid > 0 {
        sel.grid
    } else {
        sim.case.resolution
    } as usize;
    let dim = D::D;
    let l = sim.grid.size[0];
    let to3 = |v: D::V| {
        let mut a = [0.0; 3];
        for (d, x) in a.iter_mut().enumerate().take(dim) {
            *x = v.get(d);
        }
        a
    };
    let pos: Vec<[f64; 3]> = sim.pos.iter().map(|x| to3(sim.grid.wrap(*x))).collect();
    let vel: Vec<[f64; 3]> = sim.vel.iter().map(|v| to3(*v)).collect();
    let vol: Vec<f64> = sim.mass.iter().zip(&sim.rho).map(|(m, r)| m / r).collect();
    let field = spectrum::to_grid(dim, l, ng, &pos, &vel, &vol, &sim.kernel, sel.interpolation);
    let e = spectrum::spectrum(dim, ng, &field);
    // Fit above the initial peak (TGV: |n| = modes·√d) up to a quarter of the grid.
    let peak = match sim.case.flow.kind {
        FlowKind::TaylorGreen2d => (sim.case.flow.modes as f64 * 2f64.sqrt()).round() as usize,
        FlowKind::TaylorGreen3d => 2,
    };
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
    Ok(
        json!({"t": sim.t, "file": name, "slope": slope, "k_min": k_min, "k_max": k_max, "grid": ng, "interpolation": sel.interpolation}),
    )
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
