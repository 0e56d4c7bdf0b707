//! δ-LES-SPH: SPH read as a Lagrangian LES filter, in the quasi-Lagrangian form of Antuono,
//! Marrone, Di Mascio & Colagrossi (2021), after Di Mascio et al. (2017).
//!
//! ```text
//! dr_i/dt = u_i + δu_i                                                          (2021 eq. 2.1)
//! dρ_i/dt = host continuity  + Σ_j [(ρ_jδu_j + ρ_iδu_i) − ρ_i(δu_j − δu_i)]·∇_iW_ij V_j
//!                            + Σ_j δ_ij ψ_ij·∇_iW_ij V_j                         (∇·(ρδu) − ρ∇·δu; C2)
//! du_i/dt = host pressure    + (ρ0/ρ_i) K Σ_j α_ij π_ij ∇_iW_ij V_j                (K = 2(d + 2))
//!           + (ρ0/ρ_i) Σ_j [u_j(δu_j·∇_iW) + u_i(δu_i·∇_iW) − u_i(δu_j − δu_i)·∇_iW] V_j
//!                                                                  (∇·(u⊗δu) − u∇·δu, the ALE terms)
//! π_ij = u_ij·x_ij/(r² + η²),  α_ij = ν + 2ν_t,iν_t,j/(ν_t,i + ν_t,j),  δ_ij = 2ν_δ,iν_δ,j/(ν_δ,i + ν_δ,j)
//! ν_t = (C_S ℓ)²|D|,  ν_δ = (C_δ ℓ)²|D|,  |D| = sqrt(2 D:D)                        (2017 eqs. 47, 52)
//! ψ_ij·∇_iW = −2F [(ρ_j − ρ_i) + ½(∇ρ_i + ∇ρ_j)·x_ij]      (Antuono et al. 2010, renormalised ∇ρ)
//! δu_i = −ζ U_max (2h) Σ_j [1 + R (W_ij/W(Δx))ⁿ] ∇_iW_ij V_j,  |δu_i| ≤ U_max/2,  R = 0.2, n = 4
//!                                                           (Sun et al. 2017, 2018; U_max = max_j |u_j|)
//! tensile control: for p_i < 0 the pressure pair term uses p_j − p_i (Sun et al. 2018)
//! ```
//! (PHYSICS §2.5, PHYSICS-NEXT §2.) The host keeps its continuity `Σ m_j u_ij·∇W`, its symmetric
//! pressure gradient, the EOS and the integration; the closure replaces δ-SPH, the viscous
//! operator and shifting (`Spec::host_terms`) and adds the terms above. δu is computed in pair
//! stage 0 and capped there (`pair_done`); stage 1 reads the neighbours' δu_j, ν_t,j and ν_δ,j,
//! each from particle j (a public implementation read the destination's |D| for j, which turns
//! the harmonic means into ν_t,i: not ported).
//!
//! Choices on the open points (PHYSICS §2.5; the paper's own text was not available here):
//! - ℓ = Δx (`ell_dx = 1`) with C_S = 0.12, C_δ = 6, as in Prathiksh's runs; Meringolo et al.
//!   (2019) write C_δ = 1.5 with ℓ = 2h, which gives the same C_δℓ at h = 2Δx but a 16× larger ν_t
//!   with C_S = 0.12. Both are one parameter change away (`ell_dx`, `c_s`, `c_delta`).
//! - The shifting prefactor is Sun's `Ma (2h) c0 = U_max 2h` with the kernel's h (not ℓ), as the
//!   host's own shifting; U_max is the current maximum speed (a host reduction).
//! - ψ keeps the factor 2 of Antuono et al. (2010) (Prathiksh's code omits it).
//! - The prefactor ρ0/ρ_i multiplies the viscous term and both ALE parts, as Antuono writes it
//!   (DualSPHysics omits it on `−u∇·δu`; it is ≈ 1 at Ma 0.1).
//! - The viscous operator is the paper's MCG form by default. With the quintic at h = Δx that form
//!   is 17 % weak (tests/terms.rs), which shows where viscosity sets the flow: at Re 100 on the
//!   2D Taylor–Green vortex and, most, between walls, where laminar start-up Poiseuille flow at
//!   t = 0.25 comes out 9.3 % off in velocity against the host's Morris form's 0.5 %
//!   (tests/walls.rs). MCG also needs a third of Morris's viscous step (`dt_viscous`, see
//!   `dt_max`): past it the run gains energy instead of blowing up. `viscosity = "morris"` takes the Morris, Fox & Zhu form with the same
//!   coefficient α_ij, `Σ_j α_ij (V_j + m_j/ρ_i) u_ij r²F/(r² + η²)` (the host's own form with
//!   ν_i = ν_j = α_ij, so without the MCG term's ρ0/ρ_i): recommended at h = Δx and with walls.
//! - The tensile control acts on the host's symmetric pressure form: for p_i < 0 it adds
//!   `2 m_j p_i/ρ_i² ∇W`, turning `p_i/ρ_i² + p_j/ρ_j²` into `−p_i/ρ_i² + p_j/ρ_j²`. It breaks the
//!   exact momentum conservation of the symmetric form (as in the paper); `tensile_control =
//!   false` restores it.
//!
//! References: A. Di Mascio, M. Antuono, A. Colagrossi, S. Marrone (2017), Phys. Fluids
//! 29:035102; M. Antuono, S. Marrone, A. Di Mascio, A. Colagrossi (2021), Phys. Fluids
//! 33:015102; P.N. Sun, A. Colagrossi, S. Marrone, A.M. Zhang (2017), CMAME 315:25; P.N. Sun et
//! al. (2018), CPC 224:63; M. Antuono, A. Colagrossi, S. Marrone (2010), CPC 181:532.
//!
//! | key               | default     | unit | meaning                                                |
//! |-------------------|-------------|------|--------------------------------------------------------|
//! | `c_s`             | 0.12        | -    | Smagorinsky constant C_S of ν_t                          |
//! | `c_delta`         | 6.0         | -    | constant C_δ of the density diffusivity ν_δ              |
//! | `ell_dx`          | 1.0         | -    | ℓ / Δx                                                  |
//! | `shifting`        | 1.0         | -    | ζ, factor on Sun et al.'s δu (0: no shifting, no ALE terms) |
//! | `tensile_control` | true        | -    | p_j − p_i for p_i < 0                                    |
//! | `gradient`        | "corrected" | -    | ∇u (and so ∇ρ) operator: "corrected" or "plain"          |
//! | `dt_diffusion`    | 0.125       | -    | C of the density-diffusion time-step bound C h²/ν_δ (0: none) |
//! | `dt_viscous`      | 0.125/3     | -    | C of the MCG operator's time-step bound C h²/(ν + ν_t) (0: none) |
//! | `viscosity`       | "mcg"       | -    | viscous operator: "mcg" (the paper's) or "morris"          |
//!
//! ```toml
//! [sph]
//! density = "continuity"
//! [closure]
//! name = "delta_les"
//! [closure.params]
//! c_s = 0.12
//! c_delta = 6.0
//! ```
//!
//! Output fields: `shift_velocity` (δu), `nu_delta` (ν_δ), `speed` (|u|, for U_max).
//! See also: `sps` (the stress-divergence LES), `msph` (transport velocity).

