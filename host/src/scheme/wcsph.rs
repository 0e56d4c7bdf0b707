//! The weakly compressible scheme with kick–drift–kick integration (PHYSICS.md §1.7):
//!
//! ```text
//! u^{n+½} = u^n + ½dt a^n,  ρ^{n+½} = ρ^n + ½dt ρ̇^n
//! x^{n+1} = x^n + dt (u^{n+½} + δu^n)                   (δu: shifting / transport velocity)
//! evaluate at (x^{n+1}, u^{n+½} + ½dt a^n, ρ^{n+½} + ½dt ρ̇^n)
//! u^{n+1} = u^{n+½} + ½dt a^{n+1},  ρ^{n+1} = ρ^{n+½} + ½dt ρ̇^{n+1}
//! then the closure's post-integration hook (phase::STEP)
//! ```
//!
//! The right-hand side (`Sim::evaluate`: neighbours, density, derived fields, closure phases,
//! the fused pair loop of `physics::terms`) is shared with any other scheme.

use super::Scheme;
use crate::sim::Sim;
use rayon::prelude::*;
use std::time::Instant;
use tsph_sdk::{DensityMode, Dim, Vector};

/// Weakly compressible SPH, kick–drift–kick.
pub struct WcsphKdk;

impl<D: Dim> Scheme<D> for WcsphKdk {
    fn name(&self) -> &'static str {
        "wcsph_kdk"
    }

    /// The acoustic limit `CFL h/(c0 + |u|_max)` beside the shared ones.
    fn dt(&self, sim: &Sim<D>) -> f64 {
        let (dt, vmax) = super::shared_limits(sim);
        dt.min(sim.case.time.cfl * sim.pr.h / (sim.pr.c0 + vmax))
    }

    fn step(&self, sim: &mut Sim<D>, dt: f64) -> Result<(), String> {
        let t0 = Instant::now();
        let half = 0.5 * dt;
        let continuity = sim.pr.density == DensityMode::Continuity;
        // One pass for the kick, the drift, the density's half step and the largest
        // displacement: at a few thousand particles a step is a few hundred microseconds and
        // each parallel loop's start costs a few of them.
        let disp2 = (
            sim.vel_half.par_iter_mut(),
            sim.vel.par_iter_mut(),
            sim.pos.par_iter_mut(),
            sim.acc.par_iter(),
            sim.shift.par_iter(),
            sim.rho_half.par_iter_mut(),
            sim.rho.par_iter_mut(),
            sim.drho.par_iter(),
        )
            .into_par_iter()
            .map(|(vh, v, x, a, s, rh, r, d)| {
                *vh = *v + *a * half;
                // Not wrapped here: the list's image shifts stay valid until the next build.
                *x = *x + (*vh + *s) * dt;
                *v = *vh + *a * half;
                if continuity {
                    *rh = *r + d * half;
                    *r = *rh + d * half;
                }
                (*vh + *s).norm2()
            })
            .reduce(|| 0.0, f64::max);
        for k in 0..sim.fields.len() {
            if sim.closure.as_ref().unwrap().integrated(k) {
                let (f, fh, rt) = (&mut sim.fields[k], &mut sim.fields_half[k], &sim.rates[k]);
                fh.par_iter_mut()
                    .zip(f.par_iter_mut())
                    .zip(rt.par_iter())
                    .for_each(|((h, v), r)| {
                        *h = *v + r * half;
                        *v = *h + r * half;
                    });
            }
        }
        sim.max_step_disp = disp2.sqrt() * dt;
        sim.t += dt;
        sim.step += 1;
        sim.times.integration += t0.elapsed().as_secs_f64();
        sim.evaluate(dt)?;
        let t1 = Instant::now();
        let pr = &sim.pr;
        (
            sim.vel.par_iter_mut(),
            sim.vel_half.par_iter(),
            sim.acc.par_iter(),
            sim.rho.par_iter_mut(),
            sim.rho_half.par_iter(),
            sim.drho.par_iter(),
            sim.p.par_iter_mut(),
        )
            .into_par_iter()
            .for_each(|(v, vh, a, r, rh, d, p)| {
                *v = *vh + *a * half;
                if continuity {
                    *r = *rh + d * half;
                }
                *p = pr.pressure(*r);
            });
        for k in 0..sim.fields.len() {
            if sim.closure.as_ref().unwrap().integrated(k) {
                let (f, fh, rt) = (&mut sim.fields[k], &sim.fields_half[k], &sim.rates[k]);
                f.par_iter_mut()
                    .zip(fh.par_iter())
                    .zip(rt.par_iter())
                    .for_each(|((v, h), r)| *v = *h + r * half);
            }
        }
        sim.times.integration += t1.elapsed().as_secs_f64();
        sim.closure_step(dt)
    }
}
