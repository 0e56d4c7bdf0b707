//! # tsph-sdk: the API boundary between the tsph host and turbulence-closure plugins
//!
//! A closure author writes one crate against this SDK: a parameter struct, one [`Closure`] impl
//! and one [`export_closure!`] line. The crate builds as a `cdylib` that the host loads at run time
//! (and as an `rlib`, so tests can link it in-process).
//!
//! ## The contract, and why
//! - **The host owns the loop; the closure owns the formula.** The host sorts particles, builds
//!   neighbour lists, evaluates the kernel once per pair (`W`, `∇W`), computes the derived fields a
//!   closure declares in [`Needs`], and integrates in time. A closure never evaluates a kernel or
//!   searches for neighbours.
//! - **Phases.** Per right-hand-side evaluation the host calls `pre` (per particle, after density
//!   and derived fields, before the host's pair loop), `pair` (per neighbour pair, after the host's
//!   forces), `post` (per particle, after all forces) and `dt_max`. SWIFT calls these
//!   `hydro_init_part` / `runner_iact_*` / `hydro_end_force`; PySPH `initialize` / `loop` /
//!   `post_loop`.
//! - **Gather form.** Every phase writes to particle `i` only ([`Out`]), so the host runs chunks on
//!   its rayon pool without locks. Plugins never spawn threads.
//! - **Chunked calls.** The boundary is crossed once per chunk of particles per phase. The loop
//!   over the chunk and its neighbours is generic code of this crate, monomorphised inside the
//!   plugin, so the author's `pair` inlines into it.
//! - **Dimension-generic.** Phases are generic over [`Dim`]; the export macro instantiates 2D and
//!   3D, so a 2D scene runs 2D code.
//! - **No panic crosses the boundary.** Every exported entry point runs under `catch_unwind` and
//!   returns an error string; the host reports it with the closure's name.
//! - **Determinism.** Random numbers come from [`Particle::normal`], a counter-based stream keyed by
//!   (seed, step, particle id, stream), independent of thread count and chunking.
//!
//! Sign conventions: `x_ij = x_i − x_j`, `v_ij = v_i − v_j`, `∇W = ∇_i W_ij = x_ij F` with
//! `F = (1/r) dW/dr ≤ 0`.

#![deny(missing_docs)]
#![allow(non_local_definitions)]

pub mod abi;
pub mod conformance;
pub mod dim;
pub mod eddy;
pub mod meta;
mod rng;

pub use abi_stable;
pub use dim::{Dim, Matrix, Vector, D2, D3};
pub use glam;
pub use meta::{
    phase, DensityMode, FieldDecl, FieldKind, FieldMode, Gradient, HostTerms, Info, Monitor, Needs,
    ParamDoc, ReduceOp, Reduction, Requires, Scene, Spec,
};
pub use serde;
pub use toml;

use abi::{
    ChunkIn, ChunkOut, ClosureBox, ClosureFfi, ClosureFfi_TO, ClosureLib, ClosureLib_Ref, StepInfo,
};
use abi_stable::{
    prefix_type::PrefixTypeTrait,
    sabi_trait::TD_Opaque,
    std_types::{RErr, ROk, RResult, RStr, RString},
};
use serde::{de::DeserializeOwned, Serialize};
use std::marker::PhantomData;

/// Everything a closure file usually needs.
pub mod prelude {
    pub use crate::{
        eddy::EddyViscosityModel, export_closure, export_eddy_viscosity, Closure, Dim, FieldDecl,
        FieldKind, Gradient, HostTerms, Matrix, Monitor, Needs, Out, Pair, ParamDoc, Particle,
        ReduceOp, Reduction, Requires, Scene, Spec, Vector,
    };
    pub use serde::{Deserialize, Serialize};
}

/// The version of this SDK; plugins and host must share the same minor version.
pub const SDK_VERSION: &str = env!("CARGO_PKG_VERSION");

/// Most field components a closure may own in total (e.g. 10 scalars and 3 vectors in 3D).
pub const MAX_FIELD_COMPONENTS: usize = 32;

/// A turbulence closure. Implement this, then call [`export_closure!`].
///
/// Only `new` and `spec` are required; each phase has an empty default, and a phase runs only if
/// its `HAS_*` constant is true (so the host does not cross the boundary for nothing). The SDK
/// checks at creation that the `HAS_*` constants and the overridden methods agree: a phase
/// implemented but not declared (or declared but not implemented) is an error, never a silent
/// no-op.
pub trait Closure: Sized + Send + Sync + 'static {
    /// Parameters, read from the case's `[closure.params]` table. Unknown keys are rejected by the
    /// SDK; absent keys take `Default` values.
    type Params: Serialize + DeserializeOwned + Default;
    /// Name used in case files; also the library stem (`lib<NAME>.so`).
    const NAME: &'static str;
    /// One-line description.
    const DESCRIPTION: &'static str;
    /// Paper and equation.
    const REFERENCE: &'static str;
    /// `pre` is implemented.
    const HAS_PRE: bool = false;
    /// `pair` is implemented.
    const HAS_PAIR: bool = false;
    /// `post` is implemented.
    const HAS_POST: bool = false;
    /// `dt_max` is implemented.
    const HAS_DT: bool = false;
    /// `step` (the post-integration hook) is implemented.
    const HAS_STEP: bool = false;
    /// `init` (initial values of own fields) is implemented.
    const HAS_INIT: bool = false;

    /// Units and meaning of each parameter (defaults are taken from `Params::default()`).
    fn param_docs() -> Vec<ParamDoc> {
        Vec::new()
    }
    /// Builds the closure; an `Err` is reported to the user with the closure's name.
    fn new(params: Self::Params, scene: &Scene) -> Result<Self, String>;
    /// Declares needs, own fields, requirements and the host terms to keep.
    fn spec(&self) -> Spec;
    /// Per particle, before the host's pair loop.
    #[allow(unused_variables)]
    fn pre<D: Dim>(&self, i: &Particle<'_, D>, out: &mut Out<D>) {
        default_phase_ran();
    }
    /// Per neighbour pair (`j` ≠ `i`), writing to `i` only.
    #[allow(unused_variables)]
    fn pair<D: Dim>(
        &self,
        i: &Particle<'_, D>,
        j: &Particle<'_, D>,
        pair: &Pair<D>,
        out: &mut Out<D>,
    ) {
        default_phase_ran();
    }
    /// Per particle, after all forces.
    #[allow(unused_variables)]
    fn post<D: Dim>(&self, i: &Particle<'_, D>, out: &mut Out<D>) {
        default_phase_ran();
    }
    /// The largest stable time step for particle `i` (s).
    #[allow(unused_variables)]
    fn dt_max<D: Dim>(&self, i: &Particle<'_, D>) -> f64 {
        default_phase_ran();
        f64::INFINITY
    }
    /// Per particle, once after each step (see [`phase::STEP`]): `out.acc` is a velocity
    /// increment Δv (m/s), own fields start from their values and what is written replaces them.
    /// For stochastic forcing (exact variance for any step sequence) and for clipping integrated
    /// fields.
    #[allow(unused_variables)]
    fn step<D: Dim>(&self, i: &Particle<'_, D>, out: &mut Out<D>) {
        default_phase_ran();
    }
    /// Per particle, once before the first evaluation (see [`phase::INIT`]): write initial
    /// values of own fields.
    #[allow(unused_variables)]
    fn init<D: Dim>(&self, i: &Particle<'_, D>, out: &mut Out<D>) {
        default_phase_ran();
    }
    /// Per particle, after its neighbour loop in each pair stage (part of the `pair` phase, no
    /// constant needed): normalise or cap what the pairs accumulated, e.g. `|δu| ≤ U_max/2`.
    #[allow(unused_variables)]
    #[inline(always)]
    fn pair_done<D: Dim>(&self, i: &Particle<'_, D>, out: &mut Out<D>) {}
}

