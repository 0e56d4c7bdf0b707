//! The simulation state (struct-of-arrays particle storage with persistent ids), the shared
//! right-hand side (`evaluate`: neighbours, density, EOS, derived fields, closure phases, the
//! fused pair loop), the time-step limits and the closure calls. How a step is taken from one
//! right-hand side to the next is the scheme's (`crate::scheme`; today kick–drift–kick).

pub use crate::analysis::stability::Instability;
mod relax;
pub use relax::RelaxReport;

use crate::case::Case;
use crate::closures::Instance;
use crate::flow;
use crate::kernel::Kernel;
use crate::neighbours::{self, Grid, Neighbours};
use crate::physics::{self, Derived, DerivedNeeds, ForceIn, Params};
use crate::with_geom;

use rand::{Rng, SeedableRng};
use rayon::prelude::*;
use std::time::Instant;

use tsph_sdk::{phase, DensityMode, Dim, Gradient, Scene, Vector};

/// Wall time per phase (s).
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct PhaseTimes {
    /// Sorting particles by cell (included in `neighbours`).
    pub sort: f64,
    /// Verlet list builds (included in `neighbours`).
    #[serde(default)]
    pub list_build: f64,
    /// Sorting, neighbour lists and the per-step pair geometry.
    pub neighbours: f64,
    /// Summation density and EOS.
    pub density: f64,
    /// Derived fields.
    pub derived_fields: f64,
    /// Closure `pre` phase.
    pub closure_pre: f64,
    /// Host pair loop.
    pub forces: f64,
    /// Closure `pair` phase.
    pub closure_pair: f64,
    /// Closure `post` and `dt` phases.
    pub closure_post: f64,
    /// Kicks, drift, dt.
    pub integration: f64,
    /// Diagnostics and files.
    pub output: f64,
}

/// The state of a run in dimension `D`.
pub struct Sim<D: Dim> {
    /// Discretisation constants.
    pub pr: Params,
    /// Kernel.
    pub kernel: Kernel,
    /// Cell grid / box.
    pub grid: Grid,
    /// Neighbouring cells of each cell.
    pub stencil: Vec<Vec<neighbours::StencilCell>>,
    /// Scene handed to closures.
    pub scene: Scene,
    /// Case.
    pub case: Case,
    /// Persistent ids.
    pub id: Vec<u64>,
    /// Positions.
    pub pos: Vec<D::V>,
    /// Velocities (predicted during evaluation, final after the step).
    pub vel: Vec<D::V>,
    /// Half-step velocities.
    pub vel_half: Vec<D::V>,
    /// Densities.
    pub rho: Vec<f64>,
    /// Half-step densities.
    pub rho_half: Vec<f64>,
    /// Pressures.
    pub p: Vec<f64>,
    /// Masses.
    pub mass: Vec<f64>,
    /// Accelerations of the last evaluation.
    pub acc: Vec<D::V>,
    /// Density rates.
    pub drho: Vec<f64>,
    /// Advection shift.
    pub shift: Vec<D::V>,
    /// Eddy viscosity (empty without one).
    pub nu_t: Vec<f64>,
    /// Derived fields.
    pub derived: Derived<D>,
    /// Closure fields (values).
    pub fields: Vec<Vec<f64>>,
    /// Closure fields at the half step (integrated fields only).
    pub fields_half: Vec<Vec<f64>>,
    /// Closure field rates (integrated fields only).
    pub rates: Vec<Vec<f64>>,
    /// Neighbour list of the current positions.
    pub nb: Neighbours,
    /// Store the pair geometry once per step (the wall condition reads it, and
    /// `sph.pair_geometry = "stored"` asks for it) rather than computing it in each host pass
    /// ([`neighbours::PairGeom`]).
    pub store_geometry: bool,
    /// `sph.fuse_derived` (see [`Sim::fuses_derived`]).
    fuse: crate::case::FuseDerived,
    /// Under `auto`, the largest pair list kept whatever the passes (bytes):
    /// [`neighbours::STORE_MAX_BYTES`]; a field so that a test can reach the bound at a small
    /// size.
    list_limit: usize,
    /// Positions at the last list build (Verlet reference).
    pub pos_ref: Vec<D::V>,
    /// Verlet skin (m).
    pub skin: f64,
    /// Number of list builds.
    pub rebuilds: u64,
    /// Largest particle displacement of the last step.
    pub max_step_disp: f64,
    /// Time.
    pub t: f64,
    /// Steps taken.
    pub step: u64,
    /// dt bound from the closure's last `dt` phase.
    pub closure_dt: f64,
    /// The closure.
    pub closure: Option<Instance>,
    /// Host needs.
    pub needs: DerivedNeeds,
    /// Phase timers.
    pub times: PhaseTimes,
    /// Pair interactions evaluated (per pass over the list, summed).
    pub pair_interactions: u64,
    /// Number of pair passes per evaluation (for reporting).
    pub pair_passes: u64,
    /// The force loop's term set at the last evaluation (`physics::forces`'s name).
    pub force_terms: &'static str,
    /// The closure's init phase has run (it runs once, before the first evaluation of a run
    /// that starts at step 0; a restart never runs it).
    pub initialised: bool,
    /// The time-integration scheme (`Sim::advance` delegates to it).
    pub scheme: &'static dyn crate::scheme::Scheme<D>,
    /// Output buffers of the closure's step phase (acc = Δv, drho, shift), kept between steps.
    pub(crate) step_scratch: (Vec<D::V>, Vec<f64>, Vec<D::V>),
    /// Copies a closure phase works on, kept between calls so that no phase allocates its
    /// per-particle arrays afresh (`closures::phases`).
    pub(crate) phase_scratch: crate::closures::PhaseScratch<D>,
    /// Where the particles are: lattice, fluid region, box, walls.
    pub layout: flow::Layout,
    /// Particle kinds (`walls::FLUID`, `walls::WALL`); empty when the scene has no walls.
    pub kind: Vec<u8>,
    /// Prescribed velocity of each particle (wall particles; empty without walls).
    pub wall_vel: Vec<D::V>,
    /// Scratch of the force pass: what its pair terms read of a neighbour (`physics::pair_data`).
    pub pair_data: Vec<physics::PairData<D::V>>,
    /// Indices of the wall particles in the current order (derived from `kind`, refreshed
    /// after each reordering), so the per-evaluation wall passes scan only the walls.
    pub(crate) wall_index: Vec<u32>,
    /// Body force (acceleration) on the fluid.
    pub body_force: D::V,
    /// Distance to the nearest wall and the unit normal into the fluid, `1 + dim` per
    /// particle (negative inside a wall); filled only when the closure declares it.
    pub wall_distance: Vec<f64>,
    /// What the particle relaxation before the run did (`flow.relax`; None: not run).
    pub relaxed: Option<RelaxReport>,
}

