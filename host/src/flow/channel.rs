//! Laminar start-up flows between plane walls at y = 0 and y = L (periodic in x, box length
//! `periodic_length`·L), from rest, with the series solutions of Morris, Fox & Zhu (1997) JCP
//! 136:214, eqs. 21–22, which every SPH wall condition is checked against:
//!
//! ```text
//! Poiseuille (body force F along x, both walls at rest):
//!   u(y,t) = F/(2ν) y(L − y) − Σ_{n≥0} 4FL²/(νπ³(2n+1)³) sin((2n+1)πy/L) e^{−(2n+1)²π²νt/L²}
//! Couette (upper wall at U, no body force):
//!   u(y,t) = U y/L + Σ_{n≥1} 2U(−1)ⁿ/(nπ) sin(nπy/L) e^{−n²π²νt/L²}
//! ```
//!
//! `flow.velocity` is U: the steady centreline velocity of Poiseuille flow (so F = 8νU/L²) or
//! the upper wall's velocity; `flow.reynolds` = UL/ν. Errors (`summary.json`): `velocity_l2`,
//! the L2 error of u over the fluid particles at t_end relative to the L2 norm of the exact u;
//! `kinetic_energy`, E/E_exact − 1 at t_end; `energy_max`, the largest |E/E_exact − 1| over the
//! rows after the first tenth of the run (the start, where E_exact → 0, is left out).

use super::{viscosity, Flow, State, WallSpec};
use crate::case::Case;
use crate::io::summary::Errors;
use std::f64::consts::PI;

/// Start-up plane Poiseuille flow in `D` dimensions (3D: periodic in x and z, the same 1D
/// solution; it checks the walls in 3D).
pub struct Poiseuille<const D: u32>;

/// The 2D start-up Poiseuille flow.
pub type Poiseuille2d = Poiseuille<2>;

/// Start-up plane Couette flow.
pub struct Couette2d;

/// The exact u(y, t) of a start-up channel flow: `steady(y) + Σ_n a_n sin(k_n y) e^{−νk_n²t}`.
fn series(case: &Case, y: f64, t: f64, poiseuille: bool) -> f64 {
    let (l, u, nu) = (case.flow.length, case.flow.velocity, viscosity(case));
    let eta = y / l;
    let mut s = if poiseuille {
        4.0 * u * eta * (1.0 - eta)
    } else {
        u * eta
    };
    // Enough terms that the truncation (O(1/N²) Poiseuille, O(1/N) Couette at t = 0) is far
    // below any discretisation error; the exponential ends the sum early once t > 0.
    for n in 0..4000 {
        let (m, a) = if poiseuille {
            let m = (2 * n + 1) as f64;
            // 4FL²/(νπ³m³) with F = 8νU/L².
            (m, -32.0 * u / (PI.powi(3) * m.powi(3)))
        } else {
            let m = (n + 1) as f64;
            let sign = if (n + 1) % 2 == 0 { 1.0 } else { -1.0 };
            (m, 2.0 * u * sign / (m * PI))
        };
        let k = m * PI / l;
        let decay = (-nu * k * k * t).exp();
        if decay < 1e-17 {
            break;
        }
        s += a * (k * y).sin() * decay;
    }
    s
}

/// E(t) = (1/2L) ∫ u² dy by Simpson's rule on 400 intervals.
fn series_energy(case: &Case, t: f64, poiseuille: bool) -> f64 {
    let n = 400;
    let h = case.flow.length / n as f64;
    let mut s = 0.0;
    for k in 0..=n {
        let w = if k == 0 || k == n {
            1.0
        } else if k % 2 == 1 {
            4.0
        } else {
            2.0
        };
        s += w * series(case, k as f64 * h, t, poiseuille).powi(2);
    }
    0.5 * s * h / 3.0 / case.flow.length
}

fn channel_box(case: &Case) -> [f64; 3] {
    let dx = case.flow.length / case.resolution as f64;
    let nx = (case.flow.periodic_length * case.resolution as f64)
        .round()
        .max(1.0);
    let z = if case.dimension == 3 { nx * dx } else { 0.0 };
    [nx * dx, case.flow.length, z]
}