thread_local! {
    static DEFAULT_RAN: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// Called by the default (empty) phase methods, so that [`create`] can tell which phases a
/// closure overrides.
fn default_phase_ran() {
    DEFAULT_RAN.with(|d| d.set(true));
}

/// Read access to the arrays of one chunk call, typed for dimension `D`.
pub struct View<'a, D: Dim> {
    info: StepInfo,
    id: &'a [u64],
    pos: &'a [D::V],
    vel: &'a [D::V],
    rho: &'a [f64],
    p: &'a [f64],
    mass: &'a [f64],
    nu_t: &'a [f64],
    acc: &'a [D::V],
    nbr_start: &'a [u32],
    nbr_end: &'a [u32],
    nbr_j: &'a [u32],
    nbr_geom: &'a [f64],
    nbr_geom_first: usize,
    grad_v: &'a [D::M],
    smoothed_v: &'a [D::V],
    grad_smoothed_v: &'a [D::M],
    grad_rho: &'a [D::V],
    fields: Vec<(&'a [f64], usize)>,
    reductions: &'a [f64],
    kind: &'a [u8],
    wall: &'a [f64],
}

fn cast<'a, T: bytemuck::Pod>(s: &'a [f64], what: &str) -> Result<&'a [T], String> {
    bytemuck::try_cast_slice(s).map_err(|e| format!("host passed a malformed `{what}` array: {e}"))
}

impl<'a, D: Dim> View<'a, D> {
    fn new(inp: &'a ChunkIn<'a>, ncomp: &[usize]) -> Result<Self, String> {
        let n = inp.info.n as usize;
        let v = View {
            info: inp.info,
            id: inp.id.as_slice(),
            pos: cast(inp.pos.as_slice(), "pos")?,
            vel: cast(inp.vel.as_slice(), "vel")?,
            rho: inp.rho.as_slice(),
            p: inp.p.as_slice(),
            mass: inp.mass.as_slice(),
            nu_t: inp.nu_t.as_slice(),
            acc: cast(inp.acc.as_slice(), "acc")?,
            nbr_start: inp.nbr_start.as_slice(),
            nbr_end: inp.nbr_end.as_slice(),
            nbr_j: inp.nbr_j.as_slice(),
            nbr_geom: inp.nbr_geom.as_slice(),
            nbr_geom_first: inp.nbr_geom_first as usize,
            grad_v: cast(inp.grad_v.as_slice(), "grad_v")?,
            smoothed_v: cast(inp.smoothed_v.as_slice(), "smoothed_v")?,
            grad_smoothed_v: cast(inp.grad_smoothed_v.as_slice(), "grad_smoothed_v")?,
            grad_rho: cast(inp.grad_rho.as_slice(), "grad_rho")?,
            fields: inp
                .fields
                .as_slice()
                .iter()
                .zip(ncomp)
                .map(|(s, &c)| (s.as_slice(), c))
                .collect(),
            reductions: inp.reductions.as_slice(),
            kind: inp.kind.as_slice(),
            wall: inp.wall.as_slice(),
        };
        let ok = v.id.len() == n
            && v.pos.len() == n
            && v.vel.len() == n
            && v.rho.len() == n
            && v.p.len() == n
            && v.mass.len() == n
            && v.nbr_start.len() == n
            && v.nbr_end.len() == n
            // A window of whole entries inside the list, or empty (since 0.5.1 outside the
            // pair phase, whose driver checks that the window covers the chunk's rows).
            && v.nbr_geom.len() % (D::D + 3) == 0
            && v.geometry_window().1 <= v.nbr_j.len()
            && inp.end as usize <= n
            && inp.start <= inp.end
            // Only this chunk's rows: the driver reads no other particle's row, and checking
            // all n rows per chunk made every phase O(n²/chunk) (at 256² it was most of the
            // closure's time). Neighbour indices are bounds-checked where they are read.
            && {
                let (a, b) = (inp.start as usize, inp.end as usize);
                v.nbr_start[a..b]
                    .iter()
                    .zip(&v.nbr_end[a..b])
                    .all(|(&s, &e)| s <= e && e as usize <= v.nbr_j.len())
            }
            && v.fields.len() == ncomp.len()
            && v.fields.iter().all(|(s, c)| s.len() == n * c)
            && (v.kind.is_empty() || v.kind.len() == n)
            && (v.wall.is_empty() || v.wall.len() == n * (D::D + 1));
        if ok {
            Ok(v)
        } else {
            Err("host passed arrays of inconsistent length (host/SDK mismatch?)".into())
        }
    }

    /// The entries of `nbr_j` whose geometry `nbr_geom` holds, `first..first + len/(dim + 3)`
    /// (the end saturating, so that a huge `nbr_geom_first` fails the bounds check).
    fn geometry_window(&self) -> (usize, usize) {
        let n = self.nbr_geom.len() / (D::D + 3);
        (self.nbr_geom_first, self.nbr_geom_first.saturating_add(n))
    }