/// The scene a case sets up (what closures are told), without building particles.
pub fn scene_of(case: &Case) -> Scene {
    let dim = case.dimension as usize;
    let lay = flow::layout(case);
    let dx = lay.dx;
    let h = case.sph.h_over_dx * dx;
    let size = lay.box_size;
    Scene {
        dim: dim as u32,
        particles: lay.fluid_particles() as u64,
        dx,
        h,
        support: case.sph.kernel.q_max() * h,
        box_size: size,
        rho0: case.fluid.rho0,
        c0: case.sph.c0,
        nu: flow::viscosity(case),
        gamma: case.eos.gamma,
        background_pressure: case.eos.background_pressure,
        density: case.sph.density,
        seed: case.seed,
        kernel: serde_json::to_value(case.sph.kernel)
            .ok()
            .and_then(|v| v.as_str().map(String::from))
            .unwrap_or_default(),
        w_dx: Kernel::new(case.sph.kernel, dim, h).eval(dx).0,
        velocity: case.flow.velocity,
        scheme: crate::scheme::name_of(case).into(),
        walls: lay.walls.is_some(),
    }
}

/// Fluid particles on the lattice with the flow's initial velocity and the density of its
/// initial pressure (inverse EOS); the seeded perturbation moves the particles only. The
/// flow sees fluid coordinates (box coordinates less the wall offset).
fn initial_particles<D: Dim>(
    case: &Case,
    lay: &flow::Layout,
    grid: &Grid,
    pr: &Params,
) -> (Vec<D::V>, Vec<D::V>, Vec<f64>) {
    let (dim, dx) = (D::D, lay.dx);
    let n = lay.fluid_particles();
    let the_flow = flow::of(case);
    let origin = |d: usize| match lay.walls {
        Some(w) if w.spec.axis == d => w.offset,
        _ => 0.0,
    };
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(case.seed);
    let (mut pos, mut vel, mut rho) = (
        Vec::with_capacity(n),
        Vec::with_capacity(n),
        Vec::with_capacity(n),
    );
    for idx in 0..n {
        let mut x3 = [0.0; 3];
        let mut rest = idx;
        for (d, c) in x3.iter_mut().enumerate().take(dim) {
            *c = ((rest % lay.lattice[d]) as f64 + 0.5) * dx;
            rest /= lay.lattice[d];
        }
        let (v3, p) = the_flow.initial(case, x3);
        let mut x = D::V::from_slice_(&x3);
        for d in 0..dim {
            x.set(d, x.get(d) + origin(d));
        }
        if case.flow.perturbation > 0.0 {
            for d in 0..dim {
                let s: f64 = rng.random::<f64>() * 2.0 - 1.0;
                x.set(d, x.get(d) + s * case.flow.perturbation * dx);
            }
        }
        pos.push(grid.wrap(x));
        vel.push(D::V::from_slice_(&v3));
        rho.push(pr.density(p + pr.pb));
    }
    (pos, vel, rho)
}

/// Wall particles: `layers` lattice layers below the fluid and above it along the wall axis,
/// with the walls' prescribed velocities. Returns positions and velocities.
fn wall_particles<D: Dim>(lay: &flow::Layout) -> (Vec<D::V>, Vec<D::V>) {
    let Some(w) = lay.walls else {
        return (Vec::new(), Vec::new());
    };
    let (ax, dx) = (w.spec.axis, lay.dx);
    let mut counts = lay.lattice;
    counts[ax] = w.layers;
    let per_wall: usize = counts[..D::D].iter().product();
    let (mut pos, mut vel) = (Vec::new(), Vec::new());
    for (side, v) in w.spec.velocity.iter().enumerate() {
        let base = if side == 0 {
            0.0
        } else {
            w.offset + lay.fluid_box[ax]
        };
        for idx in 0..per_wall {
            let mut x = D::V::ZERO;
            let mut rest = idx;
            for d in 0..D::D {
                let k = rest % counts[d];
                rest /= counts[d];
                let c = (k as f64 + 0.5) * dx;
                x.set(d, if d == ax { base + c } else { c });
            }
            pos.push(x);
            vel.push(D::V::from_slice_(v));
        }
    }
    (pos, vel)
}

