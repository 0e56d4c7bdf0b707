//! Standard k–ε (Launder & Spalding 1974) in the SPH form of Violeau & Issa (2007), PHYSICS.md
//! §2.8 and PHYSICS-NEXT.md §6, with log-law wall functions for the first fluid layer:
//!
//! ```text
//! ν_t = C_μ k²/ε,   P = 2 ν_t S:S   (not the thesis's dimensionally wrong C_d|S|, PHYSICS §2.8)
//! dk_i/dt = P_i − ε_i + Σ_j V_j (D_k,i + D_k,j)(k_i − k_j) F_ij r²/(r² + η²),   D_k = ν + ν_t/σ_k
//! dε_i/dt = (ε_i/k_i)(C_ε1 P_i − C_ε2 ε_i) + Σ_j V_j (D_ε,i + D_ε,j)(ε_i − ε_j) F_ij r²/(r² + η²)
//! momentum: the host's viscous operator with ν + ν_t (the ⅔∇k part is left out, as GPUSPH)
//! ```
//!
//! Wall neighbours take no part in the k and ε sums (∂k/∂n = ∂ε/∂n = 0 at the wall). With
//! `wall_function = true` (scenes with walls; use `[walls] slip = "free_slip"`, the wall shear
//! comes from here) a fluid particle closer to the wall than Δx (the first layer, at y_p) has,
//! with u_k = C_μ^{1/4} k^{1/2} (GPUSPH theory guide; SPHinXsys udf k–ε, PHYSICS-NEXT §6):
//!
//! ```text
//! u* = κ U_p / ln(E y_p u_k/ν)          (log law; U_p the speed along the wall)
//! a_i += −(u_k u*/Δx) U_p/|U_p|         (the wall stress ρ u_k u* spread over the layer)
//! P_i = u_k u* · u*/(κ y_p),   ε_i = u_k³/(κ y_p)   (ε set after each step, not transported)
//! ```
//!
//! Floors k ≥ `k_min`, ε ≥ `eps_min` after each step; the time step is bounded by 0.1 k/ε (the
//! explicit source's stiffness). Initial state (`init`): k = `k0`, ε = `eps0`, or with
//! `equilibrium = true` the log-layer equilibrium k = u_τ²/√C_μ, ε = u_τ³/(κ max(y, Δx/2))
//! (GPUSPH's TurbulentPoiseuilleFlowSA, PHYSICS-NEXT §5.3).
//!
//! | key | default | unit | meaning |
//! |---|---|---|---|
//! | `c_mu`, `c_eps1`, `c_eps2` | 0.09, 1.44, 1.92 | - | model constants |
//! | `sigma_k`, `sigma_eps` | 1.0, 1.3 | - | turbulent Prandtl numbers |
//! | `kappa`, `e` | 0.41, 9.8 | - | log law U⁺ = ln(E y⁺)/κ (B = ln E/κ = 5.57) |
//! | `wall_function` | false | - | log-law wall functions on the first fluid layer (needs walls) |
//! | `k0`, `eps0` | 1e-4, 1e-4 | m²/s², m²/s³ | uniform initial values |
//! | `equilibrium` | false | - | start from the log-layer equilibrium with `u_tau` (needs walls) |
//! | `u_tau` | 0 | m/s | friction velocity of `equilibrium` |
//! | `k_min`, `eps_min` | 1e-12, 1e-12 | m²/s², m²/s³ | floors |
//!
//! ```toml
//! [closure]
//! name = "k_epsilon"
//! [closure.params]
//! wall_function = true
//! equilibrium = true
//! u_tau = 1.0
//! ```
//!
//! References: B.E. Launder & D.B. Spalding (1974) CMAME 3:269; D. Violeau & R. Issa (2007) IJNMF
//! 53:277–304; S. Shao (2006) IJNMF 50:597; GPUSPH theory guide (Leroy et al. 2014).

use tsph_sdk::prelude::*;

/// Parameters.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(default)]
pub struct Params {
    /// C_μ.
    pub c_mu: f64,
    /// C_ε1.
    pub c_eps1: f64,
    /// C_ε2.
    pub c_eps2: f64,
    /// σ_k.
    pub sigma_k: f64,
    /// σ_ε.
    pub sigma_eps: f64,
    /// κ.
    pub kappa: f64,
    /// E of the log law.
    pub e: f64,
    /// Wall functions on the first layer.
    pub wall_function: bool,
    /// Initial k.
    pub k0: f64,
    /// Initial ε.
    pub eps0: f64,
    /// Start from the log-layer equilibrium.
    pub equilibrium: bool,
    /// u_τ of the equilibrium start.
    pub u_tau: f64,
    /// Floor of k.
    pub k_min: f64,
    /// Floor of ε.
    pub eps_min: f64,
}