    /// The pair phase's check: `nbr_geom` covers rows `start..end` of the chunk (entries
    /// `nbr_geom_first..` of `nbr_j`), so the driver reads no entry outside it.
    fn check_geometry_window(&self, start: usize, end: usize) -> Result<(), String> {
        let (lo, hi) = self.geometry_window();
        let inside = (start..end).all(|i| {
            let (a, b) = (self.nbr_start[i] as usize, self.nbr_end[i] as usize);
            a == b || (lo <= a && b <= hi)
        });
        if inside {
            Ok(())
        } else if self.nbr_geom.is_empty() {
            Err("host passed no pair geometry to the pair phase".into())
        } else {
            Err(format!(
                "host passed pair geometry for entries {lo}..{hi}, which misses a row of the chunk {start}..{end}"
            ))
        }
    }
}

fn missing(what: &str, key: &str) -> ! {
    panic!("the closure read `{what}` without declaring it (set `{key}` in its Spec)")
}

/// One particle as seen by a closure: read-only accessors into the host's arrays.
pub struct Particle<'a, D: Dim> {
    v: &'a View<'a, D>,
    i: usize,
}

impl<'a, D: Dim> Particle<'a, D> {
    /// Index in the current (cell-sorted) order; changes between steps. Use [`Self::id`] to key state.
    #[inline(always)]
    pub fn index(&self) -> usize {
        self.i
    }
    /// Persistent particle id.
    #[inline(always)]
    pub fn id(&self) -> u64 {
        self.v.id[self.i]
    }
    /// Position (m).
    #[inline(always)]
    pub fn pos(&self) -> D::V {
        self.v.pos[self.i]
    }
    /// Velocity (m/s).
    #[inline(always)]
    pub fn vel(&self) -> D::V {
        self.v.vel[self.i]
    }
    /// Density (kg/m³).
    #[inline(always)]
    pub fn rho(&self) -> f64 {
        self.v.rho[self.i]
    }
    /// Pressure (Pa).
    #[inline(always)]
    pub fn p(&self) -> f64 {
        self.v.p[self.i]
    }
    /// Mass (kg).
    #[inline(always)]
    pub fn mass(&self) -> f64 {
        self.v.mass[self.i]
    }
    /// True for a wall particle (Adami et al. 2012 dummy particle: its pressure, density and
    /// velocity are the host's wall images, it is never integrated and what a closure writes
    /// for it is discarded, except ν_t and computed fields). Since SDK 0.3.
    #[inline(always)]
    pub fn is_wall(&self) -> bool {
        self.v.kind.get(self.i).is_some_and(|&k| k == 1)
    }
    /// Distance to the nearest wall (m), with `needs.wall_distance`.
    #[inline(always)]
    pub fn wall_distance(&self) -> f64 {
        match self.v.wall.get(self.i * (D::D + 1)) {
            Some(d) => *d,
            None => missing("wall_distance", "needs.wall_distance"),
        }
    }
    /// Unit normal from the nearest wall into the fluid, with `needs.wall_distance`.
    #[inline(always)]
    pub fn wall_normal(&self) -> D::V {
        let s = self.i * (D::D + 1) + 1;
        match self.v.wall.get(s..s + D::D) {
            Some(n) => D::V::from_slice_(n),
            None => missing("wall_normal", "needs.wall_distance"),
        }
    }
    /// Volume `m/ρ` (m³).
    #[inline(always)]
    pub fn volume(&self) -> f64 {
        self.v.mass[self.i] / self.v.rho[self.i]
    }
    /// Eddy viscosity written in `pre` (m²/s); 0 if the closure does not declare one.
    #[inline(always)]
    pub fn nu_t(&self) -> f64 {
        self.v.nu_t.get(self.i).copied().unwrap_or(0.0)
    }
    /// The host's acceleration (pressure, viscosity, body force), in `post` and `dt_max` only.
    #[inline(always)]
    pub fn host_acc(&self) -> D::V {
        match self.v.acc.get(self.i) {
            Some(a) => *a,
            None => panic!("host_acc() is available in the post and dt phases only"),
        }
    }
    /// Velocity gradient `∂u_α/∂x_β` (1/s).
    #[inline(always)]
    pub fn grad_v(&self) -> D::M {
        match self.v.grad_v.get(self.i) {
            Some(g) => *g,
            None => missing("grad_v", "needs.velocity_gradient"),
        }
    }
    /// Strain rate `S = ½(∇u + ∇uᵀ)` (1/s).
    #[inline(always)]
    pub fn strain_rate(&self) -> D::M {
        self.grad_v().sym()
    }
    /// Strain magnitude `|S| = sqrt(2 S:S)` (1/s), the Smagorinsky norm.
    #[inline(always)]
    pub fn strain_norm(&self) -> f64 {
        let s = self.strain_rate();
        (2.0 * s.ddot(&s)).sqrt()
    }
    /// Vorticity (1/s): in 2D only `z` is non-zero.
    #[inline(always)]
    pub fn vorticity(&self) -> glam::DVec3 {
        let g = self.grad_v();
        if D::D == 2 {
            glam::DVec3::new(0.0, 0.0, g.at(1, 0) - g.at(0, 1))
        } else {
            glam::DVec3::new(
                g.at(2, 1) - g.at(1, 2),
                g.at(0, 2) - g.at(2, 0),
                g.at(1, 0) - g.at(0, 1),
            )
        }
    }
    /// Kernel-smoothed velocity, Shepard-normalised: `⟨u⟩ = Σ V_j u_j W_ij / Σ V_j W_ij` (m/s).
    #[inline(always)]
    pub fn smoothed_v(&self) -> D::V {
        match self.v.smoothed_v.get(self.i) {
            Some(g) => *g,
            None => missing("smoothed_v", "needs.smoothed_velocity"),
        }
    }
    /// Gradient of `⟨u⟩` (1/s).
    #[inline(always)]
    pub fn grad_smoothed_v(&self) -> D::M {
        match self.v.grad_smoothed_v.get(self.i) {
            Some(g) => *g,
            None => missing("grad_smoothed_v", "needs.smoothed_velocity_gradient"),
        }
    }
    /// Density gradient (kg/m⁴).
    #[inline(always)]
    pub fn grad_rho(&self) -> D::V {
        match self.v.grad_rho.get(self.i) {
            Some(g) => *g,
            None => missing("grad_rho", "needs.density_gradient"),
        }
    }
    /// Component 0 of own field `k` (declaration order).
    #[inline(always)]
    pub fn field(&self, k: usize) -> f64 {
        let (s, c) = self.v.fields[k];
        s[self.i * c]
    }
    /// Component `c` of own field `k`.
    #[inline(always)]
    pub fn field_comp(&self, k: usize, c: usize) -> f64 {
        let (s, n) = self.v.fields[k];
        s[self.i * n + c]
    }
    /// Own vector field `k`.
    #[inline(always)]
    pub fn field_vec(&self, k: usize) -> D::V {
        let (s, c) = self.v.fields[k];
        D::V::from_slice_(&s[self.i * c..])
    }
    /// Own symmetric-tensor field `k`, as a matrix (e.g. a neighbour's stress τ_j in `pair`).
    #[inline(always)]
    pub fn field_sym(&self, k: usize) -> D::M {
        let (s, c) = self.v.fields[k];
        sym_from(&s[self.i * c..(self.i + 1) * c], D::D)
    }
    /// Number of listed neighbours (self excluded); the host lists those within the support.
    #[inline(always)]
    pub fn neighbours(&self) -> usize {
        (self.v.nbr_end[self.i] - self.v.nbr_start[self.i]) as usize
    }
    /// Step index.
    #[inline(always)]
    pub fn step(&self) -> u64 {
        self.v.info.step
    }
    /// Time (s).
    #[inline(always)]
    pub fn t(&self) -> f64 {
        self.v.info.t
    }
    /// Time step of the step being taken (s).
    #[inline(always)]
    pub fn dt(&self) -> f64 {
        self.v.info.dt
    }
    /// The pair stage being run (0 outside the `pair` phase).
    #[inline(always)]
    pub fn stage(&self) -> u32 {
        self.v.info.stage
    }
    /// Declared reduction `k` (`Spec::reductions`), over all particles, as of the start of this
    /// phase.
    #[inline(always)]
    pub fn reduction(&self, k: usize) -> f64 {
        match self.v.reductions.get(k) {
            Some(x) => *x,
            None => panic!(
                "reduction {k} was not declared (the Spec declares {})",
                self.v.reductions.len()
            ),
        }
    }
    /// A standard-normal number from the counter-based stream keyed by (seed, step, id, `stream`).
    /// The same key always gives the same number, whatever the thread count or chunking.
    #[inline]
    pub fn normal(&self, stream: u64) -> f64 {
        rng::normal(self.v.info.seed, self.v.info.step, self.id(), stream)
    }
}