impl<D: Dim> Sim<D> {
    /// Sets up particles on a lattice with the case's initial field. The closure is attached
    /// afterwards with [`Sim::attach`].
    pub fn new(case: &Case) -> Result<Sim<D>, String> {
        let dim = D::D;
        let lay = flow::layout(case);
        let dx = lay.dx;
        let h = case.sph.h_over_dx * dx;
        let kernel = Kernel::new(case.sph.kernel, dim, h);
        let size = lay.box_size;
        let skin = case.sph.verlet_skin * kernel.support;
        let grid = Grid::new(dim, size, kernel.support + skin)?;
        let nu = flow::viscosity(case);
        let pr = Params {
            dim,
            h,
            w0: kernel.w0(),
            rho0: case.fluid.rho0,
            c0: case.sph.c0,
            nu,
            gamma: case.eos.gamma,
            pb: case.eos.background_pressure,
            density: case.sph.density,
            delta: case.sph.delta_sph,
            viscosity: case.sph.viscosity,
            alpha: case.sph.artificial_viscosity,
            shifting: case.sph.shifting,
            u_ref: case.flow.velocity,
            w_dx: kernel.eval(dx).0,
            pressure_on: true,
            continuity_on: true,
            nu_t_applied: false,
            viscosity_on: nu > 0.0,
            eta2: case.sph.eta2 * h * h,
        };
        let (mut pos, mut vel, mut rho) = initial_particles::<D>(case, &lay, &grid, &pr);
        let n_fluid = pos.len();
        let (wpos, wvel) = wall_particles::<D>(&lay);
        let rho0 = case.fluid.rho0;
        let (kind, wall_vel) = if lay.walls.is_some() {
            let mut kind = vec![crate::walls::FLUID; n_fluid];
            kind.resize(n_fluid + wpos.len(), crate::walls::WALL);
            let mut wv = vec![D::V::ZERO; n_fluid];
            wv.extend_from_slice(&wvel);
            (kind, wv)
        } else {
            (Vec::new(), Vec::new())
        };
        pos.extend(wpos);
        vel.extend(wvel);
        rho.resize(pos.len(), rho0);
        let n = pos.len();
        let vol = dx.powi(dim as i32);
        let mass: Vec<f64> = rho.iter().map(|r| r * vol).collect();
        // With summation density ρ follows from the positions; the masses start uniform
        // (ρ0 Δx^d) and, with `summation_mass = "kernel_sum"`, are set from the kernel sums in
        // the first evaluation (`equilibrate_masses`), when the neighbour list exists.
        let mass = if case.sph.density == DensityMode::Summation {
            vec![rho0 * vol; n]
        } else {
            mass
        };
        let scene = scene_of(case);
        let needs = DerivedNeeds {
            grad_rho: case.sph.delta_sph > 0.0 && case.sph.density == DensityMode::Continuity,
            corrected: case.sph.delta_sph > 0.0 && case.sph.density == DensityMode::Continuity,
            ..Default::default()
        };
        Ok(Sim {
            pr,
            kernel,
            stencil: neighbours::stencils(&grid),
            grid,
            scene,
            case: case.clone(),
            id: (0..n as u64).collect(),
            vel_half: vel.clone(),
            vel,
            rho_half: rho.clone(),
            p: vec![0.0; n],
            rho,
            mass,
            acc: vec![D::V::ZERO; n],
            drho: vec![0.0; n],
            shift: vec![D::V::ZERO; n],
            nu_t: Vec::new(),
            derived: Derived::default(),
            fields: Vec::new(),
            fields_half: Vec::new(),
            rates: Vec::new(),
            nb: Neighbours::default(),
            store_geometry: lay.walls.is_some()
                || case.sph.pair_geometry == crate::case::PairGeometry::Stored,
            fuse: case.sph.fuse_derived,
            list_limit: neighbours::STORE_MAX_BYTES,
            pos_ref: Vec::new(),
            skin,
            rebuilds: 0,
            max_step_disp: 0.0,
            pos,
            t: 0.0,
            step: 0,
            closure_dt: f64::INFINITY,
            closure: None,
            needs,
            times: PhaseTimes::default(),
            pair_interactions: 0,
            pair_passes: 0,
            force_terms: "",
            initialised: false,
            scheme: crate::scheme::of::<D>(case),
            step_scratch: Default::default(),
            phase_scratch: Default::default(),
            body_force: D::V::from_slice_(&flow::of(case).body_force(case)),
            layout: lay,
            wall_index: crate::walls::index(&kind),
            kind,
            wall_vel,
            pair_data: Vec::new(),
            wall_distance: Vec::new(),
            relaxed: None,
        })
    }

    /// Summation density with `summation_mass = "kernel_sum"`: before the first evaluation
    /// `rho` holds the exact initial density ρ* (the flow's pressure through the inverted EOS).
    /// The masses solve `Σ_j m_j W_ij = ρ*_i` at the initial positions, so the run starts in the
    /// flow's pressure field instead of the lattice's kernel-sum error times c0²: Richardson
    /// iteration `m ← m + (ρ* − Σ m W)/Σ W` from `m = ρ*/Σ W` (the kernel matrix is positive
    /// with largest eigenvalue ≈ Σ W, so it converges; the lattice-scale modes it cannot reach
    /// are those the kernel filters out). Stops at a residual of 1e-12 ρ0 or 50 sweeps.
    fn equilibrate_masses(&mut self) {
        if self.case.sph.summation_mass != crate::case::SummationMass::KernelSum {
            return;
        }
        let n = self.n();
        let target = self.rho.clone();
        let mut sums = vec![0.0; n];
        let ones = vec![1.0; n];
        with_geom!(&self.nb, &self.grid, &self.kernel, &self.pos, |g| {
            physics::summation_density::<D, _>(&self.pr, g, &ones, &mut sums)
        });
        for ((m, r), s) in self.mass.iter_mut().zip(&target).zip(&sums) {
            *m = r / s;
        }
        let mut rho = vec![0.0; n];
        for _ in 0..50 {
            with_geom!(&self.nb, &self.grid, &self.kernel, &self.pos, |g| {
                physics::summation_density::<D, _>(&self.pr, g, &self.mass, &mut rho)
            });
            let mut worst: f64 = 0.0;
            for i in 0..n {
                let r = target[i] - rho[i];
                worst = worst.max(r.abs());
                self.mass[i] += r / sums[i];
            }
            if worst < 1e-12 * self.pr.rho0 {
                break;
            }
        }
    }

    /// Number of particles.
    pub fn n(&self) -> usize {
        self.pos.len()
    }

    /// True for a fluid particle (every particle of a scene without walls).
    #[inline]
    pub fn is_fluid(&self, i: usize) -> bool {
        self.kind.is_empty() || self.kind[i] == crate::walls::FLUID
    }

    /// Number of fluid particles.
    pub fn n_fluid(&self) -> usize {
        self.layout.fluid_particles()
    }

