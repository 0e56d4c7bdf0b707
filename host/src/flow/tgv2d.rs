//! 2D Taylor–Green vortex (PHYSICS.md §4.1, §4.2): box [0, L]², `modes` vortex pairs per edge,
//! `u = −U e^{bt} cos kx sin ky`, `v = U e^{bt} sin kx cos ky`, `p = −ρU²/4 (cos 2kx + cos 2ky)`,
//! k = 2π·modes/L, b = −2k²ν; E = U²/4 e^{2bt}.

use super::{viscosity, Flow, State};
use crate::analysis::slope;
use crate::case::Case;
use crate::io::summary::Errors;
use std::f64::consts::PI;

/// The 2D Taylor–Green flow.
pub struct TaylorGreen2d;

impl TaylorGreen2d {
    /// Wavenumber k and velocity decay rate b = −2k²ν (E decays as e^{2bt}).
    pub fn wavenumber_and_rate(case: &Case) -> (f64, f64) {
        let kk = 2.0 * PI * case.flow.modes as f64 / case.flow.length;
        (kk, -2.0 * kk * kk * viscosity(case))
    }

    /// The exact velocity at (x, y) at time t.
    pub fn velocity(case: &Case, x: f64, y: f64, t: f64) -> (f64, f64) {
        let u = case.flow.velocity;
        let (kk, b) = Self::wavenumber_and_rate(case);
        let e = (b * t).exp();
        (
            -u * e * (kk * x).cos() * (kk * y).sin(),
            u * e * (kk * x).sin() * (kk * y).cos(),
        )
    }
}

impl Flow for TaylorGreen2d {
    fn dimension(&self) -> u32 {
        2
    }
    fn box_size(&self, case: &Case) -> [f64; 3] {
        [case.flow.length, case.flow.length, 0.0]
    }
    fn initial(&self, case: &Case, x: [f64; 3]) -> ([f64; 3], f64) {
        let (a, b) = Self::velocity(case, x[0], x[1], 0.0);
        let (kk, _) = Self::wavenumber_and_rate(case);
        let u0 = case.flow.velocity;
        let p =
            -case.fluid.rho0 * u0 * u0 / 4.0 * ((2.0 * kk * x[0]).cos() + (2.0 * kk * x[1]).cos());
        ([a, b, 0.0], p)
    }
    fn exact_energy(&self, case: &Case, t: f64) -> Option<f64> {
        let (_, b) = Self::wavenumber_and_rate(case);
        Some(case.flow.velocity.powi(2) / 4.0 * (2.0 * b * t).exp())
    }
    /// `decay_rate`: relative error of the fitted λ = −d ln E/dt (PySPH's convention,
    /// PEERS.md; positive: decays too fast; absent at Re = ∞). `kinetic_energy`: E/E_exact − 1
    /// at t_end. `velocity_l2`: relative L2 error of the velocity field at t_end.
    fn errors(&self, case: &Case, rows: &[(f64, f64)], end: &State<'_>) -> Errors {
        let mut errors = Errors::new();
        if rows.len() < 3 {
            return errors;
        }
        let t: Vec<f64> = rows.iter().map(|r| r.0).collect();
        let ln_e: Vec<f64> = rows.iter().map(|r| r.1.ln()).collect();
        let exact_rate = 2.0 * Self::wavenumber_and_rate(case).1;
        if exact_rate != 0.0 {
            errors.insert("decay_rate".into(), slope(&t, &ln_e) / exact_rate - 1.0);
        }
        let (t_end, e_end) = *rows.last().unwrap();
        if let Some(exact) = self.exact_energy(case, t_end).filter(|e| *e > 0.0) {
            errors.insert("kinetic_energy".into(), e_end / exact - 1.0);
        }
        let (mut num, mut den) = (0.0, 0.0);
        for (x, v) in end.pos.iter().zip(end.vel) {
            let (a, b) = Self::velocity(case, x[0], x[1], end.t);
            num += (v[0] - a).powi(2) + (v[1] - b).powi(2);
            den += a * a + b * b;
        }
        errors.insert("velocity_l2".into(), (num / den).sqrt());
        errors
    }
    /// |n| = modes·√2.
    fn spectrum_peak(&self, case: &Case) -> usize {
        (case.flow.modes as f64 * 2f64.sqrt()).round() as usize
    }
}