/// Geometry of one neighbour pair, computed once per step by the host.
#[derive(Clone, Copy, Debug)]
pub struct Pair<D: Dim> {
    /// `x_i − x_j`, minimum image (m).
    pub dx: D::V,
    /// `v_i − v_j` (m/s).
    pub dv: D::V,
    /// `|x_ij|` (m).
    pub r: f64,
    /// `W(r, h)` (1/m^d).
    pub w: f64,
    /// `F = (1/r) dW/dr` (1/m^(d+2)), so `∇_i W_ij = F x_ij`.
    pub f: f64,
}

impl<D: Dim> Pair<D> {
    /// `∇_i W_ij` (1/m^(d+1)).
    #[inline(always)]
    pub fn grad_w(&self) -> D::V {
        self.dx * self.f
    }
}

/// Where each own field lives in [`Out`]'s value buffer, and its kind.
#[doc(hidden)]
#[derive(Clone, Debug, Default)]
pub struct Layout {
    offsets: Vec<usize>,
    kinds: Vec<FieldKind>,
}

/// What a closure writes for particle `i` in one phase. Everything is accumulated except
/// computed fields, which start from their current value.
///
/// Field accessors check the index and the kind: a closure that writes field 7 of 3, or a
/// vector into a scalar field, fails with an error naming the field (the host stops the run and
/// reports it), never writes out of bounds.
pub struct Out<'a, D: Dim> {
    /// Acceleration added to the host's (m/s²); in the `step` phase a velocity increment (m/s).
    pub acc: D::V,
    /// Density rate added to the host's (kg/m³/s).
    pub drho: f64,
    /// Correction added to the advection velocity: `dx/dt = v + shift` (m/s).
    pub shift: D::V,
    /// Eddy viscosity (m²/s), if declared; read by the host's viscous operator.
    pub nu_t: f64,
    vals: [f64; MAX_FIELD_COMPONENTS],
    layout: &'a Layout,
    _d: PhantomData<D>,
}