    /// Fluid particles' wrapped positions in fluid coordinates (box less the wall offset) and
    /// velocities, as 3-vectors (unused components 0), for analyses that do not depend on the
    /// dimension.
    pub fn state3(&self) -> (Vec<[f64; 3]>, Vec<[f64; 3]>) {
        let to3 = |v: D::V| {
            let mut a = [0.0; 3];
            for (d, x) in a.iter_mut().enumerate().take(D::D) {
                *x = v.get(d);
            }
            a
        };
        let shift = self.layout.walls.map(|w| (w.spec.axis, w.offset));
        let fluid = (0..self.n()).filter(|&i| self.is_fluid(i));
        let pos = fluid
            .clone()
            .map(|i| {
                let mut x = to3(self.grid.wrap(self.pos[i]));
                if let Some((ax, off)) = shift {
                    x[ax] -= off;
                }
                x
            })
            .collect();
        let vel = fluid.map(|i| to3(self.vel[i])).collect();
        (pos, vel)
    }

    /// Attaches a closure: checks its requirements, allocates its fields and adds its needs.
    pub fn attach(&mut self, inst: Instance) -> Result<(), String> {
        inst.check_requirements(&self.scene)?;
        // A closure's pair phase reads the stored geometry, or over an indexed list each
        // chunk's, written into a scratch window as the chunk runs (`closures::phases`): a
        // closure forces no stored list (SDK 0.6).
        let n = self.n();
        let spec = &inst.spec;
        if spec.eddy_viscosity {
            self.nu_t = vec![0.0; n];
        }
        let terms = spec.host_terms;
        self.pr.pressure_on = terms.pressure;
        self.pr.continuity_on = terms.continuity;
        if !terms.shifting {
            self.pr.shifting = 0.0;
        }
        if !terms.density_diffusion {
            self.pr.delta = 0.0;
        }
        let applied_nu_t = spec.eddy_viscosity && spec.apply_eddy_viscosity;
        self.pr.nu_t_applied = applied_nu_t;
        self.pr.viscosity_on = terms.viscosity && (self.pr.nu > 0.0 || applied_nu_t);
        let nc = inst.ncomp(D::D);
        self.fields = spec
            .fields
            .iter()
            .zip(&nc)
            .map(|(f, &c)| vec![f.initial; n * c])
            .collect();
        self.fields_half = self.fields.clone();
        self.rates = nc.iter().map(|&c| vec![0.0; n * c]).collect();
        let nd = spec.needs;
        let corrected = nd.velocity_gradient == Gradient::Corrected;
        self.needs.grad_v |= nd.velocity_gradient != Gradient::None;
        self.needs.corrected |= corrected;
        self.needs.corrected_v |= corrected;
        self.needs.smoothed_v |= nd.smoothed_velocity || nd.smoothed_velocity_gradient;
        self.needs.grad_smoothed_v |= nd.smoothed_velocity_gradient;
        self.needs.grad_rho |= nd.density_gradient;
        if nd.wall_distance {
            if self.layout.walls.is_none() {
                return Err(format!(
                    "closure `{}` needs the wall distance (needs.wall_distance), but this scene has no walls: use a flow with walls",
                    inst.info.name
                ));
            }
            self.wall_distance = vec![0.0; n * (D::D + 1)];
        }
        self.closure = Some(inst);
        Ok(())
    }

    /// Puts the state in the order `perm` (new index → old) at a list rebuild: all but what the
    /// next evaluation recomputes before reading it (ρ̇, field rates: [`Sim::permute_rates`]).
    pub(crate) fn permute_all(&mut self, perm: &[u32]) {
        reorder(&mut self.id, perm);
        reorder(&mut self.pos, perm);
        reorder(&mut self.vel, perm);
        reorder(&mut self.vel_half, perm);
        reorder(&mut self.rho, perm);
        reorder(&mut self.rho_half, perm);
        reorder(&mut self.mass, perm);
        reorder(&mut self.acc, perm);
        reorder(&mut self.shift, perm);
        reorder(&mut self.nu_t, perm);
        reorder(&mut self.kind, perm);
        reorder(&mut self.wall_vel, perm);
        let n = self.pos.len();
        for k in 0..self.fields.len() {
            let c = self.fields[k].len() / n.max(1);
            reorder_rows(&mut self.fields[k], perm, c);
            reorder_rows(&mut self.fields_half[k], perm, c);
        }
    }

    /// Puts ρ̇ and the closure field rates in the order `perm` too: a restored state, whose first
    /// kick reads them before any evaluation.
    pub(crate) fn permute_rates(&mut self, perm: &[u32]) {
        reorder(&mut self.drho, perm);
        let n = self.pos.len();
        for r in &mut self.rates {
            let c = r.len() / n.max(1);
            reorder_rows(r, perm, c);
        }
    }

    /// Keeps the neighbour list valid: when some particle has moved more than half the Verlet skin
    /// since the last build, wraps positions into the box, sorts by cell and rebuilds the list
    /// (radius support + skin); then recomputes every pair's geometry at the current positions.
    pub fn neighbours(&mut self) {
        self.neighbours_fusing(false);
    }

    /// Whether this evaluation computes the derived fields inside the geometry pass, each
    /// particle's right after its row of the active list ([`neighbours::update_geometry_with`]):
    /// when the geometry is stored and the state the fields read is final when the geometry is
    /// (no summation density, no wall pass in between); under `sph.fuse_derived = "auto"` in 3D
    /// only. Measured (docs/results/geometry/fusion-*, and A/B bench runs): in 3D fused was as
    /// fast or faster in every measurement; in 2D the runs scatter by ±20 % and the sign of the
    /// difference changed between repetitions of the same step, so 2D keeps the separate pass.
    /// Same bits as the separate pass: the same rows in the same order (`tests/tgv.rs`).
    pub fn fuses_derived(&self) -> bool {
        use crate::case::FuseDerived;
        self.needs.any()
            && self.pr.density != DensityMode::Summation
            && self.layout.walls.is_none()
            && self.stores_geometry()
            && match self.fuse {
                FuseDerived::On => true,
                FuseDerived::Off => false,
                FuseDerived::Auto => D::D == 3,
            }
    }

