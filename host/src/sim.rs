//! The simulation state (struct-of-arrays particle storage with persistent ids), the shared
//! right-hand side (`evaluate`: neighbours, density, EOS, derived fields, closure phases, the
//! fused pair loop), the time-step limits and the closure calls. How a step is taken from one
//! right-hand side to the next is the scheme's (`crate::scheme`; today kick–drift–kick).

use crate::case::Case;
use crate::closures::{ChunkBufs, Instance, PhaseIn};
use crate::flow;
use crate::io::checkpoint::Array;
use crate::kernel::Kernel;
use crate::neighbours::{self, Grid, Neighbours, CHUNK};
use crate::physics::{self, Derived, DerivedNeeds, ForceIn, Params};
use abi_stable::std_types::RSlice;
use rand::{Rng, SeedableRng};
use rayon::prelude::*;
use std::time::Instant;
use tsph_sdk::abi::StepInfo;
use tsph_sdk::{phase, DensityMode, Dim, Gradient, Matrix, Scene, Vector};

/// What the blow-up checks found.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Instability {
    /// Which check failed.
    pub check: String,
    /// The first field affected.
    pub field: String,
    /// Ids of the first particles affected.
    pub particles: Vec<u64>,
    /// Their current indices.
    #[serde(skip)]
    pub indices: Vec<usize>,
    /// One line for the user.
    pub detail: String,
}