impl<D: Dim> Out<'_, D> {
    /// Offset of own field `k`, which must exist and be of kind `want`.
    #[inline(always)]
    fn slot(&self, k: usize, want: FieldKind) -> usize {
        match self.layout.kinds.get(k) {
            Some(&kind) if kind == want => self.layout.offsets[k],
            Some(&kind) => {
                panic!("own field {k} is a {kind:?} field, written or read as a {want:?}")
            }
            None => panic!(
                "own field {k} does not exist (the closure's Spec declares {} fields)",
                self.layout.kinds.len()
            ),
        }
    }
    /// Sets scalar own field `k` (value of a computed field, rate of an integrated one).
    #[inline(always)]
    pub fn set(&mut self, k: usize, x: f64) {
        let o = self.slot(k, FieldKind::Scalar);
        self.vals[o] = x;
    }
    /// Adds to scalar own field `k`.
    #[inline(always)]
    pub fn add(&mut self, k: usize, x: f64) {
        let o = self.slot(k, FieldKind::Scalar);
        self.vals[o] += x;
    }
    /// Reads what has been written to scalar own field `k` so far.
    #[inline(always)]
    pub fn get(&self, k: usize) -> f64 {
        self.vals[self.slot(k, FieldKind::Scalar)]
    }
    /// Sets vector own field `k`.
    #[inline(always)]
    pub fn set_vec(&mut self, k: usize, v: D::V) {
        let o = self.slot(k, FieldKind::Vector);
        for c in 0..D::D {
            self.vals[o + c] = v.get(c);
        }
    }
    /// Adds to vector own field `k`.
    #[inline(always)]
    pub fn add_vec(&mut self, k: usize, v: D::V) {
        let o = self.slot(k, FieldKind::Vector);
        for c in 0..D::D {
            self.vals[o + c] += v.get(c);
        }
    }
    /// Reads what has been written to vector own field `k` so far.
    #[inline(always)]
    pub fn get_vec(&self, k: usize) -> D::V {
        let o = self.slot(k, FieldKind::Vector);
        D::V::from_slice_(&self.vals[o..o + D::D])
    }
    /// Sets symmetric-tensor own field `k` from the symmetric part of `m` (stored xx, yy, (zz),
    /// xy, (xz, yz)).
    #[inline(always)]
    pub fn set_sym(&mut self, k: usize, m: D::M) {
        let o = self.slot(k, FieldKind::SymTensor);
        let s = m.sym();
        for (c, (a, b)) in sym_order(D::D).iter().enumerate() {
            self.vals[o + c] = s.at(*a, *b);
        }
    }
    /// Adds the symmetric part of `m` to symmetric-tensor own field `k`.
    #[inline(always)]
    pub fn add_sym(&mut self, k: usize, m: D::M) {
        let o = self.slot(k, FieldKind::SymTensor);
        let s = m.sym();
        for (c, (a, b)) in sym_order(D::D).iter().enumerate() {
            self.vals[o + c] += s.at(*a, *b);
        }
    }
    /// Reads what has been written to symmetric-tensor own field `k` so far, as a matrix.
    #[inline(always)]
    pub fn get_sym(&self, k: usize) -> D::M {
        let o = self.slot(k, FieldKind::SymTensor);
        sym_from(&self.vals[o..], D::D)
    }
}

/// Storage order of a symmetric tensor's components: xx, yy, (zz), xy, (xz, yz).
#[inline(always)]
fn sym_order(d: usize) -> &'static [(usize, usize)] {
    if d == 2 {
        &[(0, 0), (1, 1), (0, 1)]
    } else {
        &[(0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)]
    }
}

/// The full symmetric matrix from its stored components.
#[inline(always)]
fn sym_from<M: Matrix>(s: &[f64], d: usize) -> M {
    let order = sym_order(d);
    M::from_fn(|a, b| {
        let (a, b) = if a <= b { (a, b) } else { (b, a) };
        let c = order.iter().position(|p| *p == (a, b)).unwrap_or(0);
        s[c]
    })
}

/// The adapter that turns a [`Closure`] into the ABI object. Public for the export macro only.
#[doc(hidden)]
pub struct Adapter<C: Closure> {
    closure: C,
    spec: Spec,
    scene: Scene,
    params_toml: String,
    ncomp2: Vec<usize>,
    ncomp3: Vec<usize>,
    layout2: Layout,
    layout3: Layout,
}

fn offsets_of(ncomp: &[usize]) -> Vec<usize> {
    let mut o = vec![0];
    for c in ncomp {
        o.push(o.last().unwrap() + c);
    }
    o
}

thread_local! {
    static IN_GUARD: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// Installs (once per plugin) a panic hook that stays silent for panics inside [`guarded`]
/// sections, whose message is returned to the host instead, and defers to the previous hook
/// otherwise. Without it the plugin's own std prints "thread '<unnamed>' panicked at" to stderr.
fn install_quiet_hook() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if !IN_GUARD.with(|g| g.get()) {
                previous(info);
            }
        }));
    });
}

/// Runs `f`, turning an error or a panic into an `RErr` with the panic message.
fn guarded<T, F: FnOnce() -> Result<T, String>>(f: F) -> RResult<T, RString> {
    install_quiet_hook();
    let was = IN_GUARD.with(|g| g.replace(true));
    let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(f));
    IN_GUARD.with(|g| g.set(was));
    match r {
        Ok(Ok(x)) => ROk(x),
        Ok(Err(e)) => RErr(e.into()),
        Err(p) => {
            let msg = p
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| p.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic payload".into());
            RErr(format!("panicked: {msg}").into())
        }
    }
}

impl<C: Closure> Adapter<C> {
    fn run<D: Dim>(&self, inp: &ChunkIn<'_>, out: &mut ChunkOut<'_>) -> Result<f64, String> {
        let (ncomp, layout) = if D::D == 2 {
            (&self.ncomp2, &self.layout2)
        } else {
            (&self.ncomp3, &self.layout3)
        };
        let offsets = &layout.offsets;
        let view = View::<D>::new(inp, ncomp)?;
        let (start, end) = (inp.start as usize, inp.end as usize);
        let len = end - start;
        let phase = inp.info.phase;
        if phase == phase::DT {
            let mut dt = f64::INFINITY;
            for i in start..end {
                dt = dt.min(self.closure.dt_max(&Particle { v: &view, i }));
            }
            return Ok(dt);
        }
        let acc: &mut [D::V] =
            bytemuck::try_cast_slice_mut(out.acc.as_mut_slice()).map_err(|e| e.to_string())?;
        let shift: &mut [D::V] =
            bytemuck::try_cast_slice_mut(out.shift.as_mut_slice()).map_err(|e| e.to_string())?;
        let drho = out.drho.as_mut_slice();
        let nu_t = out.nu_t.as_mut_slice();
        let has_nu_t = self.spec.eddy_viscosity;
        let mut fields: Vec<&mut [f64]> = out
            .fields
            .as_mut_slice()
            .iter_mut()
            .map(|s| s.as_mut_slice())
            .collect();
        if acc.len() != len
            || shift.len() != len
            || drho.len() != len
            || (has_nu_t && nu_t.len() != len)
        {
            return Err("host passed output arrays of inconsistent length".into());
        }
        if fields.len() != ncomp.len() || fields.iter().zip(ncomp).any(|(f, c)| f.len() != len * c)
        {
            return Err("host passed field output arrays of inconsistent length".into());
        }
        let stride = D::D + 3;
        if phase == phase::PAIR {
            view.check_geometry_window(start, end)?;
        }
        for l in 0..len {
            let i = start + l;
            let mut o = Out::<D> {
                acc: D::V::ZERO,
                drho: 0.0,
                shift: D::V::ZERO,
                nu_t: if has_nu_t { nu_t[l] } else { 0.0 },
                vals: [0.0; MAX_FIELD_COMPONENTS],
                layout,
                _d: PhantomData,
            };
            for (k, f) in fields.iter().enumerate() {
                let c = ncomp[k];
                o.vals[offsets[k]..offsets[k] + c].copy_from_slice(&f[l * c..(l + 1) * c]);
            }
            let pi = Particle { v: &view, i };
            match phase {
                phase::PRE => self.closure.pre(&pi, &mut o),
                phase::PAIR => {
                    let (a, b) = (view.nbr_start[i] as usize, view.nbr_end[i] as usize);
                    let vi = view.vel[i];
                    let (geom, first) = (view.nbr_geom, view.nbr_geom_first);
                    for k in a..b {
                        let j = view.nbr_j[k] as usize;
                        let g = &geom[(k - first) * stride..(k - first + 1) * stride];
                        let pair = Pair::<D> {
                            dx: D::V::from_slice_(g),
                            dv: vi - view.vel[j],
                            r: g[D::D],
                            w: g[D::D + 1],
                            f: g[D::D + 2],
                        };
                        self.closure
                            .pair(&pi, &Particle { v: &view, i: j }, &pair, &mut o);
                    }
                    self.closure.pair_done(&pi, &mut o);
                }
                phase::POST => self.closure.post(&pi, &mut o),
                phase::STEP => self.closure.step(&pi, &mut o),
                phase::INIT => self.closure.init(&pi, &mut o),
                p => return Err(format!("unknown phase {p}")),
            }
            acc[l] += o.acc;
            shift[l] += o.shift;
            drho[l] += o.drho;
            if has_nu_t {
                nu_t[l] = o.nu_t;
            }
            for (k, f) in fields.iter_mut().enumerate() {
                let c = ncomp[k];
                f[l * c..(l + 1) * c].copy_from_slice(&o.vals[offsets[k]..offsets[k] + c]);
            }
        }
        Ok(f64::INFINITY)
    }
}

