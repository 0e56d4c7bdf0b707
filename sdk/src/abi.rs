//! The `#[repr(C)]` types that cross the plugin boundary. Closure authors never use this module:
//! `export_closure!` generates everything here for them.
//!
//! One call crosses the boundary per chunk of particles per phase (ABI-NOTES §3: a call per pair
//! costs 1.3–3× the inlined loop; a call per chunk of ≥16 particles costs nothing measurable).
//! Arrays are flat `f64` slices; vectors are `dim` consecutive values and matrices `dim²` values in
//! glam's column-major order, so both sides reinterpret them as glam types without copying.

#![allow(non_local_definitions, non_camel_case_types)]

use abi_stable::{
    declare_root_module_statics,
    library::RootModule,
    package_version_strings, sabi_trait,
    sabi_types::VersionStrings,
    std_types::{RBox, RResult, RSlice, RSliceMut, RStr, RString},
    StableAbi,
};

/// Step-level values, passed by value with every chunk.
#[repr(C)]
#[derive(StableAbi, Clone, Copy, Debug, Default)]
pub struct StepInfo {
    /// Phase number (`meta::phase`).
    pub phase: u32,
    /// 2 or 3.
    pub dim: u32,
    /// Step index (0 for the evaluation before the first step).
    pub step: u64,
    /// Time at which the right-hand side is evaluated (s).
    pub t: f64,
    /// Time step of the step being taken (s).
    pub dt: f64,
    /// Seed of the run's random streams.
    pub seed: u64,
    /// Number of particles.
    pub n: u64,
    /// Pair stage (0-based) in the `pair` phase; 0 otherwise.
    pub stage: u32,
}

/// Read-only inputs of one chunk call: whole arrays (neighbours can be anywhere) and the chunk's
/// particle range `[start, end)`.
#[repr(C)]
#[derive(StableAbi)]
pub struct ChunkIn<'a> {
    /// Step values.
    pub info: StepInfo,
    /// First particle of the chunk.
    pub start: u64,
    /// One past the last particle of the chunk.
    pub end: u64,
    /// Persistent particle ids (stable under reordering).
    pub id: RSlice<'a, u64>,
    /// Positions, `n·dim`.
    pub pos: RSlice<'a, f64>,
    /// Velocities, `n·dim`.
    pub vel: RSlice<'a, f64>,
    /// Densities.
    pub rho: RSlice<'a, f64>,
    /// Pressures.
    pub p: RSlice<'a, f64>,
    /// Masses.
    pub mass: RSlice<'a, f64>,
    /// Eddy viscosity written in `pre` (empty unless the closure declares `eddy_viscosity`).
    pub nu_t: RSlice<'a, f64>,
    /// Host acceleration (filled in the `post` and `dt` phases, empty otherwise), `n·dim`.
    pub acc: RSlice<'a, f64>,
    /// First entry of each particle's neighbours in `nbr_j`, `n` (since SDK 0.5; before, CSR
    /// offsets). A particle's neighbours are the entries `nbr_start[i]..nbr_end[i]`; the
    /// lists of consecutive particles need not touch (the host leaves gaps where it dropped
    /// pairs). The host passes the pairs within the kernel support; a closure must not rely on
    /// it: a list may hold pairs with r ≥ support and W = F = 0, which add nothing to kernel sums.
    pub nbr_start: RSlice<'a, u32>,
    /// One past the last entry of each particle's neighbours, `n` (since SDK 0.5).
    pub nbr_end: RSlice<'a, u32>,
    /// Neighbour indices (self excluded).
    pub nbr_j: RSlice<'a, u32>,
    /// Per pair `dim + 3` values: `x_i − x_j` (minimum image), `r`, `W`, `F = (1/r) dW/dr`,
    /// for the entries `nbr_geom_first..` of `nbr_j` (`nbr_geom.len() / (dim + 3)` of them).
    /// Since SDK 0.6 a window that covers at least the chunk's rows: the host may keep no
    /// stored geometry and write each chunk's into a scratch buffer (entries in the window's
    /// gaps between rows are unspecified). Empty for a closure without a pair phase
    /// (`Closure::HAS_PAIR` false, since 0.5.1), and may be empty outside the pair phase
    /// (since 0.6).
    pub nbr_geom: RSlice<'a, f64>,
    /// The entry of `nbr_j` whose geometry `nbr_geom` begins with (since SDK 0.6; 0 when
    /// `nbr_geom` holds the whole list's).
    pub nbr_geom_first: u64,
    /// Velocity gradient, `n·dim²` (empty unless needed).
    pub grad_v: RSlice<'a, f64>,
    /// Kernel-smoothed velocity, `n·dim` (empty unless needed).
    pub smoothed_v: RSlice<'a, f64>,
    /// Gradient of the smoothed velocity, `n·dim²` (empty unless needed).
    pub grad_smoothed_v: RSlice<'a, f64>,
    /// Density gradient, `n·dim` (empty unless needed).
    pub grad_rho: RSlice<'a, f64>,
    /// The closure's own fields, in declaration order, `n·components` each.
    pub fields: RSlice<'a, RSlice<'a, f64>>,
    /// The closure's declared global reductions, in declaration order, computed by the host
    /// from the current field values just before this phase.
    pub reductions: RSlice<'a, f64>,
    /// Particle kinds, 0 fluid and 1 wall (empty: every particle is fluid). Since SDK 0.3.
    pub kind: RSlice<'a, u8>,
    /// Per particle `1 + dim` values: the distance to the nearest wall and the unit normal
    /// from that wall into the fluid (empty unless `needs.wall_distance`). Since SDK 0.3.
    pub wall: RSlice<'a, f64>,
}

