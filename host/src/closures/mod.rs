//! Plugin discovery, loading and the chunked calls into a closure.
//!
//! The host holds no list of closures: a case names a closure (`lib<name>.so`) or a library
//! file, which is searched on the plugin path, loaded with abi_stable's
//! `lib_header_from_path` + `init_root_module` (never the caching `load_from_file`, which returns
//! the first module for every later path), checked for its SDK version and never unloaded.

use abi_stable::library::{lib_header_from_path, LibraryError};
use abi_stable::std_types::{RSlice, RSliceMut, RStr};
use std::path::{Path, PathBuf};
use tsph_sdk::abi::{ChunkIn, ChunkOut, ClosureBox, ClosureLib_Ref, StepInfo};
use tsph_sdk::{FieldMode, Info, Scene, Spec};

mod phases;
pub use phases::PhaseScratch;

/// Where plugins are searched, in order.
#[derive(Clone, Debug, Default)]
pub struct SearchPath {
    /// Folders, in search order.
    pub dirs: Vec<PathBuf>,
}

impl SearchPath {
    /// The case file's folder, each `--plugin-dir`, each entry of `TSPH_PLUGIN_PATH`, and the
    /// folder of the `tsph` executable.
    pub fn new(case_dir: Option<&Path>, plugin_dirs: &[PathBuf]) -> SearchPath {
        let mut dirs = Vec::new();
        if let Some(d) = case_dir {
            dirs.push(d.to_path_buf());
        }
        dirs.extend(plugin_dirs.iter().cloned());
        if let Some(p) = std::env::var_os("TSPH_PLUGIN_PATH") {
            dirs.extend(std::env::split_paths(&p).filter(|p| !p.as_os_str().is_empty()));
        }
        if let Some(d) = std::env::current_exe()
            .ok()
            .and_then(|e| e.parent().map(|p| p.to_path_buf()))
        {
            dirs.push(d);
        }
        SearchPath { dirs }
    }

    /// Finds a bare library file name on the path.
    pub fn find(&self, file: &str) -> Result<PathBuf, String> {
        for d in &self.dirs {
            let p = d.join(file);
            if p.is_file() {
                return Ok(p.canonicalize().unwrap_or(p));
            }
        }
        let list: Vec<String> = self
            .dirs
            .iter()
            .map(|d| format!("  {}", d.display()))
            .collect();
        Err(format!(
            "plugin `{file}` not found; searched:\n{}\n(build it with `cargo build --release`, or pass --plugin-dir / set TSPH_PLUGIN_PATH)",
            list.join("\n")
        ))
    }

    /// All `lib*.so` files on the path that are tsph plugins, first occurrence of a name wins.
    pub fn list(&self) -> Vec<(PathBuf, Result<Plugin, String>)> {
        let mut seen = std::collections::BTreeSet::new();
        let mut out = Vec::new();
        for d in &self.dirs {
            let Ok(rd) = std::fs::read_dir(d) else {
                continue;
            };
            let mut files: Vec<PathBuf> = rd.filter_map(|e| e.ok().map(|e| e.path())).collect();
            files.sort();
            for p in files {
                let name = p
                    .file_name()
                    .map(|n| n.to_string_lossy().into_owned())
                    .unwrap_or_default();
                if !(name.starts_with("lib") && name.ends_with(std::env::consts::DLL_SUFFIX))
                    || !seen.insert(name)
                {
                    continue;
                }
                // Only report files that carry the abi_stable root-module symbol.
                let r = Plugin::load(&p);
                if let Err(e) = &r {
                    if e.contains("not a tsph plugin") {
                        continue;
                    }
                }
                out.push((p, r));
            }
        }
        out
    }
}

/// Library file name of a closure: `lib<name>.so` on Linux.
pub fn library_file(name: &str) -> String {
    format!(
        "{}{name}{}",
        std::env::consts::DLL_PREFIX,
        std::env::consts::DLL_SUFFIX
    )
}