impl<C: Closure> ClosureFfi for Adapter<C> {
    fn spec_json(&self) -> RString {
        serde_json::to_string(&self.spec).unwrap_or_default().into()
    }
    fn params_toml(&self) -> RString {
        self.params_toml.clone().into()
    }
    fn run_chunk(&self, input: &ChunkIn<'_>, out: &mut ChunkOut<'_>) -> RResult<f64, RString> {
        guarded(|| match input.info.dim {
            2 => self.run::<D2>(input, out),
            3 => self.run::<D3>(input, out),
            d => Err(format!("unsupported dimension {d}")),
        })
    }
}

/// The closure's `Info` (parameters documented with their defaults).
pub fn info_of<C: Closure>(version: &str) -> Result<Info, String> {
    let defaults = toml::Table::try_from(C::Params::default())
        .map_err(|e| format!("Params::default() is not a TOML table: {e}"))?;
    let mut params = C::param_docs();
    for p in &mut params {
        if let Some(v) = defaults.get(&p.key) {
            p.default = v.to_string();
        }
    }
    for (k, v) in &defaults {
        if !params.iter().any(|p| &p.key == k) {
            params.push(ParamDoc {
                key: k.clone(),
                default: v.to_string(),
                unit: "?".into(),
                description: String::new(),
            });
        }
    }
    Ok(Info {
        name: C::NAME.into(),
        version: version.into(),
        description: C::DESCRIPTION.into(),
        reference: C::REFERENCE.into(),
        sdk_version: SDK_VERSION.into(),
        params,
    })
}

/// The mixing length of a closure with the two conventional keys: `mixing_length` (metres) when it
/// is > 0, else `mixing_length_dx · Δx`. One rule for every closure, so that the same case lines
/// mean the same length whichever closure reads them. Negative or non-finite values are errors
/// naming the key.
pub fn mixing_length(metres: f64, in_dx: f64, dx: f64) -> Result<f64, String> {
    if !(metres.is_finite() && metres >= 0.0) {
        return Err(format!(
            "mixing_length must be finite and >= 0, got {metres}"
        ));
    }
    if !(in_dx.is_finite() && in_dx >= 0.0) {
        return Err(format!(
            "mixing_length_dx must be finite and >= 0, got {in_dx}"
        ));
    }
    Ok(if metres > 0.0 { metres } else { in_dx * dx })
}

/// Parses a closure's parameter table: unknown keys are errors naming the key.
pub fn parse_params<C: Closure>(params_toml: &str) -> Result<C::Params, String> {
    let given: toml::Table =
        toml::from_str(params_toml).map_err(|e| format!("parameters are not valid TOML: {e}"))?;
    let defaults = toml::Table::try_from(C::Params::default()).map_err(|e| e.to_string())?;
    for k in given.keys() {
        if !defaults.contains_key(k) {
            let known: Vec<&str> = defaults.keys().map(|s| s.as_str()).collect();
            return Err(format!(
                "unknown parameter `{k}` (known: {})",
                if known.is_empty() {
                    "none".to_string()
                } else {
                    known.join(", ")
                }
            ));
        }
    }
    let mut merged = defaults;
    merged.extend(given);
    C::Params::deserialize(toml::Value::Table(merged))
        .map_err(|e| format!("invalid parameter: {}", e.message()))
}

use serde::Deserialize as _;

/// Creates the ABI object for closure `C`. Public for the export macro and in-process tests.
pub fn create<C: Closure>(params_toml: &str, scene_json: &str) -> Result<ClosureBox, String> {
    let scene: Scene = serde_json::from_str(scene_json)
        .map_err(|e| format!("host sent an unreadable scene: {e}"))?;
    let params = parse_params::<C>(params_toml)?;
    let params_toml = toml::to_string(&params).unwrap_or_default();
    let closure = C::new(params, &scene)?;
    let mut spec = closure.spec();
    spec.phases = (C::HAS_PRE as u32)
        | (C::HAS_PAIR as u32) << 1
        | (C::HAS_POST as u32) << 2
        | (C::HAS_DT as u32) << 3
        | (C::HAS_STEP as u32) << 4
        | (C::HAS_INIT as u32) << 5;
    if spec.pair_stages == 0 {
        return Err("`pair_stages` must be >= 1".into());
    }
    for r in &spec.reductions {
        if spec.fields.get(r.field).map(|f| f.kind) != Some(FieldKind::Scalar) {
            return Err(format!(
                "reduction of field {} needs a declared scalar field",
                r.field
            ));
        }
    }
    check_reports(&spec)?;
    let ncomp2: Vec<usize> = spec.fields.iter().map(|f| f.kind.components(2)).collect();
    let ncomp3: Vec<usize> = spec.fields.iter().map(|f| f.kind.components(3)).collect();
    if ncomp3.iter().sum::<usize>() > MAX_FIELD_COMPONENTS {
        return Err(format!(
            "declares more than {MAX_FIELD_COMPONENTS} field components"
        ));
    }
    let kinds: Vec<FieldKind> = spec.fields.iter().map(|f| f.kind).collect();
    let adapter = Adapter {
        closure,
        spec,
        scene: scene.clone(),
        params_toml,
        layout2: Layout {
            offsets: offsets_of(&ncomp2),
            kinds: kinds.clone(),
        },
        layout3: Layout {
            offsets: offsets_of(&ncomp3),
            kinds,
        },
        ncomp2,
        ncomp3,
    };
    adapter.check_phases()?;
    Ok(ClosureFfi_TO::from_value(adapter, TD_Opaque))
}