use tsph_sdk::prelude::*;

/// Parameters.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(default)]
pub struct Params {
    /// C_S.
    pub c_s: f64,
    /// C_δ.
    pub c_delta: f64,
    /// ℓ / Δx.
    pub ell_dx: f64,
    /// Factor on the δ⁺ shifting.
    pub shifting: f64,
    /// p_j − p_i for p_i < 0.
    pub tensile_control: bool,
    /// "corrected" or "plain".
    pub gradient: String,
    /// C of the time-step bound `dt ≤ C h²/ν_δ,max` (0: no bound).
    pub dt_diffusion: f64,
    /// C of the MCG operator's time-step bound `dt ≤ C h²/(ν + ν_t)` (0: none).
    pub dt_viscous: f64,
    /// Viscous operator: "mcg" (Monaghan–Cleary–Gingold, the paper's) or "morris".
    pub viscosity: String,
}

impl Default for Params {
    fn default() -> Self {
        Params {
            c_s: 0.12,
            c_delta: 6.0,
            ell_dx: 1.0,
            shifting: 1.0,
            tensile_control: true,
            gradient: "corrected".into(),
            dt_diffusion: 0.125,
            dt_viscous: 0.125 / 3.0,
            viscosity: "mcg".into(),
        }
    }
}

const DU: usize = 0;
const NU_D: usize = 1;
const SPEED: usize = 2;