/// Wall time per phase (s).
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct PhaseTimes {
    /// Sorting particles by cell (included in `neighbours`).
    pub sort: f64,
    /// Sorting and neighbour lists.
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
    /// The closure's init phase has run (it runs once, before the first evaluation of a run
    /// that starts at step 0; a restart never runs it).
    pub initialised: bool,
    /// The time-integration scheme (`Sim::advance` delegates to it).
    pub scheme: &'static dyn crate::scheme::Scheme<D>,
    /// Output buffers of the closure's step phase (acc = Δv, drho, shift), kept between steps.
    step_scratch: (Vec<D::V>, Vec<f64>, Vec<D::V>),
    /// Where the particles are: lattice, fluid region, box, walls.
    pub layout: flow::Layout,
    /// Particle kinds (`walls::FLUID`, `walls::WALL`); empty when the scene has no walls.
    pub kind: Vec<u8>,
    /// Prescribed velocity of each particle (wall particles; empty without walls).
    pub wall_vel: Vec<D::V>,
    /// Indices of the wall particles in the current order (derived from `kind`, refreshed
    /// after each reordering), so the per-evaluation wall passes scan only the walls.
    wall_index: Vec<u32>,
    /// Body force (acceleration) on the fluid.
    pub body_force: D::V,
    /// Distance to the nearest wall and the unit normal into the fluid, `1 + dim` per
    /// particle (negative inside a wall); filled only when the closure declares it.
    pub wall_distance: Vec<f64>,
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
            initialised: false,
            scheme: crate::scheme::of::<D>(case),
            step_scratch: Default::default(),
            body_force: D::V::from_slice_(&flow::of(case).body_force(case)),
            layout: lay,
            wall_index: crate::walls::index(&kind),
            kind,
            wall_vel,
            wall_distance: Vec::new(),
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
        physics::summation_density::<D>(&self.pr, &self.nb, &vec![1.0; n], &mut sums);
        for ((m, r), s) in self.mass.iter_mut().zip(&target).zip(&sums) {
            *m = r / s;
        }
        let mut rho = vec![0.0; n];
        for _ in 0..50 {
            physics::summation_density::<D>(&self.pr, &self.nb, &self.mass, &mut rho);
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

    fn permute_all(&mut self, perm: &[u32]) {
        fn p<T: Copy + Send + Sync>(v: &mut Vec<T>, perm: &[u32]) {
            if v.is_empty() {
                return;
            }
            *v = perm.par_iter().map(|&k| v[k as usize]).collect();
        }
        fn pc(v: &mut Vec<f64>, perm: &[u32], c: usize) {
            if v.is_empty() {
                return;
            }
            let mut out = vec![0.0; v.len()];
            out.par_chunks_mut(c)
                .zip(perm.par_iter())
                .for_each(|(o, &k)| o.copy_from_slice(&v[k as usize * c..(k as usize + 1) * c]));
            *v = out;
        }
        p(&mut self.id, perm);
        p(&mut self.pos, perm);
        p(&mut self.vel, perm);
        p(&mut self.vel_half, perm);
        p(&mut self.rho, perm);
        p(&mut self.rho_half, perm);
        p(&mut self.mass, perm);
        p(&mut self.acc, perm);
        p(&mut self.shift, perm);
        p(&mut self.nu_t, perm);
        p(&mut self.kind, perm);
        p(&mut self.wall_vel, perm);
        let n = self.pos.len();
        for k in 0..self.fields.len() {
            let c = self.fields[k].len() / n.max(1);
            pc(&mut self.fields[k], perm, c);
            pc(&mut self.fields_half[k], perm, c);
        }
    }

    /// Keeps the neighbour list valid: when some particle has moved more than half the Verlet skin
    /// since the last build, wraps positions into the box, sorts by cell and rebuilds the list
    /// (radius support + skin); then recomputes every pair's geometry at the current positions.
    pub fn neighbours(&mut self) {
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
            self.times.sort += t0.elapsed().as_secs_f64();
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
        }
        neighbours::update_geometry::<D>(&self.grid, &self.kernel, &self.pos, &mut self.nb);
        self.times.neighbours += t0.elapsed().as_secs_f64();
    }

    /// Evaluates all rates at the current state (positions, predicted velocity and density).
    pub fn evaluate(&mut self, dt: f64) -> Result<(), String> {
        self.neighbours();
        let t0 = Instant::now();
        if self.pr.density == DensityMode::Summation {
            if self.step == 0 && !self.initialised {
                self.equilibrate_masses();
            }
            physics::summation_density::<D>(&self.pr, &self.nb, &self.mass, &mut self.rho);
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
        if self.needs.grad_v || self.needs.grad_rho || self.needs.smoothed_v {
            physics::derived::<D>(
                &self.pr,
                &self.nb,
                &self.vel,
                &self.rho,
                &self.mass,
                self.needs,
                &mut self.derived,
            );
            passes += 1 + self.needs.grad_smoothed_v as u64;
        }
        self.times.derived_fields += t1.elapsed().as_secs_f64();
        self.acc.par_iter_mut().for_each(|a| *a = D::V::ZERO);
        self.drho.par_iter_mut().for_each(|a| *a = 0.0);
        self.shift.par_iter_mut().for_each(|a| *a = D::V::ZERO);
        for r in &mut self.rates {
            r.par_iter_mut().for_each(|a| *a = 0.0);
        }
        self.update_wall_distance();
        let info = self.step_info(0, dt);
        self.closure_before_forces(info)?;
        let t2 = Instant::now();
        {
            let fin = ForceIn::<D> {
                vel: &self.vel,
                rho: &self.rho,
                p: &self.p,
                mass: &self.mass,
                nu_t: if self.pr.nu_t_applied {
                    &self.nu_t
                } else {
                    &[]
                },
                grad_rho: &self.derived.grad_rho,
                kind: &self.kind,
                body_force: self.body_force,
            };
            physics::forces::<D>(
                &self.pr,
                &self.nb,
                &fin,
                &mut self.acc,
                &mut self.drho,
                &mut self.shift,
            );
        }
        self.times.forces += t2.elapsed().as_secs_f64();
        passes += self.closure_after_forces(info)?;
        self.settle_walls();
        self.pair_interactions += passes * self.nb.pairs() as u64;
        self.pair_passes = passes;
        Ok(())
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
    /// field rates included), so no scheme integrates them.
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
        let n = self.n();
        for r in &mut self.rates {
            let c = r.len() / n.max(1);
            for &i in &self.wall_index {
                let i = i as usize;
                r[i * c..(i + 1) * c].iter_mut().for_each(|x| *x = 0.0);
            }
        }
    }

    /// The closure's init phase (first evaluation only) and its `pre` phase.
    fn closure_before_forces(&mut self, info: StepInfo) -> Result<(), String> {
        if self.step == 0
            && !self.initialised
            && self
                .closure
                .as_ref()
                .is_some_and(|c| c.has_phase(phase::INIT))
        {
            self.closure_phase(StepInfo {
                phase: phase::INIT,
                ..info
            })?;
        }
        self.initialised = true;
        if self
            .closure
            .as_ref()
            .is_some_and(|c| c.has_phase(phase::PRE))
        {
            let t = Instant::now();
            self.closure_phase(StepInfo {
                phase: phase::PRE,
                ..info
            })?;
            self.times.closure_pre += t.elapsed().as_secs_f64();
        }
        Ok(())
    }

    /// The closure's pair stages, `post` and time-step bound; returns the pair passes run.
    fn closure_after_forces(&mut self, info: StepInfo) -> Result<u64, String> {
        let mut passes = 0;
        if self
            .closure
            .as_ref()
            .is_some_and(|c| c.has_phase(phase::PAIR))
        {
            let t = Instant::now();
            let stages = self.closure.as_ref().map_or(1, |c| c.spec.pair_stages);
            for stage in 0..stages {
                self.closure_phase(StepInfo {
                    phase: phase::PAIR,
                    stage,
                    ..info
                })?;
                passes += 1;
            }
            self.times.closure_pair += t.elapsed().as_secs_f64();
        }
        let t3 = Instant::now();
        if self
            .closure
            .as_ref()
            .is_some_and(|c| c.has_phase(phase::POST))
        {
            self.closure_phase(StepInfo {
                phase: phase::POST,
                ..info
            })?;
        }
        self.closure_dt = f64::INFINITY;
        if self
            .closure
            .as_ref()
            .is_some_and(|c| c.has_phase(phase::DT))
        {
            self.closure_dt = self.closure_phase(StepInfo {
                phase: phase::DT,
                ..info
            })?;
        }
        self.times.closure_post += t3.elapsed().as_secs_f64();
        Ok(passes)
    }

    /// Runs one closure phase over all chunks on the host's pool. Returns the min dt bound.
    fn closure_phase(&mut self, info: StepInfo) -> Result<f64, String> {
        let Some(inst) = self.closure.take() else {
            return Ok(f64::INFINITY);
        };
        let r = self.closure_phase_with(&inst, info);
        self.closure = Some(inst);
        r.map_err(|e| {
            format!(
                "closure `{}` failed in phase {} at step {}: {e}",
                self.closure.as_ref().unwrap().info.name,
                phase_name(info.phase),
                self.step
            )
        })
    }

    fn closure_phase_with(&mut self, inst: &Instance, info: StepInfo) -> Result<f64, String> {
        let n = self.n();
        // Recomputed from the current fields before every phase: a function of the state, so
        // restarts stay exact.
        let reductions = inst.reductions(&self.fields);
        let dim = D::D;
        let nc = inst.ncomp(dim);
        let host_acc: Vec<D::V> = if info.phase == phase::POST || info.phase == phase::DT {
            self.acc.clone()
        } else {
            Vec::new()
        };
        // Outputs of computed fields start from their current value and replace it after the
        // phase; integrated fields accumulate into their rates.
        // In the step and init phases every field's value is offered and replaced.
        let values = info.phase == phase::STEP || info.phase == phase::INIT;
        let mut computed_out: Vec<Option<Vec<f64>>> = (0..nc.len())
            .map(|k| {
                if inst.integrated(k) && !values {
                    None
                } else {
                    Some(self.fields[k].clone())
                }
            })
            .collect();
        let mut nu_t_out = self.nu_t.clone();
        let dt_min;
        {
            let inp = PhaseIn {
                info,
                id: &self.id,
                pos: bytemuck::cast_slice(&self.pos),
                vel: bytemuck::cast_slice(&self.vel),
                rho: &self.rho,
                p: &self.p,
                mass: &self.mass,
                nu_t: &self.nu_t,
                acc: bytemuck::cast_slice(&host_acc),
                nbr_start: &self.nb.start,
                nbr_j: &self.nb.j,
                nbr_geom: &self.nb.geom,
                grad_v: bytemuck::cast_slice(&self.derived.grad_v),
                smoothed_v: bytemuck::cast_slice(&self.derived.smoothed_v),
                grad_smoothed_v: bytemuck::cast_slice(&self.derived.grad_smoothed_v),
                grad_rho: bytemuck::cast_slice(&self.derived.grad_rho),
                fields: self.fields.iter().map(|f| f.as_slice()).collect(),
                reductions: &reductions,
                kind: &self.kind,
                wall: &self.wall_distance,
            };
            let fields_in: Vec<RSlice<'_, f64>> =
                inp.fields.iter().map(|f| RSlice::from_slice(f)).collect();
            let nchunks = n.div_ceil(CHUNK);
            let mut acc_it =
                bytemuck::cast_slice_mut::<D::V, f64>(&mut self.acc).chunks_mut(CHUNK * dim);
            let mut drho_it = self.drho.chunks_mut(CHUNK);
            let mut shift_it =
                bytemuck::cast_slice_mut::<D::V, f64>(&mut self.shift).chunks_mut(CHUNK * dim);
            let mut nut_it = nu_t_out.chunks_mut(CHUNK);
            let mut field_its: Vec<_> = computed_out
                .iter_mut()
                .zip(self.rates.iter_mut())
                .zip(&nc)
                .map(|((co, rate), &c)| match co {
                    Some(v) => v.chunks_mut(CHUNK * c),
                    None => rate.chunks_mut(CHUNK * c),
                })
                .collect();
            let mut work = Vec::with_capacity(nchunks);
            for c in 0..nchunks {
                work.push(ChunkBufs {
                    start: c * CHUNK,
                    acc: acc_it.next().unwrap(),
                    drho: drho_it.next().unwrap(),
                    shift: shift_it.next().unwrap(),
                    nu_t: nut_it.next().unwrap_or(&mut []),
                    fields: field_its
                        .iter_mut()
                        .map(|it| it.next().unwrap_or(&mut []))
                        .collect(),
                });
            }
            let results: Vec<Result<f64, String>> = work
                .into_par_iter()
                .map(|b| inst.call(&inp, &fields_in, b))
                .collect();
            let mut m = f64::INFINITY;
            for r in results {
                m = m.min(r?);
            }
            dt_min = m;
        }
        for (k, co) in computed_out.into_iter().enumerate() {
            if let Some(v) = co {
                self.fields[k] = v;
            }
        }
        self.nu_t = nu_t_out;
        Ok(dt_min)
    }

    /// The time step from the acoustic, viscous, force and closure limits (PHYSICS §1.7).
    pub fn compute_dt(&self) -> f64 {
        let c = &self.case.time;
        let h = self.pr.h;
        let (vmax2, amax2) = self
            .vel
            .par_iter()
            .zip(self.acc.par_iter())
            .map(|(v, a)| (v.norm2(), a.norm2()))
            .reduce(|| (0.0, 0.0), |a, b| (a.0.max(b.0), a.1.max(b.1)));
        let nut_max = self.nu_t.par_iter().cloned().reduce(|| 0.0, f64::max);
        let mut dt = c.cfl * h / (self.pr.c0 + vmax2.sqrt());
        let nu_max = self.pr.nu + nut_max;
        if nu_max > 0.0 {
            dt = dt.min(c.viscous * h * h / nu_max);
        }
        if amax2 > 0.0 {
            dt = dt.min(c.force * (h / amax2.sqrt()).sqrt());
        }
        if c.dt_max > 0.0 {
            dt = dt.min(c.dt_max);
        }
        dt.min(self.closure_dt)
    }

    /// Takes one step of size `dt` with the case's scheme ([`crate::scheme`]).
    pub fn advance(&mut self, dt: f64) -> Result<(), String> {
        let scheme = self.scheme;
        scheme.step(self, dt)
    }

    /// The post-integration hook (`phase::STEP`): the closure's velocity increments are added
    /// once and its fields' values replaced. The host's acceleration, density rate and shift
    /// of the last evaluation are kept aside (the next step's first kick needs them).
    pub fn closure_step(&mut self, dt: f64) -> Result<(), String> {
        if !self
            .closure
            .as_ref()
            .is_some_and(|c| c.has_phase(phase::STEP))
        {
            return Ok(());
        }
        let t = Instant::now();
        // The step phase writes into scratch buffers swapped in for acc, drho and shift
        // (allocated once, zeroed each step), so the last evaluation's rates stay intact.
        let n = self.n();
        let (acc_s, drho_s, shift_s) = &mut self.step_scratch;
        if acc_s.len() != n {
            *acc_s = vec![D::V::ZERO; n];
            *drho_s = vec![0.0; n];
            *shift_s = vec![D::V::ZERO; n];
        }
        acc_s.par_iter_mut().for_each(|a| *a = D::V::ZERO);
        drho_s.par_iter_mut().for_each(|a| *a = 0.0);
        shift_s.par_iter_mut().for_each(|a| *a = D::V::ZERO);
        self.swap_step_scratch();
        let r = self.closure_phase(self.step_info(phase::STEP, dt));
        self.swap_step_scratch();
        r?;
        for &i in &self.wall_index {
            self.step_scratch.0[i as usize] = D::V::ZERO;
        }
        self.vel
            .par_iter_mut()
            .zip(self.step_scratch.0.par_iter())
            .for_each(|(v, d)| *v += *d);
        self.times.closure_post += t.elapsed().as_secs_f64();
        Ok(())
    }

    fn swap_step_scratch(&mut self) {
        std::mem::swap(&mut self.acc, &mut self.step_scratch.0);
        std::mem::swap(&mut self.drho, &mut self.step_scratch.1);
        std::mem::swap(&mut self.shift, &mut self.step_scratch.2);
    }

    /// The step values a closure phase sees.
    fn step_info(&self, phase: u32, dt: f64) -> StepInfo {
        StepInfo {
            phase,
            dim: D::D as u32,
            step: self.step,
            t: self.t,
            dt,
            seed: self.case.seed,
            n: self.n() as u64,
            stage: 0,
        }
    }

    /// The first particles with a non-finite or out-of-range value (up to 8, in index order),
    /// and what is wrong with the first. Checks: non-finite position, velocity, acceleration,
    /// density or closure field; density ratio outside (0, 10]; a step longer than a cell.
    pub fn check_state(&self) -> Option<Instability> {
        let cell = self.grid.cell_size[..D::D]
            .iter()
            .cloned()
            .fold(f64::INFINITY, f64::min);
        let fields = &self.fields;
        let bad_fields = |i: usize| -> Option<usize> {
            fields.iter().position(|f| {
                let c = f.len() / self.n().max(1);
                f[i * c..(i + 1) * c].iter().any(|x| !x.is_finite())
            })
        };
        let is_bad = |i: usize| {
            !(self.vel[i].finite()
                && self.acc[i].finite()
                && self.rho[i].is_finite()
                && self.pos[i].finite())
                || !(self.rho[i] > 0.0)
                || self.rho[i] / self.pr.rho0 > 10.0
                || (!self.nu_t.is_empty() && !self.nu_t[i].is_finite())
                || bad_fields(i).is_some()
        };
        let first = (0..self.n()).into_par_iter().find_first(|&i| is_bad(i));
        if first.is_none() {
            if let Some(c) = self.wall_crossing() {
                return Some(c);
            }
        }
        let Some(bad) = first else {
            if self.max_step_disp > cell {
                return Some(Instability {
                    check: "particle moved more than a cell in one step".into(),
                    field: "position".into(),
                    particles: Vec::new(),
                    indices: Vec::new(),
                    detail: format!(
                        "a particle moved {:.3e} in one step (cell {:.3e})",
                        self.max_step_disp, cell
                    ),
                });
            }
            return None;
        };
        let (check, field) = if !self.pos[bad].finite() {
            ("non-finite value", "position".to_string())
        } else if !self.vel[bad].finite() {
            ("non-finite value", "velocity".to_string())
        } else if !self.acc[bad].finite() {
            ("non-finite value", "acceleration".to_string())
        } else if !self.rho[bad].is_finite() {
            ("non-finite value", "density".to_string())
        } else if !self.nu_t.is_empty() && !self.nu_t[bad].is_finite() {
            ("non-finite value", "nu_t".to_string())
        } else if let Some(k) = bad_fields(bad) {
            (
                "non-finite value",
                self.closure
                    .as_ref()
                    .map(|c| c.spec.fields[k].name.clone())
                    .unwrap_or_default(),
            )
        } else {
            ("density ratio out of range (0, 10]", "density".to_string())
        };
        let indices: Vec<usize> = (bad..self.n()).filter(|&i| is_bad(i)).take(8).collect();
        Some(Instability {
            check: check.into(),
            field: field.clone(),
            particles: indices.iter().map(|&i| self.id[i]).collect(),
            detail: format!(
                "{check}: {field} at particle id {} (x = {:?}, rho = {:e})",
                self.id[bad], self.pos[bad], self.rho[bad]
            ),
            indices,
        })
    }

    /// Fluid particles outside the fluid region along the wall axis (they went through a wall).
    fn wall_crossing(&self) -> Option<Instability> {
        let w = self.layout.walls?;
        let (ax, lo) = (w.spec.axis, w.offset);
        let hi = lo + self.layout.fluid_box[ax];
        let outside = |i: usize| {
            let y = self.grid.wrap(self.pos[i]).get(ax);
            self.is_fluid(i) && !(lo..=hi).contains(&y)
        };
        // Every step: a parallel search for the first, then the next few in order.
        let first = (0..self.n()).into_par_iter().find_first(|&i| outside(i))?;
        let out: Vec<usize> = (first..self.n()).filter(|&i| outside(i)).take(8).collect();
        Some(Instability {
            check: "fluid particle crossed a wall".into(),
            field: "position".into(),
            particles: out.iter().map(|&i| self.id[i]).collect(),
            detail: format!(
                "fluid particle id {} is outside the walls (x = {:?}, fluid region {lo:.4e}..{hi:.4e} along axis {ax})",
                self.id[first], self.pos[first]
            ),
            indices: out,
        })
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

    /// The state arrays a checkpoint holds (everything a step reads that the step does not
    /// recompute first).
    pub fn save_arrays(&self) -> Vec<(String, Array)> {
        let f = |v: &[D::V]| Array::F64(bytemuck::cast_slice(v).to_vec());
        let mut a = vec![
            ("id".to_string(), Array::U64(self.id.clone())),
            ("pos".to_string(), f(&self.pos)),
            ("vel".to_string(), f(&self.vel)),
            ("rho".to_string(), Array::F64(self.rho.clone())),
            ("mass".to_string(), Array::F64(self.mass.clone())),
            ("acc".to_string(), f(&self.acc)),
            ("drho".to_string(), Array::F64(self.drho.clone())),
            ("shift".to_string(), f(&self.shift)),
            ("nu_t".to_string(), Array::F64(self.nu_t.clone())),
            ("pos_ref".to_string(), f(&self.pos_ref)),
        ];
        if !self.kind.is_empty() {
            a.push((
                "kind".to_string(),
                Array::U64(self.kind.iter().map(|&k| k as u64).collect()),
            ));
            a.push(("wall_vel".to_string(), f(&self.wall_vel)));
        }
        for k in 0..self.fields.len() {
            a.push((format!("field{k}"), Array::F64(self.fields[k].clone())));
            a.push((format!("rate{k}"), Array::F64(self.rates[k].clone())));
        }
        a
    }

    /// Restores the arrays of [`Sim::save_arrays`] (lengths checked) and rebuilds the neighbour
    /// list exactly as it was: from the reference positions of its last build, which are already
    /// sorted by cell.
    pub fn load_arrays(&mut self, arrays: &[(String, Array)]) -> Result<(), String> {
        let n = self.n();
        let get = |name: &str| {
            arrays
                .iter()
                .find(|a| a.0 == name)
                .map(|a| &a.1)
                .ok_or(format!("checkpoint lacks array `{name}`"))
        };
        let fl = |name: &str, want: usize| -> Result<Vec<f64>, String> {
            match get(name)? {
                Array::F64(v) if v.len() == want => Ok(v.clone()),
                Array::F64(v) => Err(format!(
                    "checkpoint array `{name}` has {} values, this case needs {want}",
                    v.len()
                )),
                _ => Err(format!("checkpoint array `{name}` has the wrong type")),
            }
        };
        let vecs = |name: &str| -> Result<Vec<D::V>, String> {
            Ok(fl(name, n * D::D)?
                .chunks(D::D)
                .map(D::V::from_slice_)
                .collect())
        };
        self.id = match get("id")? {
            Array::U64(v) if v.len() == n => v.clone(),
            _ => return Err(format!("checkpoint array `id` does not hold {n} ids")),
        };
        self.pos = vecs("pos")?;
        self.vel = vecs("vel")?;
        self.rho = fl("rho", n)?;
        self.mass = fl("mass", n)?;
        self.acc = vecs("acc")?;
        self.drho = fl("drho", n)?;
        self.shift = vecs("shift")?;
        self.nu_t = fl("nu_t", self.nu_t.len())?;
        self.pos_ref = vecs("pos_ref")?;
        if !self.kind.is_empty() {
            self.kind = match get("kind")? {
                Array::U64(v) if v.len() == n && v.iter().all(|&k| k <= 1) => {
                    v.iter().map(|&k| k as u8).collect()
                }
                _ => {
                    return Err(format!(
                        "checkpoint array `kind` does not hold {n} particle kinds"
                    ))
                }
            };
            self.wall_vel = vecs("wall_vel")?;
            self.wall_index = crate::walls::index(&self.kind);
        }
        for k in 0..self.fields.len() {
            self.fields[k] = fl(&format!("field{k}"), self.fields[k].len())?;
            self.rates[k] = fl(&format!("rate{k}"), self.rates[k].len())?;
        }
        self.fields_half = self.fields.clone();
        self.vel_half = self.vel.clone();
        self.rho_half = self.rho.clone();
        let pr = &self.pr;
        self.p = self.rho.iter().map(|&r| pr.pressure(r)).collect();
        let (perm, cell_start) = neighbours::sort_by_cell::<D>(&self.grid, &self.pos_ref);
        if perm.iter().enumerate().any(|(i, &p)| p as usize != i) {
            return Err(
                "checkpoint's reference positions are not in cell order (corrupted state)".into(),
            );
        }
        neighbours::build::<D>(
            &self.grid,
            &self.stencil,
            self.kernel.support + self.skin,
            &self.pos_ref,
            cell_start,
            &mut self.nb,
        );
        neighbours::update_geometry::<D>(&self.grid, &self.kernel, &self.pos, &mut self.nb);
        Ok(())
    }

    /// The closure's energy `Σ m e` over fluid particles (`Spec::energy_field`; 0 without one)
    /// and its monitored reductions of the current field values (`Spec::monitors`).
    pub fn closure_energy_and_monitors(&self) -> (f64, Vec<f64>) {
        let Some(inst) = &self.closure else {
            return (0.0, Vec::new());
        };
        let e = inst.spec.energy_field.map_or(0.0, |k| {
            (0..self.n())
                .filter(|&i| self.is_fluid(i))
                .map(|i| self.mass[i] * self.fields[k][i])
                .sum()
        });
        let red = inst.reductions(&self.fields);
        let mon = inst
            .spec
            .monitors
            .iter()
            .map(|m| red[m.reduction])
            .collect();
        (e, mon)
    }

    /// Enstrophy `(1/|Ω|) Σ V ½|ω|²` and model dissipation `(1/|Ω|) Σ V 2 ν_t S:S` (NaN without
    /// an eddy viscosity), from a plain velocity gradient of the current velocities.
    pub fn enstrophy_and_model_dissipation(&self) -> (f64, f64) {
        let mut d = Derived::<D>::default();
        let need = DerivedNeeds {
            grad_v: true,
            ..Default::default()
        };
        physics::derived::<D>(
            &self.pr, &self.nb, &self.vel, &self.rho, &self.mass, need, &mut d,
        );
        let (mut z, mut em) = (0.0, 0.0);
        for i in (0..self.n()).filter(|&i| self.is_fluid(i)) {
            let g = d.grad_v[i];
            let vol = self.mass[i] / self.rho[i];
            // |ω|² = 2 R:R with R the antisymmetric part.
            let r = (g - g.tr()) * 0.5;
            z += vol * r.ddot(&r);
            if !self.nu_t.is_empty() {
                let s = g.sym();
                em += vol * 2.0 * self.nu_t[i] * s.ddot(&s);
            }
        }
        let v = self.box_volume();
        (
            z / v,
            if self.nu_t.is_empty() {
                f64::NAN
            } else {
                em / v
            },
        )
    }

    /// Volume of the fluid region (the box, for a scene without walls).
    pub fn box_volume(&self) -> f64 {
        self.layout.fluid_box[..D::D].iter().product()
    }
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