/// Outputs of one chunk call, for the chunk's particles only (gather form: disjoint per call).
#[repr(C)]
#[derive(StableAbi)]
pub struct ChunkOut<'a> {
    /// Acceleration, added to, `len·dim`.
    pub acc: RSliceMut<'a, f64>,
    /// Density rate, added to.
    pub drho: RSliceMut<'a, f64>,
    /// Advection-velocity correction (transport velocity), added to, `len·dim`.
    pub shift: RSliceMut<'a, f64>,
    /// Eddy viscosity (empty unless declared).
    pub nu_t: RSliceMut<'a, f64>,
    /// Own fields: value (computed fields, preloaded with the current value) or rate
    /// (integrated fields, accumulated over the phases of one evaluation).
    pub fields: RSliceMut<'a, RSliceMut<'a, f64>>,
}

/// A live closure object inside a plugin. Every method catches panics on the plugin side.
#[sabi_trait]
pub trait ClosureFfi: Send + Sync {
    /// The closure's `Spec`, as JSON.
    fn spec_json(&self) -> RString;
    /// The effective parameters (defaults filled in), as TOML.
    fn params_toml(&self) -> RString;
    /// Runs one phase over one chunk; returns the chunk's time-step bound (∞ if none).
    #[sabi(last_prefix_field)]
    fn run_chunk(&self, input: &ChunkIn<'_>, out: &mut ChunkOut<'_>) -> RResult<f64, RString>;
}

/// A boxed closure object.
pub type ClosureBox = ClosureFfi_TO<'static, RBox<()>>;

/// The root module every tsph plugin exports.
#[repr(C)]
#[derive(StableAbi)]
#[sabi(kind(Prefix(prefix_ref = ClosureLib_Ref)))]
#[sabi(missing_field(panic))]
pub struct ClosureLib {
    /// The closure's `Info`, as JSON.
    pub info_json: extern "C" fn() -> RResult<RString, RString>,
    /// Creates the closure from its parameter table (TOML text) and the scene (JSON).
    #[sabi(last_prefix_field)]
    pub create:
        extern "C" fn(params_toml: RStr<'_>, scene_json: RStr<'_>) -> RResult<ClosureBox, RString>,
}

impl RootModule for ClosureLib_Ref {
    declare_root_module_statics! {ClosureLib_Ref}
    const BASE_NAME: &'static str = "tsph_closure";
    const NAME: &'static str = "tsph_closure";
    const VERSION_STRINGS: VersionStrings = package_version_strings!();
}