/// The δ-LES-SPH closure.
pub struct DeltaLes {
    cs_l2: f64,
    cd_l2: f64,
    zeta_2h: f64,
    inv_wdx: f64,
    nu: f64,
    rho0: f64,
    k: f64,
    eta2: f64,
    dt_h2: f64,
    /// `dt_viscous h²` with the MCG operator, 0 with Morris's (the host's bound covers it).
    dt_visc_h2: f64,
    tensile: bool,
    gradient: Gradient,
    /// The Morris form instead of MCG.
    morris: bool,
}

/// `2ab/(a + b)`, 0 when both are 0.
#[inline(always)]
fn harmonic(a: f64, b: f64) -> f64 {
    let s = a + b;
    if s > 0.0 {
        2.0 * a * b / s
    } else {
        0.0
    }
}

impl DeltaLes {
    /// Stage 0: the δ⁺ shifting sum `Σ_j [1 + R (W_ij/W(Δx))⁴] ∇W V_j`.
    #[inline(always)]
    fn shifting_sum<D: Dim>(&self, j: &Particle<'_, D>, pair: &Pair<D>, out: &mut Out<D>) {
        let q = pair.w * self.inv_wdx;
        let q2 = q * q;
        out.add_vec(DU, pair.grad_w() * (j.volume() * (1.0 + 0.2 * q2 * q2)));
    }

    /// Stage 1: viscous, density-diffusion and ALE terms, and the tensile control.
    #[inline(always)]
    fn terms<D: Dim>(
        &self,
        i: &Particle<'_, D>,
        j: &Particle<'_, D>,
        pair: &Pair<D>,
        out: &mut Out<D>,
    ) {
        let gw = pair.grad_w();
        let vj = j.volume();
        let (rhoi, rhoj) = (i.rho(), j.rho());
        let c = self.rho0 / rhoi * vj;
        // Viscous, with the harmonic mean of the eddy part: MCG or Morris.
        let alpha = self.nu + harmonic(i.nu_t(), j.nu_t());
        let r2 = pair.r * pair.r;
        let mut a = if self.morris {
            let w = vj + j.mass() / rhoi;
            pair.dv * (alpha * w * r2 * pair.f / (r2 + self.eta2))
        } else {
            let pi = pair.dv.dot_(pair.dx) / (r2 + self.eta2);
            gw * (c * self.k * alpha * pi)
        };
        // Density diffusion with ν_δ's harmonic mean.
        let dij = harmonic(i.field(NU_D), j.field(NU_D));
        if dij > 0.0 {
            let diff = (rhoj - rhoi) + 0.5 * (i.grad_rho() + j.grad_rho()).dot_(pair.dx);
            out.drho += dij * vj * (-2.0 * pair.f) * diff;
        }
        if self.zeta_2h > 0.0 {
            let (dui, duj) = (i.field_vec(DU), j.field_vec(DU));
            let (gi, gj) = (dui.dot_(gw), duj.dot_(gw));
            let div = gj - gi;
            out.drho += vj * (rhoj * gj + rhoi * gi - rhoi * div);
            a += (j.vel() * gj + i.vel() * gi - i.vel() * div) * c;
        }
        if self.tensile && i.p() < 0.0 {
            a += gw * (2.0 * j.mass() * i.p() / (rhoi * rhoi));
        }
        out.acc += a;
    }
}