impl Default for Params {
    fn default() -> Self {
        Params {
            c_mu: 0.09,
            c_eps1: 1.44,
            c_eps2: 1.92,
            sigma_k: 1.0,
            sigma_eps: 1.3,
            kappa: 0.41,
            e: 9.8,
            wall_function: false,
            k0: 1e-4,
            eps0: 1e-4,
            equilibrium: false,
            u_tau: 0.0,
            k_min: 1e-12,
            eps_min: 1e-12,
        }
    }
}

const K: usize = 0;
const EPS: usize = 1;

/// The k–ε closure.
pub struct KEpsilon {
    p: Params,
    nu: f64,
    dx: f64,
    eta2: f64,
    walls: bool,
}

impl KEpsilon {
    #[inline(always)]
    fn nu_t(&self, k: f64, eps: f64) -> f64 {
        self.p.c_mu * k * k / eps.max(self.p.eps_min)
    }

    /// In the first fluid layer (wall function on): (y_p, u_k, u*, tangential unit vector).
    #[inline(always)]
    fn wall_layer<D: Dim>(&self, i: &Particle<'_, D>) -> Option<(f64, f64, f64, D::V)> {
        if !self.p.wall_function || i.is_wall() {
            return None;
        }
        let y = i.wall_distance();
        if !(y > 0.0 && y < self.dx) {
            return None;
        }
        let n = i.wall_normal();
        let v = i.vel();
        let vt = v - n * v.dot_(n);
        let up = vt.dot_(vt).sqrt();
        let k = i.field(K).max(self.p.k_min);
        let uk = self.p.c_mu.powf(0.25) * k.sqrt();
        // ln(E y⁺) ≥ 1: below the log layer the formula has no meaning; the floor keeps u* finite.
        let lg = (self.p.e * y * uk / self.nu).ln().max(1.0);
        let ustar = self.p.kappa * up / lg;
        let t = if up > 0.0 {
            vt * (1.0 / up)
        } else {
            D::V::ZERO
        };
        Some((y, uk, ustar, t))
    }
}

impl Closure for KEpsilon {
    type Params = Params;
    const NAME: &'static str = "k_epsilon";
    const DESCRIPTION: &'static str =
        "Standard k-epsilon (nu_t = C_mu k^2/eps, P = 2 nu_t S:S) with log-law wall functions";
    const REFERENCE: &'static str =
        "Launder & Spalding (1974); Violeau & Issa (2007) IJNMF 53:277; PHYSICS.md 2.8";
    const HAS_PRE: bool = true;
    const HAS_PAIR: bool = true;
    const HAS_DT: bool = true;
    const HAS_STEP: bool = true;
    const HAS_INIT: bool = true;

    fn param_docs() -> Vec<ParamDoc> {
        vec![
            ParamDoc::new("c_mu", "-", "C_mu"),
            ParamDoc::new("c_eps1", "-", "C_eps1"),
            ParamDoc::new("c_eps2", "-", "C_eps2"),
            ParamDoc::new("sigma_k", "-", "turbulent Prandtl number of k"),
            ParamDoc::new("sigma_eps", "-", "turbulent Prandtl number of epsilon"),
            ParamDoc::new("kappa", "-", "von Karman constant of the wall function"),
            ParamDoc::new("e", "-", "E of the log law U+ = ln(E y+)/kappa"),
            ParamDoc::new("wall_function", "-", "log-law wall functions (needs walls)"),
            ParamDoc::new("k0", "m^2/s^2", "uniform initial k"),
            ParamDoc::new("eps0", "m^2/s^3", "uniform initial epsilon"),
            ParamDoc::new("equilibrium", "-", "start from the log-layer equilibrium"),
            ParamDoc::new("u_tau", "m/s", "friction velocity of the equilibrium start"),
            ParamDoc::new("k_min", "m^2/s^2", "floor of k"),
            ParamDoc::new("eps_min", "m^2/s^3", "floor of epsilon"),
        ]
    }