    /// Bytes of the stored geometry and the active list's indices (sized by the Verlet list).
    fn geometry_bytes(&self) -> usize {
        self.nb.pairs() * ((D::D + 3) * 8 + 4)
    }

    /// [`Sim::neighbours`], with the derived fields fused into the geometry pass if `may_fuse`
    /// and [`Sim::fuses_derived`]; returns whether they were. The layout is chosen after the
    /// rebuild, from the list this step uses: chosen from the list before it (empty at the
    /// first step, so every layout "fitted") the first step of a 10⁷-particle 3D case fused
    /// into a stored list of 74 GB, which aborted the run.
    fn neighbours_fusing(&mut self, may_fuse: bool) -> bool {
        let t0 = Instant::now();
        let half_skin2 = 0.25 * self.skin * self.skin;
        let stale = self.pos_ref.len() != self.pos.len()
            || self
                .pos
                .par_iter()
                .zip(self.pos_ref.par_iter())
                .any(|(x, r)| (*x - *r).norm2() >= half_skin2);
        if stale {
            let grid = &self.grid;
            self.pos.par_iter_mut().for_each(|x| *x = grid.wrap(*x));
            let (perm, cell_start) = neighbours::sort_by_cell::<D>(&self.grid, &self.pos);
            self.permute_all(&perm);
            self.wall_index = crate::walls::index(&self.kind);
            let t1 = Instant::now();
            self.times.sort += (t1 - t0).as_secs_f64();
            neighbours::build::<D>(
                &self.grid,
                &self.stencil,
                self.kernel.support + self.skin,
                &self.pos,
                cell_start,
                &mut self.nb,
            );
            self.pos_ref.clone_from(&self.pos);
            self.rebuilds += 1;
            self.times.list_build += t1.elapsed().as_secs_f64();
        }
        self.nb.index_only = self.indexes_geometry();
        self.nb.recompute_kernel = self.recomputes_kernel();
        let fuse = may_fuse && self.fuses_derived();
        if fuse {
            physics::derived_fused::<D>(
                &self.pr,
                &self.grid,
                &self.kernel,
                &self.pos,
                &mut self.nb,
                &self.vel,
                &self.rho,
                &self.mass,
                self.needs,
                &mut self.derived,
            );
        } else if self.stores_geometry() {
            neighbours::update_geometry::<D>(&self.grid, &self.kernel, &self.pos, &mut self.nb);
        } else {
            self.nb.forget_geometry();
        }
        self.times.neighbours += t0.elapsed().as_secs_f64();
        fuse
    }

    /// Bytes the state's arrays use (lengths: particles, fields, the list and its geometry,
    /// the list build's buffers), what `tsph bench` reports per particle. The process's peak
    /// resident memory (`summary.json`) adds the binary, the plugin and the allocator's slack.
    pub fn array_bytes(&self) -> usize {
        fn b<T>(v: &Vec<T>) -> usize {
            v.len() * std::mem::size_of::<T>()
        }
        let vectors = [
            &self.pos,
            &self.vel,
            &self.vel_half,
            &self.acc,
            &self.shift,
            &self.pos_ref,
        ];
        let scalars = [
            &self.rho,
            &self.rho_half,
            &self.p,
            &self.mass,
            &self.drho,
            &self.nu_t,
        ];
        let fields: usize = [&self.fields, &self.fields_half, &self.rates]
            .iter()
            .flat_map(|f| f.iter())
            .map(b)
            .sum();
        let d = &self.derived;
        let derived =
            b(&d.grad_v) + b(&d.smoothed_v) + b(&d.grad_smoothed_v) + b(&d.grad_rho) + b(&d.m_inv);
        let nb = &self.nb;
        let list = b(&nb.start)
            + b(&nb.j)
            + b(&nb.astart)
            + b(&nb.aend)
            + b(&nb.aj)
            + b(&nb.geom)
            + b(&nb.ashift)
            + b(&nb.shift)
            + b(&nb.cell_start)
            + nb.buffer_bytes();
        vectors.iter().map(|v| b(v)).sum::<usize>()
            + scalars.iter().map(|v| b(v)).sum::<usize>()
            + b(&self.id)
            + b(&self.kind)
            + fields
            + derived
            + list
    }

    /// Pairs within the support this step (the active list's length; counted from the
    /// positions when the geometry is computed).
    pub fn active_pairs(&self) -> usize {
        use crate::neighbours::PairGeom;
        let support = self.kernel.support;
        with_geom!(&self.nb, &self.grid, &self.kernel, &self.pos, |g| {
            (0..self.n())
                .map(|i| {
                    PairGeom::<D>::range(g, i)
                        .filter(|&k| PairGeom::<D>::pair(g, i, k).2 < support)
                        .count()
                })
                .sum()
        })
    }

    /// Whether this step's active list is built, with its geometry stored (see
    /// `store_geometry`) or indexed ([`Sim::indexes_geometry`]). Under `auto` it is
    /// computed only where that measured faster (docs/results/geometry): when the force loop is
    /// the one host pass that reads it, the array exceeds [`neighbours::STORE_LIMIT_BYTES`] and
    /// the loop has no lanes over it (in 2D the AVX2 force lanes read a stored list only: with
    /// them, storing measured 1.3–1.5× as fast as computing from 200² to 1000²,
    /// docs/results/geometry-2d-lanes).
    /// With a second pass (δ-SPH's ∇ρ, a closure's derived fields, summation density) the
    /// stored array wins or ties at every size measured, up to [`neighbours::STORE_MAX_BYTES`]
    /// where memory decides.
    pub fn stores_geometry(&self) -> bool {
        if self.indexes_geometry() {
            return true;
        }
        let lanes_2d = D::D == 2 && physics::simd_lanes();
        let bytes = self.geometry_bytes();
        // A closure's chunk view holds the active list (`Particle::neighbours` counts it)
        // whether or not it reads the geometry: stored where not indexed.
        self.store_geometry
            || self.closure.is_some()
            || (self.auto_geometry()
                && bytes <= self.list_limit
                && (!self.one_pass() || lanes_2d || bytes <= neighbours::STORE_LIMIT_BYTES))
    }

