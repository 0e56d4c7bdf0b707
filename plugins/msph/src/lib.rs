//! mSPH: the background-pressure transport-velocity formulation of Adami, Hu & Adams (2012, CTR;
//! 2013, JCP 241:292), which regularises particle disorder without an explicit turbulence model.
//!
//! ```text
//! requires: summation density ρ_i = m_i Σ_j W_ij, linear EOS p = c0²(ρ − ρ0), no EOS background
//! V_i = m_i/ρ_i,   p̃_ij = (ρ_j p_i + ρ_i p_j)/(ρ_i + ρ_j),   η = ρ0 ν
//! du_i/dt = (1/m_i) Σ_j (V_i² + V_j²) [ −p̃_ij ∇_iW_ij + ½(A_i + A_j)·∇_iW_ij + η u_ij F_ij ]   (PHYSICS §1.5, §2.3; seed eq. 2.18)
//! A = ρ u ⊗ (ũ − u)                     (from the previous step's shift; `stress_correction`)
//! ũ_i − u_i = −(δt/2) (p_b/m_i) Σ_j (V_i² + V_j²) ∇_iW_ij,   p_b = ρ0 c0² · background_pressure_factor
//!                                        (the kick–drift–kick form, Adami et al. 2013 eq. 15)
//! dx_i/dt = ũ_i                          (the host adds the shift to the advection velocity)
//! ```
//! `F = (1/r) dW/dr`, so `η u_ij F` is the Hu–Adams viscous term `η (u_ij/r) ∂W/∂r`. The host's own
//! pressure and viscous terms are switched off; it keeps summation density, the EOS and
//! integration. The background-pressure force vanishes on a uniform particle distribution and
//! pushes a disordered one towards uniformity; it does not enter the physical momentum.
//! The shift ũ − u is proportional to δt, so the drift it adds per unit of time grows with the
//! step and mSPH's results depend on `time.cfl` by construction: on the 3D Taylor–Green vortex at
//! 32³ its ε(t) error moves by several percent between C_cfl 0.125, 0.25 and 0.5, where the
//! scheme without a closure moves by about 1 % (docs/results/tgv3d-cfl-small, tgv3d-cfl/closures).
//!
//! Reference: S. Adami, X.Y. Hu, N.A. Adams (2012), "Simulating three-dimensional turbulence with
//! SPH", CTR Proceedings of the Summer Program 2012, 177–185; S. Adami, X.Y. Hu, N.A. Adams
//! (2013), "A transport-velocity formulation for SPH", JCP 241:292–307, eqs. 6–14.
//!
//! | key                          | default | unit | meaning                                  |
//! |------------------------------|---------|------|------------------------------------------|
//! | `background_pressure_factor` | 1.0     | -    | p_b / (ρ0 c0²)                           |
//! | `stress_correction`          | true    | -    | include the A = ρu⊗(ũ−u) stress term      |
//!
//! ```toml
//! [sph]
//! density = "summation"
//! [eos]
//! gamma = 1.0
//! [closure]
//! name = "msph"
//! ```
//!
//! Output fields: `transport_shift` (ũ − u). See also: host `sph.shifting` (Fickian shifting).

use tsph_sdk::prelude::*;

/// Parameters.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(default)]
pub struct Params {
    /// p_b / (ρ0 c0²).
    pub background_pressure_factor: f64,
    /// Include the A-stress term.
    pub stress_correction: bool,
}

impl Default for Params {
    fn default() -> Self {
        Params {
            background_pressure_factor: 1.0,
            stress_correction: true,
        }
    }
}

const SHIFT_NEW: usize = 0;
const SHIFT_OLD: usize = 1;

/// The mSPH closure.
pub struct Msph {
    pb: f64,
    eta: f64,
    stress: bool,
}

impl Closure for Msph {
    type Params = Params;
    const NAME: &'static str = "msph";
    const DESCRIPTION: &'static str =
        "Transport-velocity (background pressure) SPH, Hu-Adams pair forms";
    const REFERENCE: &'static str =
        "Adami, Hu & Adams (2012) CTR SP 177-185; (2013) JCP 241:292 eqs. 6-14";
    const HAS_PRE: bool = true;
    const HAS_PAIR: bool = true;

