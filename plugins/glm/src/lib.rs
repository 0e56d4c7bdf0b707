//! Generalised Langevin model (GLM) of Violeau, Piccon & Chabard (2002), after Haworth & Pope
//! (1986) and Pope (1994): a stochastic Lagrangian closure in which the particle velocity is the
//! instantaneous velocity `u = ⟨u⟩ + u'`.
//!
//! ```text
//! du_i = [(host pressure and laminar viscosity)
//!         − ½ C1 (ε_i/k_i) u'_i + C2 (∇⟨u⟩)_i · u'_i] dt + sqrt(C0 ε_i dt) ξ_i      (PHYSICS.md §2.2, seed eq. 2.10)
//! ⟨u⟩_i = Σ_j V_j u_j W_ij / Σ_j V_j W_ij  (eq. 2.11, Shepard-normalised by the host),   u'_i = u_i − ⟨u⟩_i
//! ν_t = L_m² |S|,   |S| = sqrt(2 S:S) of the mean field S = ½(∇⟨u⟩ + ∇⟨u⟩ᵀ)
//! ε = ν_t |S|²,   k = ν_t |S| / sqrt(C_μ)      (local equilibrium P = ε; C_μ = 0.09)
//! ε/k = sqrt(C_μ) |S|                           (used directly: finite as |S| → 0)
//! C0 = (2/d)(C1 − 1 + C2)                       (consistency with dk/dt = P − ε at P = ε; 0.93 in 3D)
//! ```
//! ξ is standard normal per particle, component and step, drawn from the SDK's counter-based
//! stream (seed, step, particle id, component), so runs are identical for any thread count.
//! The seed text's `ε = 2ν_t + ‖S‖²`, `k = εν_t/C_μ` and `C_μ = 0.009` are typos (PHYSICS.md §2.2).
//! The drift is an acceleration (`post`); the noise is the Wiener increment applied once after each
//! step of length dt (`step`, the post-integration hook), so its variance is exactly C0 ε dt even
//! when steps are shortened to land on output times (as an acceleration, kick–drift–kick would
//! spread one draw over two steps of different lengths). ε is that of the step's last evaluation.
//!
//! **Momentum.** The drift and the noise act on each particle alone (no pair antisymmetry), so the
//! GLM does not conserve linear momentum by construction: Σ m_i a_i ≠ 0 at every step, and the
//! total momentum performs a random walk (the noise) plus a drift from Σ u'_i ≠ 0. Compare tables
//! show `momentum_drift` so this is visible beside the other closures.
//!
//! Reference: D. Violeau, S. Piccon, J.-P. Chabard (2002), "Two attempts of turbulence modelling in
//! SPH", Advances in Fluid Modeling and Turbulence Measurements, 339–346; D. Violeau & R. Issa
//! (2007), IJNMF 53:277–304; S.B. Pope (1994), Annu. Rev. Fluid Mech. 26:23 (LIPM consistency).
//!
//! | key               | default | unit | meaning                                            |
//! |-------------------|---------|------|----------------------------------------------------|
//! | `mixing_length`   | 0.0     | m    | L_m in metres; used when > 0                        |
//! | `mixing_length_dx`| 1.0     | -    | L_m in units of Δx (when `mixing_length` is 0)      |
//! | `c1`              | 1.8     | -    | return-to-isotropy constant                         |
//! | `c2`              | 0.6     | -    | rapid-distortion constant                           |
//! | `c0`              | 0 (auto)| -    | Kolmogorov constant; 0 means (2/d)(C1 − 1 + C2)     |
//! | `c_mu`            | 0.09    | -    | C_μ                                                |
//! | `noise`           | true    | -    | include the stochastic term                         |
//! | `gradient`        | "plain" | -    | "plain" or "corrected" (Bonet & Lok) for ∇⟨u⟩        |
//! | `wall`            | "none"  | -    | "van_driest": L_m = min(κy(1 − e^{−y⁺/A⁺}), L_m) near walls, as `eddy_viscosity` (the SDK's `WallMixingLength`), so k and ε use the wall length |
//! | `kappa`, `a_plus`, `u_tau` | 0.41, 26, 0 | -, -, m/s | its constants (`u_tau` required with `van_driest`) |
//!
//! ```toml
//! [closure]
//! library = "libglm.so"
//! [closure.params]
//! mixing_length_dx = 1.0
//! ```
//!
//! Output fields: `mean_velocity` ⟨u⟩, `k`, `epsilon`, `nu_t` (ν_t is diagnostic: the GLM does not
//! add it to the viscous operator). See also: `eddy_viscosity` (same mixing length).