    /// The active list's layout, `sph.pair_geometry` resolved: `indices` (indexed without W
    /// and F), `indexed`, `stored` or `computed` (no active list).
    pub fn pair_geometry_layout(&self) -> &'static str {
        match (self.indexes_geometry(), self.stores_geometry()) {
            (true, _) if self.recomputes_kernel() => "indices",
            (true, _) => "indexed",
            (false, true) => "stored",
            (false, false) => "computed",
        }
    }

    /// Whether a step runs one pair pass (plain WCSPH: no derived fields, no summation).
    fn one_pass(&self) -> bool {
        !self.needs.any() && self.pr.density != DensityMode::Summation
    }

    /// Bytes per listed pair of the indexed active list (with or without W and F).
    fn indexed_pair_bytes(&self) -> usize {
        if self.recomputes_kernel() {
            neighbours::BARE_PAIR_BYTES
        } else {
            neighbours::INDEXED_PAIR_BYTES
        }
    }

    /// Whether an indexed active list ([`Sim::indexes_geometry`]) keeps no W and F either,
    /// each pass recomputing them from r: under `sph.pair_geometry = "indices"`, and under
    /// `auto` with the quintic spline, whose W and F the 3D force lanes evaluate in AVX2: the
    /// geometry pass no longer streams W and F to memory, the force loop recomputes them; as
    /// fast within this host's scatter at 0.55× the peak memory (16 B less per listed pair:
    /// docs/results/bench/indices/modes.md).
    pub fn recomputes_kernel(&self) -> bool {
        use crate::case::PairGeometry;
        let setting = self.case.sph.pair_geometry;
        setting == PairGeometry::Indices
            || (self.auto_geometry() && self.kernel.quintic_consts().is_some())
    }

    /// `sph.pair_geometry = "auto"`: the layout is chosen by [`Sim::stores_geometry`],
    /// [`Sim::indexes_geometry`] and [`Sim::recomputes_kernel`].
    fn auto_geometry(&self) -> bool {
        self.case.sph.pair_geometry == crate::case::PairGeometry::Auto
    }

    /// Whether the active list keeps the pairs' indices and kernel values only and each pass
    /// recomputes `x_ij` and `r` ([`neighbours::Indexed`]): under `sph.pair_geometry =
    /// "indexed"`, and under `auto` in 3D with the AVX2 lanes up to
    /// [`neighbours::STORE_MAX_BYTES`], but for one pass (plain WCSPH without a closure):
    /// there the computed geometry, in the lanes over the Verlet list since a6f9273, measured
    /// 0.80×, 0.81× and 0.91× the indices' wall at 32³, 64³ and 100³ at two thirds of the
    /// peak memory (docs/results/bench/plain-layouts: the geometry pass cost more than the
    /// skin the force loop then visits). With two passes it costs a few per cent at most over the stored
    /// list at half its memory (wall ÷ stored, medians: 1.13 and 1.01 at 32³, 1.01 at 48³, 1.00
    /// at 64³, the review's resolution: docs/results/bench/indexed*/modes.md), and is faster
    /// than computed. In 2D under `auto` only for one pass (plain WCSPH) whose stored list
    /// would pass [`neighbours::STORE_LIMIT_BYTES`] (32 MiB, about this host's L3): there the
    /// stored list streams from memory and the indices-only one, its kernel recomputed in the
    /// 2D force lanes, measured 0.84× the stored list's wall at 316² (four rounds in turns; the
    /// force loop 0.47 against 0.61 s by the medians); at 100², in cache, 1.10×, and with the
    /// default scheme's derived pass, which reads a stored list in lanes, 1.58× at 50²
    /// (issue 13's note). Never where the walls read the stored geometry (`store_geometry`);
    /// a closure's pair phase gets each chunk's geometry written as it runs (SDK 0.6). With a
    /// closure the passes cannot compute the geometry (its view needs an active list), so past
    /// `STORE_MAX_BYTES` the indexed list, a tenth of the stored one, is the leanest layout
    /// left, in 2D too (not measured at that size).
    pub fn indexes_geometry(&self) -> bool {
        let closure = self.closure.is_some();
        let fits = self.nb.pairs() * self.indexed_pair_bytes() <= self.list_limit;
        let lanes = physics::simd_lanes() && (fits || closure);
        let lean = closure && self.geometry_bytes() > self.list_limit;
        let auto = self.auto_geometry()
            && !self.closure_pairs_store()
            && match D::D {
                // One pass (plain WCSPH): no geometry pass, computed over the Verlet list.
                3 => lanes && (closure || !self.one_pass()),
                _ => {
                    lanes
                        && (lean
                            || self.one_pass()
                                && self.geometry_bytes() > neighbours::STORE_LIMIT_BYTES)
                }
            };
        (self.case.sph.pair_geometry.is_indexed() || auto) && !self.store_geometry
    }

    /// Under `auto`, whether a closure's pair phase keeps the list stored: while the stored
    /// list fits [`closure_store_bytes`] (half this machine's memory, at least
    /// [`neighbours::STORE_MAX_BYTES`]). Over an indexed list that phase writes each chunk's
    /// geometry as it runs (pair stage by pair stage): in `bench --scaling --closure
    /// delta_les` the 3D steps at 10⁶ made 2.96×10⁵ particle-steps/s with indices (2.0 kB
    /// per particle, `bench/scaling-delta_les-indices.json`) against 4.07×10⁵ stored (9.3 kB,
    /// `bench/scaling-delta_les.json`), in 2D 1.07 against 1.57×10⁶; the closure's pair phase
    /// took 14.5 against 8.2 ns per listed pair in 3D. Beyond the limit memory decides:
    /// indices take 3.0 against 10.4 GB of peak RSS for 3D δ-LES at 10⁶ (`bench/pair-window`).
    fn closure_pairs_store(&self) -> bool {
        self.closure
            .as_ref()
            .is_some_and(|c| c.has_phase(tsph_sdk::phase::PAIR))
            && self.geometry_bytes() <= closure_store_bytes()
    }

    /// Evaluates all rates at the current state (positions, predicted velocity and density).
    pub fn evaluate(&mut self, dt: f64) -> Result<(), String> {
        if self.step == 0 && !self.initialised && self.case.flow.relax > 0 {
            self.relaxed = Some(self.relax_positions());
        }
        let fused = self.neighbours_fusing(true);
        let t0 = Instant::now();
        if self.pr.density == DensityMode::Summation {
            if self.step == 0 && !self.initialised {
                self.equilibrate_masses();
            }
            with_geom!(&self.nb, &self.grid, &self.kernel, &self.pos, |g| {
                physics::summation_density::<D, _>(&self.pr, g, &self.mass, &mut self.rho)
            });
        }
        let pr = &self.pr;
        self.p
            .par_iter_mut()
            .zip(self.rho.par_iter())
            .for_each(|(p, &r)| *p = pr.pressure(r));
        self.update_walls();
        let t1 = Instant::now();
        self.times.density += (t1 - t0).as_secs_f64();
        let mut passes = 1 + (self.pr.density == DensityMode::Summation) as u64;
        if self.needs.any() && !fused {
            with_geom!(&self.nb, &self.grid, &self.kernel, &self.pos, |g| {
                physics::derived::<D, _>(
                    &self.pr,
                    g,
                    &self.vel,
                    &self.rho,
                    &self.mass,
                    self.needs,
                    &mut self.derived,
                )
            });
        }
        if self.needs.any() {
            passes += 1 + self.needs.grad_smoothed_v as u64;
        }
        self.times.derived_fields += t1.elapsed().as_secs_f64();
        (
            self.acc.par_iter_mut(),
            self.drho.par_iter_mut(),
            self.shift.par_iter_mut(),
        )
            .into_par_iter()
            .for_each(|(a, d, s)| (*a, *d, *s) = (D::V::ZERO, 0.0, D::V::ZERO));
        for r in &mut self.rates {
            r.par_iter_mut().for_each(|a| *a = 0.0);
        }
        self.update_wall_distance();
        let info = self.step_info(0, dt);
        self.closure_before_forces(info)?;
        let t2 = Instant::now();
        physics::pair_data(
            &self.vel,
            &self.mass,
            &self.rho,
            &self.p,
            &mut self.pair_data,
        );
        {
            let fin = ForceIn::<D> {
                particles: &self.pair_data,
                nu_t: if self.pr.nu_t_applied {
                    &self.nu_t
                } else {
                    &[]
                },
                grad_rho: &self.derived.grad_rho,
                kind: &self.kind,
                body_force: self.body_force,
                wall_continuity: self.wall_continuity(),
                wall_vel: &self.wall_vel,
            };
            self.force_terms = with_geom!(&self.nb, &self.grid, &self.kernel, &self.pos, |g| {
                physics::forces::<D, _>(
                    &self.pr,
                    g,
                    &fin,
                    &mut self.acc,
                    &mut self.drho,
                    &mut self.shift,
                )
            });
        }
        self.times.forces += t2.elapsed().as_secs_f64();
        passes += self.closure_after_forces(info)?;
        self.settle_walls();
        self.pair_interactions += passes * self.nb.pairs() as u64;
        self.pair_passes = passes;
        Ok(())
    }

    /// The wall neighbours' continuity form when it is not the ghost velocity's (`walls.continuity`;
    /// with free-slip walls the ghost already is the mirror).
    fn wall_continuity(&self) -> Option<(crate::case::WallContinuity, usize)> {
        use crate::case::{Slip, WallContinuity};
        let (w, sel) = (self.layout.walls?, self.case.walls.as_ref()?);
        match (sel.continuity, sel.slip) {
            (WallContinuity::Ghost, _) | (WallContinuity::Mirror, Slip::FreeSlip) => None,
            (mode, _) => Some((mode, w.spec.axis)),
        }
    }

    /// The wall distance and normal of every particle (exact for the plane walls), when needed.
    fn update_wall_distance(&mut self) {
        let Some(w) = self.layout.walls.filter(|_| !self.wall_distance.is_empty()) else {
            return;
        };
        let (ax, lo) = (w.spec.axis, w.offset);
        let hi = lo + self.layout.fluid_box[ax];
        let grid = &self.grid;
        let pos = &self.pos;
        self.wall_distance
            .par_chunks_mut(D::D + 1)
            .enumerate()
            .for_each(|(i, o)| {
                let y = grid.wrap(pos[i]).get(ax);
                let (d, sign) = if y - lo <= hi - y {
                    (y - lo, 1.0)
                } else {
                    (hi - y, -1.0)
                };
                o.iter_mut().for_each(|x| *x = 0.0);
                o[0] = d;
                o[1 + ax] = sign;
            });
    }

    /// Wall particles' pressure, density and ghost velocity from the fluid ([`crate::walls`]).
    fn update_walls(&mut self) {
        let Some(w) = self.layout.walls else {
            return;
        };
        let bc = crate::walls::WallBc::<D> {
            g: self.body_force,
            free_slip: w.slip == crate::case::Slip::FreeSlip,
            axis: w.spec.axis,
        };
        crate::walls::update::<D>(
            &self.pr,
            &bc,
            &self.nb,
            &self.kind,
            &self.wall_index,
            &self.wall_vel,
            &mut self.vel,
            &mut self.rho,
            &mut self.p,
        );
    }

    /// After an evaluation: walls carry their prescribed velocity and no rates (closure
    /// field rates included), so no scheme integrates them, and keep this evaluation's ρ_w.
    fn settle_walls(&mut self) {
        if self.kind.is_empty() {
            return;
        }
        crate::walls::settle::<D>(
            &self.wall_index,
            &self.wall_vel,
            &mut self.vel,
            &mut self.acc,
            &mut self.drho,
            &mut self.shift,
        );
        // The step's closing kick sets ρ = ρ_half + ½dt·0 for walls: with ρ_half the wall
        // density of this evaluation, the stored state (snapshots, checkpoints) carries the
        // walls' current ρ_w and p_w instead of those of step 0. The fluid never reads them
        // before the next evaluation's update.
        for &i in &self.wall_index {
            self.rho_half[i as usize] = self.rho[i as usize];
        }
        let n = self.n();
        for r in &mut self.rates {
            let c = r.len() / n.max(1);
            for &i in &self.wall_index {
                let i = i as usize;
                r[i * c..(i + 1) * c].iter_mut().for_each(|x| *x = 0.0);
            }
        }
    }

    /// The time step the case's scheme allows in the current state ([`crate::scheme`]).
    pub fn compute_dt(&self) -> f64 {
        self.scheme.dt(self)
    }

    /// Takes one step of size `dt` with the case's scheme ([`crate::scheme`]).
    pub fn advance(&mut self, dt: f64) -> Result<(), String> {
        let scheme = self.scheme;
        scheme.step(self, dt)
    }

    /// The force the walls exert on the fluid, `Σ_fluid m_i (a_i − g)` at the last evaluation:
    /// the host's fluid–fluid pair forces are antisymmetric and cancel in the sum, so what is left
    /// is the walls' (and, where a closure adds non-antisymmetric terms, the closure's).
    pub fn wall_force(&self) -> [f64; 3] {
        let mut f = [0.0; 3];
        for i in (0..self.n()).filter(|&i| self.is_fluid(i)) {
            let a = self.acc[i] - self.body_force;
            for (d, x) in f.iter_mut().enumerate().take(D::D) {
                *x += self.mass[i] * a.get(d);
            }
        }
        f
    }

    /// Mass of the fluid.
    pub fn fluid_mass(&self) -> f64 {
        (0..self.n())
            .filter(|&i| self.is_fluid(i))
            .map(|i| self.mass[i])
            .sum()
    }

    /// Fluid particles outside the walls now (0 without walls); `summary.json` reports it.
    pub fn crossed_walls(&self) -> usize {
        self.wall_crossing().map_or(0, |c| c.indices.len())
    }

    /// Neighbours (current list) of the given particles, with the particles themselves.
    pub fn with_neighbours(&self, idx: &[usize]) -> Vec<usize> {
        let mut v: Vec<usize> = idx.to_vec();
        for &i in idx {
            v.extend(
                self.nb.j[self.nb.start[i] as usize..self.nb.start[i + 1] as usize]
                    .iter()
                    .map(|&j| j as usize),
            );
        }
        v.sort_unstable();
        v.dedup();
        v
    }

    /// Volume of the fluid region (the box, for a scene without walls).
    pub fn box_volume(&self) -> f64 {
        self.layout.fluid_box[..D::D].iter().product()
    }
}