fn channel_errors(case: &Case, rows: &[(f64, f64)], end: &State<'_>, poiseuille: bool) -> Errors {
    let mut errors = Errors::new();
    let Some(&(t_end, e_end)) = rows.last() else {
        return errors;
    };
    let exact = series_energy(case, t_end, poiseuille);
    if exact > 0.0 {
        errors.insert("kinetic_energy".into(), e_end / exact - 1.0);
    }
    let worst = rows
        .iter()
        .filter(|r| r.0 >= 0.1 * t_end && r.0 > 0.0)
        .map(|r| (r.1 / series_energy(case, r.0, poiseuille) - 1.0).abs())
        .fold(f64::NAN, f64::max);
    if worst.is_finite() {
        errors.insert("energy_max".into(), worst);
    }
    let (mut num, mut den) = (0.0, 0.0);
    for (x, v) in end.pos.iter().zip(end.vel) {
        let u = series(case, x[1], end.t, poiseuille);
        num += (v[0] - u).powi(2) + v[1].powi(2) + v[2].powi(2);
        den += u * u;
    }
    if den > 0.0 {
        errors.insert("velocity_l2".into(), (num / den).sqrt());
    }
    errors
}

impl<const D: u32> Flow for Poiseuille<D> {
    fn dimension(&self) -> u32 {
        D
    }
    fn box_size(&self, case: &Case) -> [f64; 3] {
        channel_box(case)
    }
    fn dx(&self, case: &Case) -> f64 {
        case.flow.length / case.resolution as f64
    }
    fn walls(&self, _case: &Case) -> Option<WallSpec> {
        Some(WallSpec {
            axis: 1,
            velocity: [[0.0; 3]; 2],
        })
    }
    /// F = 8νU/L² along x (a `flow.body_force` is refused for this flow by the case checks).
    fn body_force(&self, case: &Case) -> [f64; 3] {
        let l = case.flow.length;
        [
            8.0 * viscosity(case) * case.flow.velocity / (l * l),
            0.0,
            0.0,
        ]
    }
    fn sets_body_force(&self) -> bool {
        true
    }
    fn initial(&self, _case: &Case, _x: [f64; 3]) -> ([f64; 3], f64) {
        ([0.0; 3], 0.0)
    }
    fn exact_energy(&self, case: &Case, t: f64) -> Option<f64> {
        Some(series_energy(case, t, true))
    }
    fn errors(&self, case: &Case, rows: &[(f64, f64)], end: &State<'_>) -> Errors {
        channel_errors(case, rows, end, true)
    }
    fn spectrum_peak(&self, _case: &Case) -> usize {
        1
    }
}

