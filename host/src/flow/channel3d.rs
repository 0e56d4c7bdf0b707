//! The turbulent channel in 3D (issue 10; MKM 1999's Re_τ = 180 box is 2πδ × 2δ × πδ): walls at
//! y = 0 and y = 2δ (δ = `flow.length`), periodic in x (box `periodic_length`·2δ) and in z (half
//! the x length, as MKM), driven by g = u_τ²/δ along x (u_τ = `flow.velocity`), `flow.reynolds`
//! = Re_τ = u_τδ/ν.
//!
//! It starts from the mean profile of the mixing-length model (the 2D channel's start, see
//! `channel.rs`) plus a divergence-free disturbance that vanishes with its normal derivative at
//! both walls, the curl of the vector potential (φ_x, 0, φ_z):
//!
//! ```text
//! g(η) = (1 − η²)²,  η = y/δ − 1,   α = 2π/L_x,  β = 2π/L_z
//! φ_z = A δ g(η) sin(αx) cos(βz)     → u' = A g'(η) sin(αx) cos(βz),  v' = −A αδ g(η) cos(αx) cos(βz)
//! φ_x = A δ g(η) cos(2αx) sin(βz)    → v' += A βδ g(η) cos(2αx) cos(βz),  w' = −A g'(η) cos(2αx) sin(βz)
//! A = 0.1 U_c / max|g'|,  U_c the mean profile's centreline velocity
//! ```
//!
//! (streamwise-varying streaks and vortices, the usual trip of a channel LES; at SPH's
//! affordable resolutions whether they grow into turbulence or decay is what a run measures).
//! The pressure starts at zero. Errors: `log_law` as the 2D channel (the L2 error of U⁺ over
//! the fluid particles at t_end against ln(y⁺)/0.41 + 5.2 over 30 < y⁺ < 0.3 Re_τ); the DNS
//! comparison is the statistics' (`statistics.reference`, MKM `chan180.means`).

use super::channel::{log_law_error, profile_at};
use super::{Channel2d, Flow, State, WallSpec};
use crate::case::Case;
use crate::io::summary::Errors;
use std::f64::consts::PI;

/// The 3D turbulent channel.
pub struct Channel3d;

/// Relative amplitude of the disturbance (its largest u' over the centreline velocity).
pub const DISTURBANCE: f64 = 0.1;

/// max |g'(η)| of g = (1 − η²)², at η = 1/√3.
const G1_MAX: f64 = 8.0 / (3.0 * 1.732_050_807_568_877_2);

impl Channel3d {
    /// Box lengths along x and z, whole lattice spacings.
    fn lengths(case: &Case) -> (f64, f64) {
        let dx = Channel2d.dx(case);
        let nx = (case.flow.periodic_length * case.resolution as f64)
            .round()
            .max(1.0);
        let nz = (0.5 * nx).round().max(1.0);
        (nx * dx, nz * dx)
    }

    /// The disturbance (u', v', w') at x (fluid coordinates), with amplitude `a`.
    pub fn disturbance(case: &Case, x: [f64; 3], a: f64) -> [f64; 3] {
        let d = case.flow.length;
        let (lx, lz) = Self::lengths(case);
        let (al, be) = (2.0 * PI / lx, 2.0 * PI / lz);
        let eta = x[1] / d - 1.0;
        let g = (1.0 - eta * eta).powi(2);
        // g' with respect to y: dg/dη / δ, times δ from the potential's scale.
        let g1 = -4.0 * eta * (1.0 - eta * eta);
        let (sx, cx, c2x) = (
            (al * x[0]).sin(),
            (al * x[0]).cos(),
            (2.0 * al * x[0]).cos(),
        );
        let (sz, cz) = ((be * x[2]).sin(), (be * x[2]).cos());
        [
            a * g1 * sx * cz,
            a * d * g * (-al * cx * cz + be * c2x * cz),
            -a * g1 * c2x * sz,
        ]
    }
}

