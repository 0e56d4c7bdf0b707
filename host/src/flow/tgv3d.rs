//! 3D Taylor–Green vortex (PHYSICS.md §4.3): box [0, 2πL]³,
//! `u = V0 sin x cos y cos z`, `v = −V0 cos x sin y cos z`, `w = 0` (x in units of L),
//! `p = ρV0²/16 (cos 2x + cos 2y)(cos 2z + 2)`. No exact solution: runs are compared with a
//! reference ε(t) (`[reference]`).

use super::Flow;
use crate::case::Case;
use std::f64::consts::PI;

/// The 3D Taylor–Green flow.
pub struct TaylorGreen3d;

impl Flow for TaylorGreen3d {
    fn dimension(&self) -> u32 {
        3
    }
    fn box_size(&self, case: &Case) -> [f64; 3] {
        let e = 2.0 * PI * case.flow.length;
        [e, e, e]
    }
    fn initial(&self, case: &Case, x: [f64; 3]) -> ([f64; 3], f64) {
        let l = case.flow.length;
        let u0 = case.flow.velocity;
        let (xx, yy, zz) = (x[0] / l, x[1] / l, x[2] / l);
        let v = [
            u0 * xx.sin() * yy.cos() * zz.cos(),
            -u0 * xx.cos() * yy.sin() * zz.cos(),
            0.0,
        ];
        let p = case.fluid.rho0 * u0 * u0 / 16.0
            * ((2.0 * xx).cos() + (2.0 * yy).cos())
            * ((2.0 * zz).cos() + 2.0);
        (v, p)
    }
    /// The initial field's energy sits at |n| = √3 ≈ 2 (box wavenumbers).
    fn spectrum_peak(&self, _case: &Case) -> usize {
        2
    }
}
