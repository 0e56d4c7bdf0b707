//! Solid walls: the generalised wall boundary condition of Adami, Hu & Adams (2012) JCP
//! 231:7057 (PHYSICS.md §1.6, PHYSICS-NEXT.md §4). Wall particles are dummy particles owned by
//! the host beside the fluid ones (same arrays, `kind` tells them apart), listed as neighbours
//! like any particle, never integrated: each evaluation gives them, from their fluid neighbours
//! f only (eqs. 22, 23, 27, 28),
//!
//! ```text
//! p_w = [Σ_f p_f W_wf + (g − a_w)·Σ_f ρ_f r_wf W_wf] / Σ_f W_wf,   r_wf = r_w − r_f
//! ρ_w = EOS⁻¹(p_w)
//! ũ_w = Σ_f u_f W_wf / Σ_f W_wf,   u_w = 2 v_w − ũ_w          (no-slip)
//!                                   u_w = ũ_w − 2 n (n·(ũ_w − v_w))   (free-slip: normal part mirrored)
//! ```
//!
//! and the pair terms of the fluid read u_w (the ghost velocity) in every term — viscosity,
//! artificial viscosity, continuity (PySPH's `ContinuitySolid` choice; Adami's paper uses v_w
//! there) and the velocity gradient, which then sees a linear extension of u across the wall.
//! δ-SPH density diffusion acts between fluid particles only (a wall's density is a pressure
//! image, not a field to diffuse). After the evaluation the walls' velocity is their prescribed
//! one again and their rates are zero, so any scheme moves them rigidly with v_w.
//! A wall with no fluid neighbour keeps p = p(ρ0), ρ0 and u_w = v_w.

use crate::neighbours::{Neighbours, PairGeom};
use crate::physics::Params;
use rayon::prelude::*;
use tsph_sdk::{Dim, Vector};

/// Particle kinds (`Sim::kind`; empty when the scene has no walls).
pub const FLUID: u8 = 0;
/// A wall particle.
pub const WALL: u8 = 1;

/// What the wall pass needs besides the state.
pub struct WallBc<D: Dim> {
    /// Body force (acceleration) g; walls move at constant velocity, so a_w = 0.
    pub g: D::V,
    /// Free-slip instead of no-slip.
    pub free_slip: bool,
    /// The wall-normal direction.
    pub axis: usize,
}

/// The indices of the wall particles (kept by `Sim` between list builds).
pub fn index(kind: &[u8]) -> Vec<u32> {
    (0..kind.len())
        .filter(|&i| kind[i] == WALL)
        .map(|i| i as u32)
        .collect()
}

/// Sets the pressure, density and ghost velocity of every wall particle (`walls`, from
/// [`index`]) from its fluid neighbours (the module's equations). `wall_vel` holds the
/// prescribed velocities.
#[allow(clippy::too_many_arguments)]
pub fn update<D: Dim>(
    pr: &Params,
    bc: &WallBc<D>,
    nb: &Neighbours,
    kind: &[u8],
    walls: &[u32],
    wall_vel: &[D::V],
    vel: &mut [D::V],
    rho: &mut [f64],
    p: &mut [f64],
) {
    let (vel_r, rho_r, p_r) = (&*vel, &*rho, &*p);
    let out: Vec<(f64, f64, D::V)> = walls
        .par_iter()
        .map(|&w| {
            let w = w as usize;
            let (mut sw, mut sp, mut sr, mut su) = (0.0, 0.0, D::V::ZERO, D::V::ZERO);
            for k in PairGeom::<D>::range(nb, w) {
                // Walls always store the geometry (`Sim::store_geometry`).
                let (j, dx, _, wt, _) = PairGeom::<D>::pair(nb, w, k);
                if kind[j] != FLUID || wt == 0.0 {
                    continue;
                }
                sw += wt;
                sp += p_r[j] * wt;
                sr += dx * (rho_r[j] * wt);
                su += vel_r[j] * wt;
            }
            let vw = wall_vel[w];
            if sw == 0.0 {
                return (pr.pressure(pr.rho0), pr.rho0, vw);
            }
            let pw = (sp + bc.g.dot_(sr)) / sw;
            let ut = su * (1.0 / sw);
            let ghost = if bc.free_slip {
                let mut n = D::V::ZERO;
                n.set(bc.axis, 1.0);
                ut - n * (2.0 * n.dot_(ut - vw))
            } else {
                vw * 2.0 - ut
            };
            (pw, pr.density(pw), ghost)
        })
        .collect();
    for (&w, (pw, rw, uw)) in walls.iter().zip(out) {
        let w = w as usize;
        p[w] = pw;
        rho[w] = rw;
        vel[w] = uw;
    }
}

/// After an evaluation: wall particles get their prescribed velocity back and zero rates.
pub fn settle<D: Dim>(
    walls: &[u32],
    wall_vel: &[D::V],
    vel: &mut [D::V],
    acc: &mut [D::V],
    drho: &mut [f64],
    shift: &mut [D::V],
) {
    for i in walls.iter().map(|&i| i as usize) {
        vel[i] = wall_vel[i];
        acc[i] = D::V::ZERO;
        drho[i] = 0.0;
        shift[i] = D::V::ZERO;
    }
}