use tsph_sdk::prelude::*;

/// Parameters.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(default)]
pub struct Params {
    /// L_m (m); used when > 0.
    pub mixing_length: f64,
    /// L_m / Δx, used when `mixing_length` is 0.
    pub mixing_length_dx: f64,
    /// C1.
    pub c1: f64,
    /// C2.
    pub c2: f64,
    /// C0 (0: consistency value).
    pub c0: f64,
    /// C_μ.
    pub c_mu: f64,
    /// Stochastic term on/off.
    pub noise: bool,
    /// Gradient operator.
    pub gradient: String,
    /// "none" or "van_driest".
    pub wall: String,
    /// von Kármán constant.
    pub kappa: f64,
    /// van Driest's A⁺.
    pub a_plus: f64,
    /// Friction velocity (m/s) for y⁺.
    pub u_tau: f64,
}

impl Default for Params {
    fn default() -> Self {
        Params {
            mixing_length: 0.0,
            mixing_length_dx: 1.0,
            c1: 1.8,
            c2: 0.6,
            c0: 0.0,
            c_mu: 0.09,
            noise: true,
            gradient: "plain".into(),
            wall: "none".into(),
            kappa: 0.41,
            a_plus: 26.0,
            u_tau: 0.0,
        }
    }
}

/// Field indices.
const MEAN_V: usize = 0;
const K: usize = 1;
const EPS: usize = 2;
const NU_T: usize = 3;

/// The GLM closure.
pub struct Glm {
    lm2: f64,
    c1: f64,
    c2: f64,
    c0: f64,
    sqrt_cmu: f64,
    noise: bool,
    gradient: Gradient,
    wall: Option<tsph_sdk::eddy::WallMixingLength>,
}

impl Glm {
    /// L_m² at particle i (uniform, or the wall mixing length).
    #[inline(always)]
    fn lm2_at<D: Dim>(&self, i: &Particle<'_, D>) -> f64 {
        match &self.wall {
            None => self.lm2,
            Some(w) => w.at(i).powi(2),
        }
    }

    /// C0 in use.
    pub fn c0(&self) -> f64 {
        self.c0
    }
}

impl Closure for Glm {
    type Params = Params;
    const NAME: &'static str = "glm";
    const DESCRIPTION: &'static str = "Generalised Langevin model with mixing-length k and epsilon";
    const REFERENCE: &'static str =
        "Violeau, Piccon & Chabard (2002) eq. 2.10-2.11; Pope (1994) LIPM; PHYSICS.md 2.2";
    const HAS_PRE: bool = true;
    const HAS_POST: bool = true;
    const HAS_STEP: bool = true;

    fn param_docs() -> Vec<ParamDoc> {
        vec![
            ParamDoc::new(
                "mixing_length",
                "m",
                "mixing length L_m in metres (used when > 0)",
            ),
            ParamDoc::new(
                "mixing_length_dx",
                "-",
                "L_m in units of the particle spacing (used when mixing_length = 0)",
            ),
            ParamDoc::new("c1", "-", "return-to-isotropy constant C1"),
            ParamDoc::new("c2", "-", "rapid-distortion constant C2"),
            ParamDoc::new(
                "c0",
                "-",
                "Kolmogorov constant C0; 0 = consistency value (2/d)(C1-1+C2)",
            ),
            ParamDoc::new("c_mu", "-", "C_mu"),
            ParamDoc::new("noise", "-", "include the stochastic term"),
            ParamDoc::new(
                "gradient",
                "-",
                "\"plain\" or \"corrected\" gradient of the mean velocity",
            ),
        ]
        .into_iter()
        .chain(tsph_sdk::eddy::WallMixingLength::param_docs())
        .collect()
    }

