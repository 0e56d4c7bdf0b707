//! tsph host library: the run pipeline (case → particles → neighbours → phases → integrate →
//! output). `main.rs` is only the CLI; tests drive this library in-process.

pub mod analysis;
pub mod bench;
pub mod case;
pub mod closures;
mod driver;
pub mod flow;
pub mod io;
pub mod kernel;
pub mod neighbours;
pub mod physics;
pub mod report;
pub mod roofline;
pub mod scheme;
pub mod sim;
pub mod walls;

use analysis::{reference, statistics};
use case::LoadedCase;
use closures::{library_file, Plugin, SearchPath};
use io::checkpoint;
use report::sweep::expand_set;

use sim::Sim;
use std::path::{Path, PathBuf};
use tsph_sdk::abi::ClosureLib_Ref;
use tsph_sdk::{Dim, D2, D3};

/// The instruction set the hot pair passes run with: they are compiled twice
/// (`multiversion`), for the x86-64 baseline and for AVX2, and the CPU picks at run time.
/// Both give the same bits: Rust never contracts a·b + c into an FMA, and every operation is
/// IEEE-exact lane by lane. `avx2+lanes`: the 3D force loop also runs four particles at once
/// in AVX2 lanes ([`physics::simd_lanes`]), the same bits again. `avx512vl+lanes`: the same,
/// with the force and derived lanes in their copy compiled with AVX-512F/VL enabled (256-bit
/// operations, 32 vector registers; `multiversion` picks it where the CPU has both).
/// `avx512+lanes8`: that, and the 3D force loop runs eight particles at once in AVX-512 lanes
/// (`physics/lanes8.rs`; `TSPH_SIMD=avx2` keeps four), the same bits again.
pub fn simd() -> &'static str {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx") && std::arch::is_x86_feature_detected!("avx2") {
        let avx512 = std::arch::is_x86_feature_detected!("avx512f")
            && std::arch::is_x86_feature_detected!("avx512vl");
        return match (physics::simd_lanes(), avx512) {
            (true, true) if physics::simd_lanes8() => "avx512+lanes8",
            (true, true) => "avx512vl+lanes",
            (true, false) => "avx2+lanes",
            (false, _) => "avx2",
        };
    }
    "baseline"
}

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
        lc.case.closure = match ov {
            None => None,
            Some(spec) => Some(closure_variant(lc.case.closure.as_ref(), spec)?),
        };
        lc.effective_toml = toml::to_string(&lc.case).unwrap_or_default();
    }
    check_reference(&lc)?;
    let plugin = resolve_plugin(&lc, &opts.plugin_dirs, opts.linked)?;
    Ok((lc, plugin))
}

/// The closure a `--closure` variant selects: `name` or `name:key=value,key=value` (parameters
/// as `--set` reads values), on top of the case's own parameters when the case names the same
/// closure. `compare --closure sps:model=wale --closure sps:model=sigma` compares two variants
/// of one plugin.
fn closure_variant(
    base: Option<&case::ClosureSel>,
    spec: &str,
) -> Result<case::ClosureSel, String> {
    let (name, sets) = spec.split_once(':').unwrap_or((spec, ""));
    let same = base.is_some_and(|c| {
        c.name.as_deref() == Some(name)
            || c.library.as_deref() == Some(closures::library_file(name).as_str())
    });
    let mut params = if same {
        base.unwrap().params.clone()
    } else {
        toml::Table::new()
    };
    for kv in expand_set(&format!("v={sets}"))?
        .iter()
        .filter_map(|s| s.strip_prefix("v="))
        .filter(|s| !s.is_empty())
    {
        case::apply_set(&mut params, kv).map_err(|e| format!("--closure `{spec}`: {e}"))?;
    }
    Ok(case::ClosureSel {
        name: Some(name.to_string()),
        library: None,
        params,
    })
}