/// The largest stored list a closure's pair phase keeps under `auto` (bytes): half this
/// machine's physical memory, at least [`neighbours::STORE_MAX_BYTES`] (that bound where the
/// platform does not say). A speed choice only: every layout gives the same bits.
pub fn closure_store_bytes() -> usize {
    static LIMIT: std::sync::OnceLock<usize> = std::sync::OnceLock::new();
    *LIMIT.get_or_init(|| {
        let half = crate::io::machine_memory().map_or(0, |m| (m / 2) as usize);
        half.max(neighbours::STORE_MAX_BYTES)
    })
}

/// Human name of a phase.
pub fn phase_name(p: u32) -> &'static str {
    match p {
        phase::PRE => "pre",
        phase::PAIR => "pair",
        phase::POST => "post",
        phase::DT => "dt",
        phase::STEP => "step",
        phase::INIT => "init",
        _ => "?",
    }
}

/// `v` in the order `perm` (new index → old), unless empty.
fn reorder<T: Copy + Send + Sync>(v: &mut Vec<T>, perm: &[u32]) {
    if v.is_empty() {
        return;
    }
    *v = perm.par_iter().map(|&k| v[k as usize]).collect();
}

/// `v`, `c` values per particle, in the order `perm`, unless empty.
fn reorder_rows(v: &mut Vec<f64>, perm: &[u32], c: usize) {
    if v.is_empty() {
        return;
    }
    let mut out = vec![0.0; v.len()];
    out.par_chunks_mut(c)
        .zip(perm.par_iter())
        .for_each(|(o, &k)| o.copy_from_slice(&v[k as usize * c..(k as usize + 1) * c]));
    *v = out;
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The first evaluation chooses the pair layout from the list it has just built, not from
    /// the empty one before it: with a list bound no list fits, the 3D default case's geometry
    /// is computed and no stored or indexed list is ever allocated (before the fix the first
    /// step fused ∇ρ into a stored list, which at 10⁷ particles was a 74 GB allocation).
    #[test]
    fn first_step_chooses_the_layout_from_its_own_list() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../cases/tgv3d.toml");
        let sets = ["resolution=12".to_string()];
        let lc = crate::case::load(&path, &sets).unwrap();
        let mut sim = Sim::<tsph_sdk::D3>::new(&lc.case).unwrap();
        sim.list_limit = 1;
        sim.evaluate(0.0).unwrap();
        assert!(sim.nb.pairs() > 0, "no list built");
        assert_eq!(sim.pair_geometry_layout(), "computed");
        let nb = &sim.nb;
        let held = [nb.geom.capacity(), nb.aj.capacity(), nb.ashift.capacity()];
        assert_eq!(
            held, [0; 3],
            "active-list arrays allocated (geom, aj, ashift)"
        );
    }
}