    fn new(p: Params, scene: &Scene) -> Result<Self, String> {
        let lm = tsph_sdk::mixing_length(p.mixing_length, p.mixing_length_dx, scene.dx)?;
        for (k, v) in [("c1", p.c1), ("c2", p.c2), ("c0", p.c0), ("c_mu", p.c_mu)] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!("{k} must be finite and >= 0, got {v}"));
            }
        }
        if p.c_mu == 0.0 {
            return Err("c_mu must be > 0".into());
        }
        let d = scene.dim.max(2) as f64;
        let c0 = if p.c0 > 0.0 {
            p.c0
        } else {
            2.0 / d * (p.c1 - 1.0 + p.c2)
        };
        if !(c0 > 0.0) {
            return Err(format!(
                "the consistency value of c0, (2/d)(c1 - 1 + c2) = {c0}, is not positive: set c0"
            ));
        }
        let gradient = match p.gradient.as_str() {
            "plain" => Gradient::Plain,
            "corrected" => Gradient::Corrected,
            g => {
                return Err(format!(
                    "gradient must be \"plain\" or \"corrected\", got \"{g}\""
                ))
            }
        };
        let wall =
            tsph_sdk::eddy::WallMixingLength::new(&p.wall, p.kappa, p.a_plus, p.u_tau, lm, scene)?;
        Ok(Glm {
            wall,
            lm2: lm * lm,
            c1: p.c1,
            c2: p.c2,
            c0,
            sqrt_cmu: p.c_mu.sqrt(),
            noise: p.noise,
            gradient,
        })
    }

    fn spec(&self) -> Spec {
        Spec {
            needs: Needs {
                velocity_gradient: self.gradient,
                smoothed_velocity: true,
                smoothed_velocity_gradient: true,
                wall_distance: self.wall.is_some(),
                ..Needs::default()
            },
            fields: vec![
                FieldDecl::computed("mean_velocity", FieldKind::Vector, "m/s"),
                FieldDecl::computed("k", FieldKind::Scalar, "m^2/s^2"),
                FieldDecl::computed("epsilon", FieldKind::Scalar, "m^2/s^3"),
                FieldDecl::computed("nu_t", FieldKind::Scalar, "m^2/s"),
            ],
            ..Spec::default()
        }
    }

    #[inline(always)]
    fn pre<D: Dim>(&self, i: &Particle<'_, D>, out: &mut Out<D>) {
        let g = i.grad_smoothed_v();
        let s = g.sym();
        let s_norm = (2.0 * s.ddot(&s)).sqrt();
        let nu_t = self.lm2_at(i) * s_norm;
        out.set_vec(MEAN_V, i.smoothed_v());
        out.set(NU_T, nu_t);
        out.set(EPS, nu_t * s_norm * s_norm);
        out.set(K, nu_t * s_norm / self.sqrt_cmu);
    }

    #[inline(always)]
    fn post<D: Dim>(&self, i: &Particle<'_, D>, out: &mut Out<D>) {
        let g = i.grad_smoothed_v();
        let s = g.sym();
        let s_norm = (2.0 * s.ddot(&s)).sqrt();
        if s_norm == 0.0 {
            return;
        }
        let u_fluct = i.vel() - i.smoothed_v();
        // ε/k = sqrt(C_μ)|S| in local equilibrium.
        let eps_over_k = self.sqrt_cmu * s_norm;
        out.acc += u_fluct * (-0.5 * self.c1 * eps_over_k) + g.apply(u_fluct) * self.c2;
    }

    /// The Wiener increment, once per step of length dt: Δu = sqrt(C0 ε dt) ξ. Applied after the
    /// step (not as an acceleration, which kick–drift–kick spreads over two steps of possibly
    /// different length), so its variance is C0 ε dt for any step sequence, output landings
    /// included.
    #[inline(always)]
    fn step<D: Dim>(&self, i: &Particle<'_, D>, out: &mut Out<D>) {
        let dt = i.dt();
        if !self.noise || dt <= 0.0 {
            return;
        }
        let s = i.grad_smoothed_v().sym();
        let s_norm = (2.0 * s.ddot(&s)).sqrt();
        let eps = self.lm2_at(i) * s_norm * s_norm * s_norm;
        let amp = (self.c0 * eps * dt).sqrt();
        let mut xi = D::V::ZERO;
        for c in 0..D::D {
            xi.set(c, i.normal(c as u64));
        }
        out.acc += xi * amp;
    }
}