/// The file a case's `library` value names on this platform: a bare stem (`glm`) or any
/// platform's file name (`libglm.so`, `libglm.dylib`, `glm.dll`) maps to this platform's
/// (`libglm.so` on Linux), so one case file works everywhere. Paths with a folder are kept.
pub fn platform_library(lib: &str) -> String {
    if lib.contains('/') || lib.contains('\\') {
        return lib.to_string();
    }
    let stem = [".so", ".dylib", ".dll"]
        .iter()
        .find_map(|ext| lib.strip_suffix(ext))
        .map(|s| s.strip_prefix("lib").unwrap_or(s));
    match stem {
        Some(s) => library_file(s),
        None if !lib.contains('.') => library_file(lib),
        None => lib.to_string(),
    }
}

/// A loaded plugin library (or an in-process module).
#[derive(Clone)]
pub struct Plugin {
    /// What it says about itself.
    pub info: Info,
    /// Where it was loaded from (None: linked in-process).
    pub path: Option<PathBuf>,
    module: ClosureLib_Ref,
}

impl std::fmt::Debug for Plugin {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Plugin")
            .field("info", &self.info)
            .field("path", &self.path)
            .finish()
    }
}

fn library_error(path: &Path, e: LibraryError) -> String {
    let p = path.display();
    match e {
        LibraryError::OpenError { err, .. } => {
            let detail = std::error::Error::source(&*err).map(|s| s.to_string()).unwrap_or_else(|| err.to_string());
            format!("cannot open plugin {p}: {detail}")
        }
        LibraryError::GetSymbolError { .. } => {
            format!("{p} is not a tsph plugin (it exports no abi_stable root module; build a closure crate with `tsph_sdk::export_closure!`)")
        }
        LibraryError::IncompatibleVersionNumber { expected_version, actual_version, .. } => format!(
            "{p} was built against tsph-sdk {actual_version}, this tsph needs tsph-sdk {expected_version} (same minor version): rebuild the plugin against the current sdk"
        ),
        LibraryError::AbiInstability(err) => {
            let text = err.to_string();
            let lines: Vec<&str> = text.lines().filter(|l| l.trim_start().starts_with("Error:")).take(4).collect();
            format!(
                "{p} has an incompatible ABI layout (built against a different tsph-sdk): {}; rebuild the plugin against the current sdk",
                if lines.is_empty() { "layout mismatch".to_string() } else { lines.join("; ") }
            )
        }
        other => format!("cannot load plugin {p}: {}", other.to_string().lines().next().unwrap_or("unknown error")),
    }
}

impl Plugin {
    /// Loads a plugin library from a path (containing a folder separator, so dlopen does not
    /// search system paths).
    pub fn load(path: &Path) -> Result<Plugin, String> {
        let path = if path.is_absolute() {
            path.to_path_buf()
        } else {
            Path::new(".").join(path)
        };
        if !path.is_file() {
            return Err(format!("plugin {} not found", path.display()));
        }
        let header = lib_header_from_path(&path).map_err(|e| library_error(&path, e))?;
        let module = header
            .init_root_module::<ClosureLib_Ref>()
            .map_err(|e| library_error(&path, e))?;
        Self::from_module(module, Some(path))
    }

    /// Wraps a root module linked into this process (tests, or a host with built-in closures).
    pub fn from_module(module: ClosureLib_Ref, path: Option<PathBuf>) -> Result<Plugin, String> {
        let f = module.info_json();
        let json = f()
            .into_result()
            .map_err(|e| format!("plugin failed to describe itself: {e}"))?;
        let info: Info = serde_json::from_str(json.as_str())
            .map_err(|e| format!("plugin sent unreadable info: {e}"))?;
        Ok(Plugin { info, path, module })
    }