    fn param_docs() -> Vec<ParamDoc> {
        vec![
            ParamDoc::new(
                "background_pressure_factor",
                "-",
                "p_b / (rho0 c0^2) of the transport velocity",
            ),
            ParamDoc::new(
                "stress_correction",
                "-",
                "include the A = rho u (x) (u~ - u) stress term",
            ),
        ]
    }

    fn new(p: Params, scene: &Scene) -> Result<Self, String> {
        if !(p.background_pressure_factor.is_finite() && p.background_pressure_factor >= 0.0) {
            return Err(format!(
                "background_pressure_factor must be finite and >= 0, got {}",
                p.background_pressure_factor
            ));
        }
        Ok(Msph {
            pb: p.background_pressure_factor * scene.rho0 * scene.c0 * scene.c0,
            eta: scene.rho0 * scene.nu,
            stress: p.stress_correction,
        })
    }

    fn spec(&self) -> Spec {
        Spec {
            fields: vec![
                FieldDecl::computed("transport_shift", FieldKind::Vector, "m/s"),
                FieldDecl::computed("transport_shift_previous", FieldKind::Vector, "m/s"),
            ],
            requires: Requires {
                summation_density: true,
                linear_eos: true,
                no_background_pressure: true,
                ..Requires::default()
            },
            host_terms: HostTerms {
                pressure: false,
                viscosity: false,
                shifting: false,
                ..HostTerms::default()
            },
            ..Spec::default()
        }
    }

    #[inline(always)]
    fn pre<D: Dim>(&self, i: &Particle<'_, D>, out: &mut Out<D>) {
        // The shift of the last step feeds the A term of this one.
        out.set_vec(SHIFT_OLD, i.field_vec(SHIFT_NEW));
        out.set_vec(SHIFT_NEW, D::V::ZERO);
    }

    #[inline(always)]
    fn pair<D: Dim>(
        &self,
        i: &Particle<'_, D>,
        j: &Particle<'_, D>,
        pair: &Pair<D>,
        out: &mut Out<D>,
    ) {
        let (mi, rhoi, rhoj) = (i.mass(), i.rho(), j.rho());
        let (vi, vj) = (mi / rhoi, j.mass() / rhoj);
        let c = (vi * vi + vj * vj) / mi;
        let gw = pair.grad_w();
        let p_tilde = (rhoj * i.p() + rhoi * j.p()) / (rhoi + rhoj);
        let mut a = gw * (-p_tilde) + pair.dv * (self.eta * pair.f);
        if self.stress {
            // ½(A_i + A_j)·∇W with A = ρ u ⊗ (ũ − u): (A·g)_α = ρ u_α ((ũ − u)·g).
            let ai = i.vel() * (rhoi * i.field_vec(SHIFT_OLD).dot_(gw));
            let aj = j.vel() * (rhoj * j.field_vec(SHIFT_OLD).dot_(gw));
            a += (ai + aj) * 0.5;
        }
        out.acc += a * c;
        // Half a step of the background-pressure acceleration, as in the KDK form of Adami et al.
        // (2013) eq. 15 (PySPH: uhat = u + dt/2 auhat); the step's dt lags by one step here.
        let s = gw * (-0.5 * i.dt() * self.pb * c);
        out.shift += s;
        out.add_vec(SHIFT_NEW, s);
    }
}

tsph_sdk::export_closure!(Msph);

#[cfg(test)]
mod tests {
    use super::*;
    use tsph_sdk::glam::DVec2;
    use tsph_sdk::testkit::{run_phase, Inputs};
    use tsph_sdk::{phase, D2};

    /// Cubic spline in 2D (test-local: plugins never evaluate kernels in production).
    fn w_f(r: f64, h: f64) -> (f64, f64) {
        let q = r / h;
        let s = 10.0 / (7.0 * std::f64::consts::PI * h * h);
        if q < 1.0 {
            (
                s * (1.0 - 1.5 * q * q + 0.75 * q * q * q),
                s * (-3.0 + 2.25 * q) / (h * h),
            )
        } else if q < 2.0 {
            (
                s * 0.25 * (2.0 - q).powi(3),
                s * (-0.75 * (2.0 - q).powi(2) / q) / (h * h),
            )
        } else {
            (0.0, 0.0)
        }
    }

