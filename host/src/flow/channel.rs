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
use serde_json::{json, Map, Value};
use std::f64::consts::PI;

/// Start-up plane Poiseuille flow.
pub struct Poiseuille2d;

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
    [nx * dx, case.flow.length, 0.0]
}

fn channel_errors(
    case: &Case,
    rows: &[(f64, f64)],
    end: &State<'_>,
    poiseuille: bool,
) -> Map<String, Value> {
    let mut errors = Map::new();
    let Some(&(t_end, e_end)) = rows.last() else {
        return errors;
    };
    let exact = series_energy(case, t_end, poiseuille);
    if exact > 0.0 {
        errors.insert("kinetic_energy".into(), json!(e_end / exact - 1.0));
    }
    let worst = rows
        .iter()
        .filter(|r| r.0 >= 0.1 * t_end && r.0 > 0.0)
        .map(|r| (r.1 / series_energy(case, r.0, poiseuille) - 1.0).abs())
        .fold(f64::NAN, f64::max);
    if worst.is_finite() {
        errors.insert("energy_max".into(), json!(worst));
    }
    let (mut num, mut den) = (0.0, 0.0);
    for (x, v) in end.pos.iter().zip(end.vel) {
        let u = series(case, x[1], end.t, poiseuille);
        num += (v[0] - u).powi(2) + v[1].powi(2);
        den += u * u;
    }
    if den > 0.0 {
        errors.insert("velocity_l2".into(), json!((num / den).sqrt()));
    }
    errors
}

impl Flow for Poiseuille2d {
    fn dimension(&self) -> u32 {
        2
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
    fn errors(&self, case: &Case, rows: &[(f64, f64)], end: &State<'_>) -> Map<String, Value> {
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
    fn errors(&self, case: &Case, rows: &[(f64, f64)], end: &State<'_>) -> Map<String, Value> {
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