/// Checks `energy_field` and `monitors` against the declared fields and reductions.
fn check_reports(spec: &Spec) -> Result<(), String> {
    if let Some(k) = spec.energy_field {
        match spec.fields.get(k) {
            Some(f) if f.kind == FieldKind::Scalar && f.mode == FieldMode::Computed => {}
            _ => {
                return Err(format!(
                    "`energy_field` {k} must name a declared computed scalar field"
                ))
            }
        }
    }
    for m in &spec.monitors {
        let ok = !m.name.is_empty()
            && m.name
                .chars()
                .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_');
        if !ok {
            return Err(format!("monitor name `{}` must be snake_case", m.name));
        }
        if m.reduction >= spec.reductions.len() {
            return Err(format!(
                "monitor `{}` names reduction {} of {}",
                m.name,
                m.reduction,
                spec.reductions.len()
            ));
        }
    }
    Ok(())
}

impl<C: Closure> Adapter<C> {
    /// Runs every phase once on a two-particle probe and compares which ones ran the default
    /// (empty) method with the `HAS_*` constants. A phase that is overridden but not declared
    /// would never be called by the host; one declared but not overridden costs a boundary
    /// crossing for nothing and usually means a typo in a method name.
    fn check_phases(&self) -> Result<(), String> {
        let names = ["pre", "pair", "post", "dt_max", "step", "init"];
        let consts = [
            "HAS_PRE", "HAS_PAIR", "HAS_POST", "HAS_DT", "HAS_STEP", "HAS_INIT",
        ];
        for (p, (name, konst)) in names.iter().zip(consts).enumerate() {
            let declared = self.spec.phases & (1 << p) != 0;
            DEFAULT_RAN.with(|d| d.set(false));
            // A probe that fails or panics ran the closure's own code: it is overridden.
            let ran_own = match testkit::probe(self, self.scene.dim, p as u32) {
                Ok(()) => !DEFAULT_RAN.with(|d| d.get()),
                Err(_) => true,
            };
            if ran_own && !declared {
                return Err(format!(
                    "`{name}` is implemented but `{konst}` is false, so the host would never call it: set `const {konst}: bool = true;`"
                ));
            }
            if declared && !ran_own {
                return Err(format!(
                    "`{konst}` is true but `{name}` is not implemented (check the method's name and signature)"
                ));
            }
        }
        Ok(())
    }
}

/// Version string of the closure crate that invoked `export_closure!`, kept by the macro.
#[doc(hidden)]
pub struct ModuleFns<C>(PhantomData<C>);

#[doc(hidden)]
pub trait VersionOf {
    const VERSION: &'static str;
}

extern "C" fn info_json_fn<C: Closure + VersionOf>() -> RResult<RString, RString> {
    guarded(|| {
        info_of::<C>(C::VERSION)
            .and_then(|i| serde_json::to_string(&i).map_err(|e| e.to_string()))
            .map(RString::from)
    })
}

extern "C" fn create_fn<C: Closure + VersionOf>(
    params: RStr<'_>,
    scene: RStr<'_>,
) -> RResult<ClosureBox, RString> {
    guarded(|| create::<C>(params.as_str(), scene.as_str()))
}

/// The root module of closure `C` (what the plugin exports; tests can use it in-process).
pub fn module_for<C: Closure + VersionOf>() -> ClosureLib_Ref {
    ClosureLib {
        info_json: info_json_fn::<C>,
        create: create_fn::<C>,
    }
    .leak_into_prefix()
}

/// Exports a [`Closure`] as a tsph plugin: `tsph_sdk::export_closure!(MyClosure);`.
///
/// Generates the abi_stable root-module symbol the host looks up, and a `pub fn root_module()`
/// that returns the same module for in-process use (tests linking the plugin as an rlib).
#[macro_export]
macro_rules! export_closure {
    (@module $t:ty) => {
        /// This plugin's root module, for in-process use.
        pub fn root_module() -> $crate::abi::ClosureLib_Ref {
            $crate::module_for::<$t>()
        }

        // Equivalent of `#[abi_stable::export_root_module]`, spelled with `$crate` paths so the
        // plugin crate does not need abi_stable as a direct dependency.
        #[doc(hidden)]
        #[no_mangle]
        pub static _1as_0lib_1header_0root_bmodule_bloader: $crate::abi_stable::library::LibHeader = {
            pub extern "C" fn _sabi_erased_module() -> $crate::abi_stable::library::RootModuleResult {
                $crate::abi_stable::library::__call_root_module_loader(root_module)
            }
            unsafe {
                $crate::abi_stable::library::LibHeader::from_constructor::<$crate::abi::ClosureLib_Ref>(
                    _sabi_erased_module,
                    $crate::abi_stable::library::CheckTypeLayout::Yes,
                )
            }
        };
    };
    ($t:ty) => {
        impl $crate::VersionOf for $t {
            const VERSION: &'static str = env!("CARGO_PKG_VERSION");
        }
        $crate::export_closure!(@module $t);
    };
}

pub mod testkit;

#[cfg(test)]
mod tests {
    use super::*;