impl Closure for DeltaLes {
    type Params = Params;
    const NAME: &'static str = "delta_les";
    const DESCRIPTION: &'static str =
        "delta-LES-SPH: Smagorinsky viscosity and density diffusivity, delta+ shifting, ALE terms";
    const REFERENCE: &'static str =
        "Antuono, Marrone, Di Mascio & Colagrossi (2021) Phys. Fluids 33:015102; Di Mascio et al. (2017) Phys. Fluids 29:035102";
    const HAS_PRE: bool = true;
    const HAS_PAIR: bool = true;
    const HAS_DT: bool = true;

    fn param_docs() -> Vec<ParamDoc> {
        vec![
            ParamDoc::new(
                "c_s",
                "-",
                "Smagorinsky constant C_S of nu_t = (C_S l)^2 |D|",
            ),
            ParamDoc::new(
                "c_delta",
                "-",
                "C_delta of the density diffusivity (C_delta l)^2 |D|",
            ),
            ParamDoc::new("ell_dx", "-", "length l in units of the particle spacing"),
            ParamDoc::new(
                "shifting",
                "-",
                "factor on the delta+ shifting (0: no shifting, no ALE terms)",
            ),
            ParamDoc::new(
                "tensile_control",
                "-",
                "p_j - p_i in the pressure term where p_i < 0",
            ),
            ParamDoc::new(
                "gradient",
                "-",
                "velocity (and density) gradient: \"corrected\" or \"plain\"",
            ),
            ParamDoc::new(
                "dt_diffusion",
                "-",
                "C of the density-diffusion time-step bound C h^2/nu_delta (0: none)",
            ),
            ParamDoc::new(
                "dt_viscous",
                "-",
                "C of the MCG operator's time-step bound C h^2/(nu + nu_t) (0: none)",
            ),
            ParamDoc::new(
                "viscosity",
                "-",
                "viscous operator: \"mcg\" (Monaghan-Cleary-Gingold, the paper's) or \"morris\"",
            ),
        ]
    }