    /// A periodic lattice n×n of spacing dx with jitter `amp`·dx: inputs with neighbours.
    fn lattice(n: usize, amp: f64) -> Inputs<D2> {
        let dx = 1.0 / n as f64;
        let h = 1.3 * dx;
        let mut inp = Inputs::<D2>::new(n * n);
        let mut state = 12345u64;
        let mut rnd = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for k in 0..n * n {
            inp.pos[k] = DVec2::new(
                ((k % n) as f64 + 0.5 + amp * rnd()) * dx,
                ((k / n) as f64 + 0.5 + amp * rnd()) * dx,
            );
            inp.mass[k] = dx * dx;
        }
        for i in 0..n * n {
            let mut sum = w_f(0.0, h).0;
            for j in 0..n * n {
                let mut d = inp.pos[i] - inp.pos[j];
                d.x -= d.x.round();
                d.y -= d.y.round();
                let r = d.length();
                if j != i && r < 2.0 * h {
                    let (w, f) = w_f(r, h);
                    inp.nbr[i].push((j, d, w, f));
                    sum += w;
                }
            }
            inp.rho[i] = inp.mass[i] * sum;
        }
        inp
    }

    fn scene() -> String {
        serde_json::to_string(&Scene {
            dim: 2,
            rho0: 1.0,
            c0: 10.0,
            nu: 0.01,
            ..Scene::default()
        })
        .unwrap()
    }

    /// On a uniform lattice Σ_j ∇W_ij = 0 by symmetry: the background pressure moves nothing.
    #[test]
    fn uniform_lattice_feels_no_background_pressure_force() {
        let obj = tsph_sdk::create::<Msph>("", &scene()).unwrap();
        let inp = lattice(12, 0.0);
        let out = run_phase(&obj, &inp, phase::PAIR).unwrap();
        let worst = out.shift.iter().map(|s| s.length()).fold(0.0, f64::max);
        // Scale: one neighbour's term, dt p_b V² |∇W| / m ~ 1e-3 · 100 · ... ; round-off is 1e-12 of it.
        let one =
            1e-3 * 100.0 * 2.0 * (1.0 / 144.0) * inp.nbr[0][0].1.length() * inp.nbr[0][0].3.abs();
        assert!(
            worst < 1e-10 * one,
            "shift {worst} vs single-pair scale {one}"
        );
    }

    /// The pair forces are antisymmetric: Σ m_i a_i = 0 to round-off on a disordered set.
    #[test]
    fn pair_forces_conserve_momentum() {
        let obj = tsph_sdk::create::<Msph>("stress_correction = false", &scene()).unwrap();
        let mut inp = lattice(10, 0.4);
        for k in 0..inp.vel.len() {
            inp.vel[k] = DVec2::new((k as f64 * 0.37).sin(), (k as f64 * 0.11).cos());
            inp.p[k] = 100.0 * (inp.rho[k] - 1.0);
        }
        let out = run_phase(&obj, &inp, phase::PAIR).unwrap();
        let total: DVec2 = out.acc.iter().zip(&inp.mass).map(|(a, m)| *a * *m).sum();
        let scale: f64 = out
            .acc
            .iter()
            .zip(&inp.mass)
            .map(|(a, m)| a.length() * m)
            .sum();
        assert!(
            total.length() < 1e-12 * scale,
            "Σ m a = {total} vs Σ m|a| = {scale}"
        );
    }

    /// The SDK's conformance kit on a disordered cloud: pair forces conserve momentum to
    /// round-off, outputs are Galilean invariant, chunking does not change a bit. Catches: a
    /// pair term that is not antisymmetric (e.g. p_i used for both particles).
    #[test]
    fn conformance() {
        use tsph_sdk::conformance as cf;
        let obj = tsph_sdk::create::<Msph>("", &cf::scene_json::<tsph_sdk::D2>(12)).unwrap();
        let mut cloud = cf::cloud::<tsph_sdk::D2>(12, 7);
        // A non-uniform pressure, so the pressure pair term is exercised.
        cloud.p = cloud.pos.iter().map(|x| 1.0 + x.x * x.y).collect();
        let p = cf::pair_momentum(&obj, &cloud).unwrap();
        assert!(p < 1e-12, "{p}");
        assert!(cf::galilean(&obj, &cloud).unwrap() < 1e-12);
        assert!(cf::chunking(&obj, &cloud).unwrap());
    }
}