impl Flow for Channel3d {
    fn dimension(&self) -> u32 {
        3
    }
    fn box_size(&self, case: &Case) -> [f64; 3] {
        let (lx, lz) = Self::lengths(case);
        [lx, 2.0 * case.flow.length, lz]
    }
    // Δx, the walls and the driving force are the 2D channel's.
    fn dx(&self, case: &Case) -> f64 {
        Channel2d.dx(case)
    }
    fn walls(&self, case: &Case) -> Option<WallSpec> {
        Channel2d.walls(case)
    }
    fn body_force(&self, case: &Case) -> [f64; 3] {
        Channel2d.body_force(case)
    }
    fn sets_body_force(&self) -> bool {
        Channel2d.sets_body_force()
    }
    fn starts_at_rest(&self) -> bool {
        true
    }
    /// The mixing-length profile (or rest) plus the disturbance, scaled by the profile's U_c.
    fn initial(&self, case: &Case, x: [f64; 3]) -> ([f64; 3], f64) {
        let (u, _) = Channel2d.initial(case, x);
        let table = profile_at(case.flow.reynolds);
        let uc = table.last().map_or(0.0, |p| p.1) * case.flow.velocity;
        let d = Self::disturbance(case, x, DISTURBANCE * uc / G1_MAX);
        ([u[0] + d[0], d[1], d[2]], 0.0)
    }
    fn reference_profile(&self, case: &Case) -> Option<(&'static str, Vec<(f64, f64)>)> {
        Channel2d.reference_profile(case)
    }
    fn errors(&self, case: &Case, _rows: &[(f64, f64)], end: &State<'_>) -> Errors {
        let mut e = Errors::new();
        if let Some(l) = log_law_error(case, end) {
            e.insert("log_law".into(), l);
        }
        e
    }
    fn spectrum_peak(&self, _case: &Case) -> usize {
        1
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn case() -> Case {
        let text = "dimension = 3\nresolution = 20\nt_end = 1.0\n[flow]\nkind = \"channel_3d\"\nreynolds = 180.0\nperiodic_length = 3.14159\n";
        crate::case::load_str(text, std::path::Path::new("c.toml"), &[])
            .unwrap()
            .case
    }

    /// The disturbance is divergence-free (central differences, step 1e-5 δ, against the size
    /// of its derivatives), vanishes at both walls and peaks at the stated amplitude. Catches a
    /// wrong sign or factor between the potential's derivatives, or a g that misses the walls.
    #[test]
    fn disturbance_is_solenoidal_and_zero_at_the_walls() {
        let c = case();
        let (lx, lz) = Channel3d::lengths(&c);
        let f = |x: [f64; 3]| Channel3d::disturbance(&c, x, 1.0);
        let e = 1e-5;
        let (mut worst, mut scale, mut umax): (f64, f64, f64) = (0.0, 0.0, 0.0);
        for i in 0..7 {
            for j in 1..20 {
                for k in 0..5 {
                    let x = [
                        lx * i as f64 / 7.0,
                        2.0 * j as f64 / 20.0,
                        lz * k as f64 / 5.0,
                    ];
                    let d = |a: usize| {
                        let (mut p, mut m) = (x, x);
                        p[a] += e;
                        m[a] -= e;
                        (f(p)[a] - f(m)[a]) / (2.0 * e)
                    };
                    let (dux, dvy, dwz) = (d(0), d(1), d(2));
                    worst = worst.max((dux + dvy + dwz).abs());
                    scale = scale.max(dux.abs()).max(dvy.abs()).max(dwz.abs());
                    umax = umax.max(f(x)[0].abs());
                }
            }
        }
        assert!(
            worst < 1e-8 * scale,
            "div u' = {worst}, derivatives {scale}"
        );
        assert!((umax / G1_MAX - 1.0).abs() < 0.05, "max u' = {umax}");
        for y in [0.0, 2.0] {
            let w = f([0.3 * lx, y, 0.2 * lz]);
            assert!(w.iter().all(|v| v.abs() < 1e-12), "at y = {y}: {w:?}");
        }
    }
}
