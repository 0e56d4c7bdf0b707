//! Particle relaxation before a run (`flow.relax`, issue 14): the perturbed lattice is moved to
//! a uniform particle distribution before the flow is sampled on it, as SPHinXsys and PySPH
//! pre-relax their particles (Negi & Ramachandran 2021 "packing"; Zhu et al. 2021).
//!
//! Each sweep moves every particle down the gradient of the kernel overlap,
//!
//! ```text
//! δx_i = −β h² Σ_j V0 ∇_i W_ij,   V0 = Δx^d,   |δx_i| ≤ Δx/4,
//! ```
//!
//! the displacement of Lind et al. 2012's shifting without a velocity scale, iterated until the
//! largest move is below [`TOLERANCE`]·Δx or `flow.relax` sweeps are done. `Σ_j V0 ∇W_ij` is the
//! gradient of the particle number density that a transport-velocity scheme (msph's background
//! pressure, Adami et al. 2013) and δ-SPH's shifting drive to zero during the run: relaxed
//! first, the run does not spend its first time units rearranging the particles. The flow's
//! velocity and pressure are then sampled at the relaxed positions (and, with summation
//! density, the masses solved on them by `equilibrate_masses`). Periodic boxes only: the walls
//! would need their own treatment, and validation refuses the combination.

use super::Sim;
use crate::flow;
use crate::neighbours::PairGeom;
use crate::with_geom;
use rayon::prelude::*;
use tsph_sdk::{DensityMode, Dim, Vector};

/// The largest move of a sweep (in Δx) below which relaxation stops.
pub const TOLERANCE: f64 = 1e-4;

/// β of the sweep. Measured on the quintic kernel with h = Δx (2D 50², from a 0.1 Δx
/// perturbation): 0.1 and 0.25 converge slowly, 0.5 fastest, 1.0 stalls at a residual of
/// 3×10⁻⁴ (the shortest modes overshoot), 2.0 does not converge.
const BETA: f64 = 0.5;

/// What a relaxation did, for the run log and summary.
#[derive(Clone, Copy, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct RelaxReport {
    /// Sweeps run.
    pub sweeps: u64,
    /// The largest move of the last sweep, in Δx.
    pub last_move: f64,
    /// max_i |Σ_j V0 ∇W_ij| h before and after (0 on a perfect lattice).
    pub residual_before: f64,
    pub residual_after: f64,
    /// Wall time of the relaxation and the resampling (absent from early files: 0).
    #[serde(default)]
    pub seconds: f64,
}

impl<D: Dim> Sim<D> {
    /// Relaxes the particles (`flow.relax` sweeps at most) and samples the flow on them.
    pub(crate) fn relax_positions(&mut self) -> RelaxReport {
        let sweeps = self.case.flow.relax;
        let mut rep = RelaxReport::default();
        if sweeps == 0 {
            return rep;
        }
        let t0 = std::time::Instant::now();
        let (dx, h) = (self.layout.dx, self.pr.h);
        let v0 = dx.powi(D::D as i32);
        let step = -BETA * h * h;
        let cap = 0.25 * dx;
        for s in 0..sweeps {
            self.neighbours_fusing(false);
            let grad = self.number_density_gradient(v0);
            let res = max_norm::<D>(&grad) * h;
            if s == 0 {
                rep.residual_before = res;
            }
            let mut worst: f64 = 0.0;
            for (x, g) in self.pos.iter_mut().zip(&grad) {
                let mut d = *g * step;
                let n = d.norm2().sqrt();
                if n > cap {
                    d = d * (cap / n);
                }
                worst = worst.max(d.norm2().sqrt());
                *x = *x + d;
            }
            rep.sweeps = s + 1;
            rep.last_move = worst / dx;
            if rep.last_move < TOLERANCE {
                break;
            }
        }
        self.neighbours_fusing(false);
        rep.residual_after = max_norm::<D>(&self.number_density_gradient(v0)) * h;
        self.sample_flow();
        rep.seconds = t0.elapsed().as_secs_f64();
        rep
    }

    /// `Σ_j V0 ∇_i W_ij` for every particle.
    fn number_density_gradient(&self, v0: f64) -> Vec<D::V> {
        with_geom!(&self.nb, &self.grid, &self.kernel, &self.pos, |g| {
            (0..self.n())
                .into_par_iter()
                .map(|i| {
                    let mut s = D::V::ZERO;
                    for k in PairGeom::<D>::range(g, i) {
                        let (_, x, _, _, f) = PairGeom::<D>::pair(g, i, k);
                        s = s + x * f;
                    }
                    s * v0
                })
                .collect()
        })
    }

    /// The flow's velocity and density (from its pressure through the inverted EOS) at the
    /// current positions; with continuity density the masses follow (`m = ρ Δx^d`).
    fn sample_flow(&mut self) {
        let the_flow = flow::of(&self.case);
        let vol = self.layout.dx.powi(D::D as i32);
        let continuity = self.pr.density == DensityMode::Continuity;
        for i in 0..self.n() {
            let x = self.grid.wrap(self.pos[i]);
            let mut x3 = [0.0; 3];
            for (d, c) in x3.iter_mut().enumerate().take(D::D) {
                *c = x.get(d);
            }
            let (v3, p) = the_flow.initial(&self.case, x3);
            self.vel[i] = D::V::from_slice_(&v3);
            self.rho[i] = self.pr.density(p + self.pr.pb);
            if continuity {
                self.mass[i] = self.rho[i] * vol;
            }
        }
        self.vel_half.clone_from(&self.vel);
        self.rho_half.clone_from(&self.rho);
    }
}

fn max_norm<D: Dim>(v: &[D::V]) -> f64 {
    v.iter().map(|g| g.norm2()).fold(0.0, f64::max).sqrt()
}