    /// A chunk view over 8 particles of 2D with the neighbour rows `start`/`end` (into a list
    /// of 4 entries), the chunk `lo..hi` and the pair geometry `geom` of the entries from
    /// `first`; with `pair`, the pair phase's window check too.
    fn chunk_view(
        (start, end): (&[u32], &[u32]),
        (lo, hi): (u64, u64),
        (geom, first): (&[f64], u64),
        pair: bool,
    ) -> Result<(), String> {
        use abi_stable::std_types::RSlice;
        let n = 8;
        let (pos, vel) = (vec![0.0; 2 * n], vec![0.0; 2 * n]);
        let (scal, id) = (vec![1.0; n], (0..n as u64).collect::<Vec<_>>());
        let nbr_j = vec![0u32; 4];
        let ci = ChunkIn {
            info: StepInfo {
                n: n as u64,
                dim: 2,
                ..StepInfo::default()
            },
            start: lo,
            end: hi,
            id: RSlice::from_slice(&id),
            pos: RSlice::from_slice(&pos),
            vel: RSlice::from_slice(&vel),
            rho: RSlice::from_slice(&scal),
            p: RSlice::from_slice(&scal),
            mass: RSlice::from_slice(&scal),
            nu_t: RSlice::from_slice(&[]),
            acc: RSlice::from_slice(&[]),
            nbr_start: RSlice::from_slice(start),
            nbr_end: RSlice::from_slice(end),
            nbr_j: RSlice::from_slice(&nbr_j),
            nbr_geom: RSlice::from_slice(geom),
            nbr_geom_first: first,
            grad_v: RSlice::from_slice(&[]),
            smoothed_v: RSlice::from_slice(&[]),
            grad_smoothed_v: RSlice::from_slice(&[]),
            grad_rho: RSlice::from_slice(&[]),
            fields: RSlice::from_slice(&[]),
            reductions: RSlice::from_slice(&[]),
            kind: RSlice::from_slice(&[]),
            wall: RSlice::from_slice(&[]),
        };
        let v = View::<D2>::new(&ci, &[])?;
        if pair {
            v.check_geometry_window(lo as usize, hi as usize)?;
        }
        Ok(())
    }

    /// The driver checks the neighbour rows of its own chunk, and only those: a malformed row
    /// inside the chunk is an error, rows elsewhere are not read (checking all n rows per
    /// chunk made each phase cost O(n²/chunk); at 256² it was most of a closure's time).
    #[test]
    fn a_chunk_checks_its_own_neighbour_rows_only() {
        let geom = vec![0.0; 4 * 5];
        // Rows 0–3 valid (one neighbour each); row 4 ends before it starts, row 6 points past
        // the list (rows 5 and 7 are valid and empty).
        let start = [0, 1, 2, 3, 3, 2, 9, 0];
        let end = [1, 2, 3, 4, 2, 2, 9, 0];
        let view = |lo, hi| chunk_view((&start, &end), (lo, hi), (&geom, 0), false);
        assert!(view(0, 4).is_ok());
        for (lo, hi) in [(4, 8), (3, 5), (6, 7)] {
            let e = view(lo, hi).unwrap_err();
            assert!(e.contains("inconsistent"), "{lo}..{hi}: {e}");
        }
    }

    /// The pair phase's geometry may be a window of the list (SDK 0.6): it must cover every
    /// non-empty row of the chunk and lie inside the list; the driver reads no entry outside
    /// it, and a window that misses a row, or none at all, is an error naming it.
    #[test]
    fn a_pair_phase_window_must_cover_the_chunk() {
        // Rows 0–3 hold entries 0, 1, 2 and 3; rows 4–7 are empty.
        let (start, end) = ([0, 1, 2, 3, 4, 4, 4, 4], [1, 2, 3, 4, 4, 4, 4, 4]);
        let rows = (&start[..], &end[..]);
        let g = |entries: usize| vec![0.0; entries * 5];
        // Entries 1..3 cover rows 1 and 2, and empty rows need none.
        assert!(chunk_view(rows, (1, 3), (&g(2), 1), true).is_ok());
        assert!(chunk_view(rows, (4, 8), (&[], 0), true).is_ok());
        assert!(chunk_view(rows, (0, 4), (&g(4), 0), true).is_ok());
        for (chunk, (n, first)) in [((0, 3), (2, 1)), ((1, 4), (2, 1)), ((2, 3), (1, 1))] {
            let e = chunk_view(rows, chunk, (&g(n), first), true).unwrap_err();
            assert!(e.contains("misses a row"), "{chunk:?}: {e}");
        }
        let e = chunk_view(rows, (0, 2), (&[], 0), true).unwrap_err();
        assert!(e.contains("no pair geometry"), "{e}");
        // A window reaching past the list, or of part of an entry, is malformed.
        for (n, first, extra) in [(2, 3, 0), (1, 0, 2), (1, u64::MAX, 0)] {
            let mut w = g(n);
            w.extend(std::iter::repeat_n(0.0, extra));
            let e = chunk_view(rows, (0, 1), (&w, first), true).unwrap_err();
            assert!(e.contains("inconsistent"), "{n} {first} {extra}: {e}");
        }
    }

    /// `energy_field` must name a computed scalar field; monitors a declared reduction, by a
    /// snake_case name (it becomes a CSV column).
    #[test]
    fn reports_are_checked_against_the_declared_fields() {
        let base = Spec {
            fields: vec![
                FieldDecl::computed("e", FieldKind::Scalar, "J/kg"),
                FieldDecl::computed("v", FieldKind::Vector, "m/s"),
                FieldDecl::integrated("k", FieldKind::Scalar, "J/kg", 0.0),
            ],
            reductions: vec![Reduction {
                field: 0,
                op: ReduceOp::Max,
            }],
            ..Spec::default()
        };
        let with = |e: Option<usize>, m: &[(&str, usize)]| Spec {
            energy_field: e,
            monitors: m
                .iter()
                .map(|(n, r)| Monitor {
                    name: n.to_string(),
                    reduction: *r,
                })
                .collect(),
            ..base.clone()
        };
        assert!(check_reports(&with(Some(0), &[("residual", 0)])).is_ok());
        for (s, what) in [
            (with(Some(1), &[]), "energy_field"),
            (with(Some(2), &[]), "energy_field"),
            (with(Some(9), &[]), "energy_field"),
            (with(None, &[("Res idual", 0)]), "snake_case"),
            (with(None, &[("residual", 1)]), "reduction 1 of 1"),
        ] {
            let e = check_reports(&s).unwrap_err();
            assert!(e.contains(what), "{e}");
        }
    }
}