tsph_sdk::export_closure!(Glm);

#[cfg(test)]
mod tests {
    use super::*;
    use tsph_sdk::glam::{DMat2, DVec2};
    use tsph_sdk::testkit::{run_phase, Inputs};
    use tsph_sdk::{phase, D2};

    fn scene() -> String {
        serde_json::to_string(&Scene {
            dim: 2,
            dx: 0.02,
            h: 0.02,
            ..Scene::default()
        })
        .unwrap()
    }

    /// No strain: ν_t = k = ε = 0 and the closure adds no acceleration, even with fluctuations.
    #[test]
    fn zero_strain_adds_nothing() {
        let obj = tsph_sdk::create::<Glm>("", &scene()).unwrap();
        let n = 100;
        let mut inp = Inputs::<D2>::new(n);
        inp.vel = (0..n).map(|k| DVec2::new(k as f64 * 0.01, -0.3)).collect();
        inp.smoothed_v = vec![DVec2::new(0.2, 0.1); n];
        inp.grad_smoothed_v = vec![DMat2::ZERO; n];
        inp.grad_v = vec![DMat2::ZERO; n];
        let pre = run_phase(&obj, &inp, phase::PRE).unwrap();
        assert!(pre.fields[NU_T]
            .iter()
            .chain(&pre.fields[K])
            .chain(&pre.fields[EPS])
            .all(|&x| x == 0.0));
        inp.fields = pre.fields;
        let post = run_phase(&obj, &inp, phase::POST).unwrap();
        assert!(post.acc.iter().all(|a| *a == DVec2::ZERO));
    }

    /// The noise (step phase) has mean 0 and variance C0 ε dt per component, within 5 standard
    /// errors over 40 000 particles, for the dt of the step just taken. Catches: the variance
    /// scaled by 1/dt (an acceleration) or by a stale dt, correlated components.
    #[test]
    fn noise_has_zero_mean_and_variance_c0_eps_dt() {
        let obj = tsph_sdk::create::<Glm>("mixing_length_dx = 0\nmixing_length = 0.05", &scene())
            .unwrap();
        let n = 40_000;
        let mut inp = Inputs::<D2>::new(n);
        // A pure shear of the mean field, |S| = sqrt(2 S:S) = 2.
        let g = DMat2::from_cols(DVec2::new(0.0, 0.0), DVec2::new(2.0, 0.0));
        inp.grad_smoothed_v = vec![g; n];
        inp.grad_v = vec![g; n];
        inp.smoothed_v = vec![DVec2::new(0.5, 0.0); n];
        inp.vel = inp.smoothed_v.clone();
        inp.info.dt = 2e-3;
        let post = run_phase(&obj, &inp, phase::STEP).unwrap();
        let s_norm: f64 = 2.0;
        let eps = 0.05f64.powi(2) * s_norm.powi(3);
        let c0 = 2.0 / 2.0 * (1.8 - 1.0 + 0.6);
        let var_exact = c0 * eps * inp.info.dt;
        for c in 0..2 {
            let xs: Vec<f64> = post.acc.iter().map(|a| a[c]).collect();
            let mean = xs.iter().sum::<f64>() / n as f64;
            let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
            let se_mean = (var_exact / n as f64).sqrt();
            assert!(
                mean.abs() < 5.0 * se_mean,
                "component {c}: mean {mean}, standard error {se_mean}"
            );
            let se_var = var_exact * (2.0 / n as f64).sqrt();
            assert!(
                (var - var_exact).abs() < 5.0 * se_var,
                "component {c}: variance {var} vs {var_exact}"
            );
        }
        // Components and particles are uncorrelated: the sample correlation of x and y is small.
        let cov: f64 = post.acc.iter().map(|a| a.x * a.y).sum::<f64>() / n as f64;
        assert!(
            cov.abs() / var_exact < 5.0 / (n as f64).sqrt(),
            "x-y correlation {}",
            cov / var_exact
        );
    }