/// A case that names a reference curve must be able to read it before anything runs: a run
/// without its reference would report no reference errors, which reads as "no comparison made".
fn check_reference(lc: &LoadedCase) -> Result<(), String> {
    if let Some(f) = lc
        .case
        .statistics
        .as_ref()
        .and_then(|s| s.reference.as_ref().map(|f| (f, s.reference_columns)))
    {
        statistics::read_profile(&lc.dir.join(f.0), f.1).map_err(|e| {
            format!(
                "{}: key `statistics.reference`: {e} (the repository ships its reference files in `reference/`; see reference/README.md)",
                lc.path.display()
            )
        })?;
    }
    if let Some((f, cols)) = lc.case.statistics.as_ref().and_then(|s| {
        s.reference_stress
            .as_ref()
            .map(|f| (f, s.reference_stress_columns))
    }) {
        statistics::read_table(&lc.dir.join(f), &cols).map_err(|e| {
            format!(
                "{}: key `statistics.reference_stress`: {e} (the repository ships its reference files in `reference/`; see reference/README.md)",
                lc.path.display()
            )
        })?;
    }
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
pub fn run(case_path: &Path, opts: &RunOptions) -> Result<io::summary::Summary, RunError> {
    let (lc, plugin) = prepare(case_path, opts).map_err(RunError::Input)?;
    // The whole time loop runs on a pool worker: every parallel loop is then a fork-join inside
    // the pool, not a hand-off from a foreign thread (which cost ~20% at 2500 particles).
    let pool = rayon::ThreadPoolBuilder::new()
        .build()
        .map_err(|e| RunError::Input(e.to_string()))?;
    pool.install(|| match lc.case.dimension {
        2 => driver::run_dim::<D2>(&lc, plugin, opts, None),
        _ => driver::run_dim::<D3>(&lc, plugin, opts, None),
    })
}

/// Continues the run whose output folder is `from` (its latest checkpoint) into `opts.out`;
/// `opts.sets` apply on top of the checkpointed case (typically `t_end`). A closure library whose
/// SHA-256 differs from the checkpointed one is a warning; a different SDK version is refused.
pub fn restart(from: &Path, opts: &RunOptions) -> Result<io::summary::Summary, RunError> {
    restart_sets_allowed(&opts.sets).map_err(RunError::Input)?;
    let (header, arrays) = checkpoint::read(from).map_err(RunError::Input)?;
    let st: driver::LoopState = serde_json::from_value(header.state.clone())
        .map_err(|e| RunError::Input(format!("checkpoint state unreadable: {e}")))?;
    let case_file = header.provenance["case_file"]
        .as_str()
        .map(PathBuf::from)
        .unwrap_or_else(|| from.join("case.toml"));
    let mut lc =
        case::load_str(&header.case_toml, &case_file, &opts.sets).map_err(RunError::Input)?;
    // A relative case folder is the one the run was started beside; from another working
    // directory it is found through the directory the run started in.
    let dir = PathBuf::from(&st.case_dir);
    lc.dir = if dir.is_relative() && !dir.is_dir() && !st.start_dir.is_empty() {
        Path::new(&st.start_dir).join(dir)
    } else {
        dir
    };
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
        2 => driver::run_dim::<D2>(&lc, plugin, opts, Some((header, arrays))),
        _ => driver::run_dim::<D3>(&lc, plugin, opts, Some((header, arrays))),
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

#[cfg(test)]
mod tests {
    use super::*;

    /// `--closure name:key=value,...`: the parameters land in the closure's table with TOML
    /// types, on top of the case's own when the case names the same closure, and not otherwise.
    #[test]
    fn closure_variants_carry_their_parameters() {
        let c = closure_variant(None, "sps:model=wale,c_s=0.1").unwrap();
        assert_eq!(c.name.as_deref(), Some("sps"));
        assert_eq!(c.params["model"].as_str(), Some("wale"));
        assert_eq!(c.params["c_s"].as_float(), Some(0.1));
        let mut base = closure_variant(None, "sps:c_i=0.0").unwrap();
        base.params
            .insert("delta".into(), toml::Value::String("dx".into()));
        let same = closure_variant(Some(&base), "sps:model=sigma").unwrap();
        assert_eq!(same.params["delta"].as_str(), Some("dx"));
        assert_eq!(same.params["model"].as_str(), Some("sigma"));
        let other = closure_variant(Some(&base), "delta_les").unwrap();
        assert!(other.params.is_empty());
        assert!(closure_variant(None, "sps:model").is_err());
        assert_eq!(
            report::compare::variant_dir("sps:model=wale,delta=\"dx\""),
            "sps_model_wale_delta__dx_"
        );
    }
}