    fn new(p: Params, scene: &Scene) -> Result<Self, String> {
        for (k, v) in [
            ("c_s", p.c_s),
            ("c_delta", p.c_delta),
            ("ell_dx", p.ell_dx),
            ("shifting", p.shifting),
            ("dt_diffusion", p.dt_diffusion),
            ("dt_viscous", p.dt_viscous),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!("{k} must be finite and >= 0, got {v}"));
            }
        }
        let gradient = match p.gradient.as_str() {
            "plain" => Gradient::Plain,
            "corrected" => Gradient::Corrected,
            g => {
                return Err(format!(
                    "gradient must be \"corrected\" or \"plain\", got \"{g}\""
                ))
            }
        };
        let morris = match p.viscosity.as_str() {
            "mcg" => false,
            "morris" => true,
            v => {
                return Err(format!(
                    "viscosity must be \"mcg\" or \"morris\", got \"{v}\""
                ))
            }
        };
        if scene.density != tsph_sdk::DensityMode::Continuity {
            return Err(
                "delta_les evolves the density: it needs sph.density = \"continuity\"".into(),
            );
        }
        if !(scene.w_dx > 0.0) {
            return Err(format!("the host's W(dx) must be > 0, got {}", scene.w_dx));
        }
        let ell = p.ell_dx * scene.dx;
        Ok(DeltaLes {
            cs_l2: (p.c_s * ell).powi(2),
            cd_l2: (p.c_delta * ell).powi(2),
            zeta_2h: p.shifting * 2.0 * scene.h,
            inv_wdx: 1.0 / scene.w_dx,
            nu: scene.nu,
            rho0: scene.rho0,
            k: 2.0 * (scene.dim as f64 + 2.0),
            eta2: 0.01 * scene.h * scene.h,
            dt_h2: p.dt_diffusion * scene.h * scene.h,
            dt_visc_h2: if morris {
                0.0
            } else {
                p.dt_viscous * scene.h * scene.h
            },
            tensile: p.tensile_control,
            gradient,
            morris,
        })
    }

    fn spec(&self) -> Spec {
        Spec {
            needs: Needs {
                velocity_gradient: self.gradient,
                density_gradient: true,
                ..Needs::default()
            },
            fields: vec![
                FieldDecl::computed("shift_velocity", FieldKind::Vector, "m/s"),
                FieldDecl::computed("nu_delta", FieldKind::Scalar, "m2/s"),
                FieldDecl::computed("speed", FieldKind::Scalar, "m/s"),
            ],
            eddy_viscosity: true,
            apply_eddy_viscosity: false,
            host_terms: HostTerms {
                density_diffusion: false,
                viscosity: false,
                shifting: false,
                ..HostTerms::default()
            },
            pair_stages: 2,
            reductions: vec![Reduction {
                field: SPEED,
                op: ReduceOp::Max,
            }],
            ..Spec::default()
        }
    }

    #[inline(always)]
    fn pre<D: Dim>(&self, i: &Particle<'_, D>, out: &mut Out<D>) {
        let d = i.strain_norm();
        out.nu_t = self.cs_l2 * d;
        out.set(NU_D, self.cd_l2 * d);
        out.set(SPEED, i.vel().norm());
        out.set_vec(DU, D::V::ZERO);
    }

    #[inline(always)]
    fn pair<D: Dim>(
        &self,
        i: &Particle<'_, D>,
        j: &Particle<'_, D>,
        pair: &Pair<D>,
        out: &mut Out<D>,
    ) {
        if i.stage() == 0 {
            if self.zeta_2h > 0.0 {
                self.shifting_sum(j, pair, out);
            }
        } else {
            self.terms(i, j, pair, out);
        }
    }

    #[inline(always)]
    fn pair_done<D: Dim>(&self, i: &Particle<'_, D>, out: &mut Out<D>) {
        if i.stage() == 0 && self.zeta_2h > 0.0 {
            let u_max = i.reduction(0);
            let du = out.get_vec(DU) * (-self.zeta_2h * u_max);
            let cap = 0.5 * u_max;
            let l = du.norm();
            let du = if l > cap { du * (cap / l) } else { du };
            out.set_vec(DU, du);
            out.shift += du;
        }
    }

    /// Diffusive bounds: of the density diffusivity, `C h²/ν_δ` with C = `dt_diffusion` (0.125,
    /// the host's viscous factor), and with the MCG operator of the viscosity, `C h²/(ν + ν_t)`
    /// with C = `dt_viscous`. The host's own viscous bound, `0.125 h²/(ν + ν_t,max)` from the
    /// reported ν_t, is the one for Morris's operator; MCG's is a third of it, because that form
    /// tends to ν(∇²u + 2∇(∇·u)) and its longitudinal modes decay at 3νk². Measured on the
    /// Poiseuille start-up (20 across, `les-viscosity/poiseuille2d-dt`): the host's MCG form
    /// runs stable up to about 0.09 h²/ν and Morris's up to about 0.3; above its limit the MCG
    /// run does not blow up but gains energy (velocity L2 35 % at 0.125 against 9.1 % at
    /// 0.09 and below).
    #[inline(always)]
    fn dt_max<D: Dim>(&self, i: &Particle<'_, D>) -> f64 {
        let nd = i.field(NU_D);
        let diffusion = if nd > 0.0 && self.dt_h2 > 0.0 {
            self.dt_h2 / nd
        } else {
            f64::INFINITY
        };
        let nu = self.nu + i.nu_t();
        if nu > 0.0 && self.dt_visc_h2 > 0.0 {
            diffusion.min(self.dt_visc_h2 / nu)
        } else {
            diffusion
        }
    }
}

tsph_sdk::export_closure!(DeltaLes);

#[cfg(test)]
mod tests;