    /// The drift is exactly −½C1(ε/k)u' + C2 (∇⟨u⟩)·u' for a fluctuation with a component along
    /// the shear's active direction (u'_y under ∂⟨u⟩/∂y = 1, so ∇⟨u⟩·u' ≠ 0): |S| = 1,
    /// ε/k = √C_μ = 0.3, a = −0.27 u' + 0.6 (u'_y, 0). Catches: the C2 term dropped, its sign
    /// flipped or the gradient transposed (each moves a by ≥ 0.06 against a tolerance of 1e-15);
    /// the relaxation alone still holds, a'·u' < 0 along the neutral direction.
    #[test]
    fn drift_is_return_to_isotropy_plus_rapid_distortion() {
        let obj = tsph_sdk::create::<Glm>("noise = false", &scene()).unwrap();
        let mut inp = Inputs::<D2>::new(2);
        // g[a][b] = ∂⟨u⟩_a/∂x_b: ∂⟨u⟩_x/∂y = 1.
        let g = DMat2::from_cols(DVec2::new(0.0, 0.0), DVec2::new(1.0, 0.0));
        inp.grad_smoothed_v = vec![g; 2];
        inp.grad_v = vec![g; 2];
        inp.smoothed_v = vec![DVec2::new(0.2, -0.1); 2];
        let u_prime = [DVec2::new(0.03, 0.1), DVec2::new(0.1, 0.0)];
        inp.vel = u_prime.iter().map(|u| *u + inp.smoothed_v[0]).collect();
        let post = run_phase(&obj, &inp, phase::POST).unwrap();
        for (k, up) in u_prime.iter().enumerate() {
            let expect = *up * (-0.5 * 1.8 * 0.3) + DVec2::new(0.6 * up.y, 0.0);
            assert!(
                (post.acc[k] - expect).length() < 1e-15,
                "u' = {up}: a = {}, expected {expect}",
                post.acc[k]
            );
        }
        assert!(post.acc[1].dot(u_prime[1]) < 0.0);
    }

    #[test]
    fn c0_default_follows_the_consistency_relation() {
        let s3 = Scene {
            dim: 3,
            dx: 0.1,
            ..Scene::default()
        };
        let g = Glm::new(Params::default(), &s3).unwrap();
        assert!((g.c0() - 2.0 / 3.0 * (1.8 - 1.0 + 0.6)).abs() < 1e-15);
    }

    /// The SDK's conformance kit: Galilean invariance (u' and ∇⟨u⟩ do not change with the
    /// frame), the same bits however the host chunks, no effect without strain; and the measured
    /// statement of the header: the GLM does not conserve momentum (|Σ m a| / Σ m|a| is O(1)).
    #[test]
    fn conformance_and_momentum() {
        use tsph_sdk::conformance as cf;
        let obj = tsph_sdk::create::<Glm>("noise = false", &cf::scene_json::<D2>(12)).unwrap();
        let cloud = cf::cloud::<D2>(12, 7);
        assert!(cf::galilean(&obj, &cloud).unwrap() < 1e-12);
        assert!(cf::chunking(&obj, &cloud).unwrap());
        assert_eq!(cf::zero_strain(&obj, &cloud).unwrap(), 0.0);
        let p = cf::pair_momentum(&obj, &cloud).unwrap();
        assert!(p > 1e-3, "GLM drift conserves momentum after all? {p}");
    }
}