    fn new(p: Params, scene: &Scene) -> Result<Self, String> {
        let pos = [
            ("c_mu", p.c_mu),
            ("c_eps1", p.c_eps1),
            ("c_eps2", p.c_eps2),
            ("sigma_k", p.sigma_k),
            ("sigma_eps", p.sigma_eps),
            ("kappa", p.kappa),
            ("e", p.e),
            ("k0", p.k0),
            ("eps0", p.eps0),
            ("k_min", p.k_min),
            ("eps_min", p.eps_min),
        ];
        for (k, v) in pos {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("{k} must be finite and > 0, got {v}"));
            }
        }
        if (p.wall_function || p.equilibrium) && !scene.walls {
            return Err("wall_function and equilibrium need a scene with walls".into());
        }
        if p.equilibrium && !(p.u_tau.is_finite() && p.u_tau > 0.0) {
            return Err(format!("equilibrium needs u_tau > 0, got {}", p.u_tau));
        }
        if p.wall_function && !(scene.nu > 0.0) {
            return Err("wall_function needs a viscous fluid (finite flow.reynolds)".into());
        }
        Ok(KEpsilon {
            nu: scene.nu,
            dx: scene.dx,
            eta2: 0.01 * scene.h * scene.h,
            walls: p.wall_function || p.equilibrium,
            p,
        })
    }

    fn spec(&self) -> Spec {
        Spec {
            needs: Needs {
                velocity_gradient: Gradient::Plain,
                wall_distance: self.walls,
                ..Needs::default()
            },
            fields: vec![
                FieldDecl::integrated("k", FieldKind::Scalar, "m^2/s^2", self.p.k0),
                FieldDecl::integrated("epsilon", FieldKind::Scalar, "m^2/s^3", self.p.eps0),
            ],
            eddy_viscosity: true,
            ..Spec::default()
        }
    }

    fn init<D: Dim>(&self, i: &Particle<'_, D>, out: &mut Out<D>) {
        if !self.p.equilibrium || i.is_wall() {
            return;
        }
        let ut = self.p.u_tau;
        let y = i.wall_distance().max(0.5 * self.dx);
        out.set(K, ut * ut / self.p.c_mu.sqrt());
        out.set(EPS, ut.powi(3) / (self.p.kappa * y));
    }

    #[inline(always)]
    fn pre<D: Dim>(&self, i: &Particle<'_, D>, out: &mut Out<D>) {
        if i.is_wall() {
            out.nu_t = 0.0;
            return;
        }
        let (k, eps) = (
            i.field(K).max(self.p.k_min),
            i.field(EPS).max(self.p.eps_min),
        );
        let nu_t = self.nu_t(k, eps);
        out.nu_t = nu_t;
        let s = i.strain_rate();
        let mut prod = 2.0 * nu_t * s.ddot(&s);
        if let Some((y, uk, ustar, t)) = self.wall_layer(i) {
            // The wall stress on the layer and the log-law production in it.
            out.acc -= t * (uk * ustar / self.dx);
            prod = uk * ustar * ustar / (self.p.kappa * y);
        }
        out.add(K, prod - eps);
        out.add(EPS, eps / k * (self.p.c_eps1 * prod - self.p.c_eps2 * eps));
    }

    #[inline(always)]
    fn pair<D: Dim>(
        &self,
        i: &Particle<'_, D>,
        j: &Particle<'_, D>,
        pair: &Pair<D>,
        out: &mut Out<D>,
    ) {
        if i.is_wall() || j.is_wall() || pair.f == 0.0 {
            return;
        }
        let r2 = pair.r * pair.r;
        let lap = j.volume() * pair.f * r2 / (r2 + self.eta2);
        let (nti, ntj) = (i.nu_t(), j.nu_t());
        let dk = 2.0 * self.nu + (nti + ntj) / self.p.sigma_k;
        let de = 2.0 * self.nu + (nti + ntj) / self.p.sigma_eps;
        out.add(K, dk * (i.field(K) - j.field(K)) * lap);
        out.add(EPS, de * (i.field(EPS) - j.field(EPS)) * lap);
    }

    fn dt_max<D: Dim>(&self, i: &Particle<'_, D>) -> f64 {
        if i.is_wall() {
            return f64::INFINITY;
        }
        0.1 * i.field(K).max(self.p.k_min) / i.field(EPS).max(self.p.eps_min)
    }

    /// Floors, and the first layer's ε set to its log-law value.
    fn step<D: Dim>(&self, i: &Particle<'_, D>, out: &mut Out<D>) {
        let k = out.get(K).max(self.p.k_min);
        out.set(K, k);
        out.set(EPS, out.get(EPS).max(self.p.eps_min));
        if let Some((y, uk, _, _)) = self.wall_layer(i) {
            out.set(EPS, uk.powi(3) / (self.p.kappa * y));
        }
    }
}

tsph_sdk::export_closure!(KEpsilon);

#[cfg(test)]
mod tests;