    /// Creates the closure with its parameter table, for a scene.
    pub fn create(&self, params: &toml::Table, scene: &Scene) -> Result<Instance, String> {
        let name = &self.info.name;
        let params_toml = toml::to_string(params).map_err(|e| e.to_string())?;
        let scene_json = serde_json::to_string(scene).map_err(|e| e.to_string())?;
        let create = self.module.create();
        let obj = create(RStr::from_str(&params_toml), RStr::from_str(&scene_json))
            .into_result()
            .map_err(|e| format!("closure `{name}`: {e}"))?;
        let spec: Spec = serde_json::from_str(obj.spec_json().as_str())
            .map_err(|e| format!("closure `{name}` sent an unreadable spec: {e}"))?;
        let effective = obj.params_toml().to_string();
        Ok(Instance {
            info: self.info.clone(),
            path: self.path.clone(),
            obj,
            spec,
            effective_params: effective,
        })
    }
}

/// A live closure.
pub struct Instance {
    /// Its plugin's info.
    pub info: Info,
    /// Library path.
    pub path: Option<PathBuf>,
    obj: ClosureBox,
    /// Declared spec.
    pub spec: Spec,
    /// Parameters with defaults filled in (TOML).
    pub effective_params: String,
}

impl Instance {
    /// True if phase `p` is implemented.
    pub fn has_phase(&self, p: u32) -> bool {
        self.spec.phases & (1 << p) != 0
    }

    /// Checks the closure's requirements against the scene; the error names the key to change.
    pub fn check_requirements(&self, scene: &Scene) -> Result<(), String> {
        let name = &self.info.name;
        let r = &self.spec.requires;
        if r.summation_density && scene.density != tsph_sdk::DensityMode::Summation {
            return Err(format!(
                "closure `{name}` requires summation density: set `sph.density = \"summation\"`"
            ));
        }
        if r.linear_eos && scene.gamma != 1.0 {
            return Err(format!(
                "closure `{name}` requires a linear equation of state: set `eos.gamma = 1`"
            ));
        }
        if r.no_background_pressure && scene.background_pressure != 0.0 {
            return Err(format!("closure `{name}` applies its own background pressure: set `eos.background_pressure = 0`"));
        }
        if !r.dims.is_empty() && !r.dims.contains(&scene.dim) {
            return Err(format!(
                "closure `{name}` supports dimension {:?} only: change `dimension`",
                r.dims
            ));
        }
        if !r.schemes.is_empty() && !r.schemes.contains(&scene.scheme) {
            return Err(format!(
                "closure `{name}` supports the scheme(s) {} only, and this run uses `{}`",
                r.schemes.join(", "),
                scene.scheme
            ));
        }
        Ok(())
    }

    /// Number of components of each own field.
    pub fn ncomp(&self, dim: usize) -> Vec<usize> {
        self.spec
            .fields
            .iter()
            .map(|f| f.kind.components(dim))
            .collect()
    }

    /// The declared reductions of the current field values (`tsph_sdk::testkit::reduce`, the
    /// SDK's own definition, so host and test kit agree).
    pub fn reductions(&self, fields: &[Vec<f64>]) -> Vec<f64> {
        self.spec
            .reductions
            .iter()
            .map(|r| tsph_sdk::testkit::reduce(r.op, &fields[r.field]))
            .collect()
    }

    /// True if own field `k` is integrated by the host.
    pub fn integrated(&self, k: usize) -> bool {
        self.spec.fields[k].mode == FieldMode::Integrated
    }
}

/// Read-only arrays of one phase call (flat f64 views of the host's storage).
pub struct PhaseIn<'a> {
    /// Step values.
    pub info: StepInfo,
    /// Ids.
    pub id: &'a [u64],
    /// Positions.
    pub pos: &'a [f64],
    /// Velocities.
    pub vel: &'a [f64],
    /// Densities.
    pub rho: &'a [f64],
    /// Pressures.
    pub p: &'a [f64],
    /// Masses.
    pub mass: &'a [f64],
    /// Eddy viscosity.
    pub nu_t: &'a [f64],
    /// Host acceleration (post/dt only).
    pub acc: &'a [f64],
    /// First entry of each particle's active list.
    pub nbr_start: &'a [u32],
    /// One past its last entry.
    pub nbr_end: &'a [u32],
    /// Neighbour indices.
    pub nbr_j: &'a [u32],
    /// Derived: velocity gradient.
    pub grad_v: &'a [f64],
    /// Derived: smoothed velocity.
    pub smoothed_v: &'a [f64],
    /// Derived: its gradient.
    pub grad_smoothed_v: &'a [f64],
    /// Derived: density gradient.
    pub grad_rho: &'a [f64],
    /// Own fields.
    pub fields: Vec<&'a [f64]>,
    /// Declared reductions, as of the start of the phase.
    pub reductions: &'a [f64],
    /// Particle kinds (empty: all fluid).
    pub kind: &'a [u8],
    /// Wall distance and normal (empty unless needed).
    pub wall: &'a [f64],
}