impl Flow for Couette2d {
    fn dimension(&self) -> u32 {
        2
    }
    fn box_size(&self, case: &Case) -> [f64; 3] {
        channel_box(case)
    }
    fn dx(&self, case: &Case) -> f64 {
        case.flow.length / case.resolution as f64
    }
    fn walls(&self, case: &Case) -> Option<WallSpec> {
        Some(WallSpec {
            axis: 1,
            velocity: [[0.0; 3], [case.flow.velocity, 0.0, 0.0]],
        })
    }
    fn initial(&self, _case: &Case, _x: [f64; 3]) -> ([f64; 3], f64) {
        ([0.0; 3], 0.0)
    }
    fn exact_energy(&self, case: &Case, t: f64) -> Option<f64> {
        Some(series_energy(case, t, false))
    }
    fn errors(&self, case: &Case, rows: &[(f64, f64)], end: &State<'_>) -> Errors {
        channel_errors(case, rows, end, false)
    }
    fn spectrum_peak(&self, _case: &Case) -> usize {
        1
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn case(kind: &str) -> Case {
        let text = format!(
            "dimension = 2\nresolution = 20\nt_end = 1.0\n[flow]\nkind = \"{kind}\"\nreynolds = 1.0\n"
        );
        crate::case::load_str(&text, std::path::Path::new("c.toml"), &[])
            .unwrap()
            .case
    }

    /// The series starts from rest and ends on the steady profile (catches a sign or a
    /// coefficient error in either series).
    #[test]
    fn series_start_at_rest_and_reach_the_steady_profile() {
        for (kind, p) in [("poiseuille_2d", true), ("couette_2d", false)] {
            let c = case(kind);
            for k in 1..10 {
                let y = k as f64 / 10.0;
                let steady = if p { 4.0 * y * (1.0 - y) } else { y };
                assert!(
                    series(&c, y, 0.0, p).abs() < 2e-3,
                    "{kind} at rest, y = {y}"
                );
                assert!(
                    (series(&c, y, 50.0, p) - steady).abs() < 1e-12,
                    "{kind} steady"
                );
            }
            // Steady energies: Poiseuille (1/2)∫(4η(1−η))² = 4/15, Couette 1/6 (U = L = 1).
            let e = series_energy(&c, 50.0, p);
            let want = if p { 4.0 / 15.0 } else { 1.0 / 6.0 };
            assert!((e - want).abs() < 1e-9, "{kind}: E = {e}, want {want}");
        }
    }
}

/// The review's turbulent Poiseuille flow as a 2D (statistically one-dimensional) channel for
/// RANS closures: walls at y = 0 and y = 2δ (δ = `flow.length`), periodic in x (box
/// `periodic_length`·2δ), driven by g = u_τ²/δ along x (u_τ = `flow.velocity`), `flow.reynolds`
/// = Re_τ = u_τδ/ν. It starts from the exact solution of the mixing-length model (PHYSICS-NEXT
/// §5.5, uncapped: L_m = κy(1 − e^{−y⁺/A⁺}), κ = 0.41, A⁺ = 26),
///
/// ```text
/// dU⁺/dy⁺ = 2(1 − η) / (1 + sqrt(1 + 4 l⁺²(1 − η))),   η = y/δ,   U⁺(0) = 0,
/// ```
///
/// so a run measures how far the SPH discretisation moves it. Errors: `u_plus`, the relative L2
/// error of U⁺ over the fluid particles against that solution; `log_law`, the relative L2 error
/// against U⁺ = ln(y⁺)/0.41 + 5.2 over 30 < y⁺ < 0.3 Re_τ (absent when that range is empty).
pub struct Channel2d;

/// κ and B of the log law the errors use (GPUSPH's constants, PHYSICS-NEXT §5.5).
const KAPPA: f64 = 0.41;
const LOG_B: f64 = 5.2;

/// U⁺(y⁺) of the mixing-length channel at Re_τ, by RK4 on 4000 steps per half channel,
/// returned as a table on those points.
pub fn mixing_length_profile(re_tau: f64) -> Vec<(f64, f64)> {
    let n = 4000;
    let h = re_tau / n as f64;
    let slope = |yp: f64| {
        let eta = (yp / re_tau).min(1.0);
        let l = KAPPA * yp * (1.0 - (-yp / 26.0).exp());
        2.0 * (1.0 - eta) / (1.0 + (1.0 + 4.0 * l * l * (1.0 - eta)).sqrt())
    };
    let mut out = vec![(0.0, 0.0)];
    let mut u = 0.0;
    for k in 0..n {
        let y = k as f64 * h;
        let (k1, k2, k4) = (slope(y), slope(y + 0.5 * h), slope(y + h));
        u += h / 6.0 * (k1 + 4.0 * k2 + k4);
        out.push((y + h, u));
    }
    out
}

/// [`mixing_length_profile`] of the last Re_τ asked for, computed once: the initial field asks
/// for it at every particle.
pub(super) fn profile_at(re_tau: f64) -> std::sync::Arc<Vec<(f64, f64)>> {
    use std::sync::{Arc, Mutex};
    static LAST: Mutex<Option<(u64, Arc<Vec<(f64, f64)>>)>> = Mutex::new(None);
    let mut last = LAST.lock().unwrap_or_else(|e| e.into_inner());
    match &*last {
        Some((key, t)) if *key == re_tau.to_bits() => t.clone(),
        _ => {
            let t = Arc::new(mixing_length_profile(re_tau));
            *last = Some((re_tau.to_bits(), t.clone()));
            t
        }
    }
}

fn interp(table: &[(f64, f64)], x: f64) -> f64 {
    let h = table[1].0;
    let k = ((x / h) as usize).min(table.len() - 2);
    let f = (x - table[k].0) / h;
    table[k].1 * (1.0 - f) + table[k + 1].1 * f
}

/// The relative L2 error of U⁺ over the fluid particles against the log law ln(y⁺)/0.41 + 5.2
/// over 30 < y⁺ < 0.3 Re_τ (None when that range holds no particle).
pub(super) fn log_law_error(case: &Case, end: &State<'_>) -> Option<f64> {
    let (re, ut) = (case.flow.reynolds, case.flow.velocity);
    let (mut n, mut d) = (0.0, 0.0);
    for (x, v) in end.pos.iter().zip(end.vel) {
        let yp = Channel2d::wall_units(case, x[1]);
        if yp > 30.0 && yp < 0.3 * re {
            let log = yp.ln() / KAPPA + LOG_B;
            n += (v[0] / ut - log).powi(2);
            d += log * log;
        }
    }
    (d > 0.0).then(|| (n / d).sqrt())
}

impl Channel2d {
    fn wall_units(case: &Case, y: f64) -> f64 {
        let d = case.flow.length;
        y.min(2.0 * d - y).max(0.0) * case.flow.velocity / viscosity(case)
    }
}

impl Flow for Channel2d {
    fn dimension(&self) -> u32 {
        2
    }
    fn box_size(&self, case: &Case) -> [f64; 3] {
        let h = 2.0 * case.flow.length;
        let dx = h / case.resolution as f64;
        let nx = (case.flow.periodic_length * case.resolution as f64)
            .round()
            .max(1.0);
        [nx * dx, h, 0.0]
    }
    fn dx(&self, case: &Case) -> f64 {
        2.0 * case.flow.length / case.resolution as f64
    }
    fn walls(&self, _case: &Case) -> Option<WallSpec> {
        Some(WallSpec {
            axis: 1,
            velocity: [[0.0; 3]; 2],
        })
    }
    /// g = u_τ²/δ along x.
    fn body_force(&self, case: &Case) -> [f64; 3] {
        [case.flow.velocity.powi(2) / case.flow.length, 0.0, 0.0]
    }
    fn sets_body_force(&self) -> bool {
        true
    }
    fn starts_at_rest(&self) -> bool {
        true
    }
    fn initial(&self, case: &Case, x: [f64; 3]) -> ([f64; 3], f64) {
        if case.flow.start == crate::case::FlowStart::Rest {
            return ([0.0; 3], 0.0);
        }
        let table = profile_at(case.flow.reynolds);
        let u = interp(&table, Self::wall_units(case, x[1])) * case.flow.velocity;
        ([u, 0.0, 0.0], 0.0)
    }
    fn reference_profile(&self, case: &Case) -> Option<(&'static str, Vec<(f64, f64)>)> {
        let t = profile_at(case.flow.reynolds);
        let step = (t.len() / 400).max(1);
        Some((
            "mixing length, exact (kappa 0.41, A+ 26)",
            t.iter().copied().skip(1).step_by(step).collect(),
        ))
    }
    fn errors(&self, case: &Case, _rows: &[(f64, f64)], end: &State<'_>) -> Errors {
        let table = profile_at(case.flow.reynolds);
        let ut = case.flow.velocity;
        let (mut n1, mut d1) = (0.0, 0.0);
        for (x, v) in end.pos.iter().zip(end.vel) {
            let want = interp(&table, Self::wall_units(case, x[1]));
            n1 += (v[0] / ut - want).powi(2);
            d1 += want * want;
        }
        let mut e = Errors::new();
        if d1 > 0.0 {
            e.insert("u_plus".into(), (n1 / d1).sqrt());
        }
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
mod channel_tests {
    /// The mixing-length channel has the known limits: U⁺ = y⁺ in the viscous sublayer and the
    /// log law ln(y⁺)/κ + B with B ≈ 5.2–5.5 for κ = 0.41, A⁺ = 26 (van Driest's calibration);
    /// a wrong factor in the slope formula misses both.
    #[test]
    fn mixing_length_profile_has_the_sublayer_and_the_log_law() {
        let t = super::mixing_length_profile(2000.0);
        let at = |y: f64| super::interp(&t, y);
        assert!((at(1.0) - 1.0).abs() < 0.01, "U+(1) = {}", at(1.0));
        let b = at(100.0) - 100f64.ln() / 0.41;
        assert!((5.0..5.7).contains(&b), "B = {b}");
    }
}