/// The chunk-local output slices of one call.
pub struct ChunkBufs<'a> {
    /// First particle.
    pub start: usize,
    /// Acceleration (`len·dim`).
    pub acc: &'a mut [f64],
    /// Density rate.
    pub drho: &'a mut [f64],
    /// Shift.
    pub shift: &'a mut [f64],
    /// Eddy viscosity (empty if none).
    pub nu_t: &'a mut [f64],
    /// Own-field outputs.
    pub fields: Vec<&'a mut [f64]>,
}

impl Instance {
    /// Runs one phase on one chunk. Returns the chunk's dt bound.
    pub fn call(
        &self,
        inp: &PhaseIn<'_>,
        fields_in: &[RSlice<'_, f64>],
        buf: ChunkBufs<'_>,
        (geom, geom_first): (&[f64], u64),
    ) -> Result<f64, String> {
        let dim = inp.info.dim as usize;
        let len = buf.drho.len();
        let ci = ChunkIn {
            info: inp.info,
            start: buf.start as u64,
            end: (buf.start + len) as u64,
            id: RSlice::from_slice(inp.id),
            pos: RSlice::from_slice(inp.pos),
            vel: RSlice::from_slice(inp.vel),
            rho: RSlice::from_slice(inp.rho),
            p: RSlice::from_slice(inp.p),
            mass: RSlice::from_slice(inp.mass),
            nu_t: RSlice::from_slice(inp.nu_t),
            acc: RSlice::from_slice(inp.acc),
            nbr_start: RSlice::from_slice(inp.nbr_start),
            nbr_end: RSlice::from_slice(inp.nbr_end),
            nbr_j: RSlice::from_slice(inp.nbr_j),
            nbr_geom: RSlice::from_slice(geom),
            nbr_geom_first: geom_first,
            grad_v: RSlice::from_slice(inp.grad_v),
            smoothed_v: RSlice::from_slice(inp.smoothed_v),
            grad_smoothed_v: RSlice::from_slice(inp.grad_smoothed_v),
            grad_rho: RSlice::from_slice(inp.grad_rho),
            fields: RSlice::from_slice(fields_in),
            reductions: RSlice::from_slice(inp.reductions),
            kind: RSlice::from_slice(inp.kind),
            wall: RSlice::from_slice(inp.wall),
        };
        debug_assert_eq!(buf.acc.len(), len * dim);
        let mut fo: Vec<RSliceMut<'_, f64>> = buf
            .fields
            .into_iter()
            .map(RSliceMut::from_mut_slice)
            .collect();
        let mut co = ChunkOut {
            acc: RSliceMut::from_mut_slice(buf.acc),
            drho: RSliceMut::from_mut_slice(buf.drho),
            shift: RSliceMut::from_mut_slice(buf.shift),
            nu_t: RSliceMut::from_mut_slice(buf.nu_t),
            fields: RSliceMut::from_mut_slice(&mut fo),
        };
        self.obj
            .run_chunk(&ci, &mut co)
            .into_result()
            .map_err(|e| e.to_string())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One case file works on every platform: any platform's library name maps to this one's.
    #[test]
    fn library_names_are_platform_neutral() {
        let here = library_file("glm");
        for given in ["glm", "libglm.so", "libglm.dylib", "glm.dll"] {
            assert_eq!(platform_library(given), here, "{given}");
        }
        assert_eq!(platform_library("./x/libglm.so"), "./x/libglm.so");
    }
}
