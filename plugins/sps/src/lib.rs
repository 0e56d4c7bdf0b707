//! Sub-particle-scale (SPS) LES stress for weakly compressible SPH: Smagorinsky as Dalrymple &
//! Rogers (2006) write it, with the WALE (Nicoud & Ducros 1999) and σ (Nicoud et al. 2011)
//! eddy viscosities as variants.
//!
//! ```text
//! du_i/dt |_SPS = Σ_j m_j (τ_i/ρ_i² + τ_j/ρ_j²)·∇_iW_ij        (τ·∇W)_α = τ_αβ ∂_βW   (D&R 2006 eq. 11; PHYSICS §2.4)
//! τ/ρ = ν_t (2S − ⅔ tr(S) I) − ⅔ k_I I                                               (D&R 2006 eq. 10)
//! k_I = C_I Δ² |S|²          (Smagorinsky: the Blin–Erlebacher isotropic term, Erlebacher et al. 1992)
//!     = C_I ν_t²/(C_s⁴ Δ²)   (WALE, σ: the same k–ν_t relation, so k_I vanishes where ν_t does)
//! Smagorinsky  ν_t = (C_s Δ)² |S|,  |S| = sqrt(2 S:S)                                 (D&R 2006 eq. 12)
//! WALE         ν_t = (C_w Δ)² (S^d:S^d)^{3/2} / ((S:S)^{5/2} + (S^d:S^d)^{5/4}),
//!              S^d = ½(g² + g²ᵀ) − ⅓ tr(g²) I,  g = ∇u                  (Nicoud & Ducros 1999 eq. 13)
//! σ-model      ν_t = (C_σ Δ)² σ3 (σ1 − σ2)(σ2 − σ3) / σ1²,  σ1 ≥ σ2 ≥ σ3 the singular values of g
//!                                                                     (Nicoud et al. 2011 eq. 14)
//! wall = "van_driest" (Smagorinsky only): C_sΔ → L = min(κ y (1 − exp(−y⁺/A⁺)), C_sΔ),
//!              y⁺ = y u_τ/ν, in ν_t and k_I            (van Driest 1956; the mixing length of
//!              `eddy_viscosity`, capped by the filter length; OpenFOAM's vanDriest delta)
//! ```
//! The models are evaluated on the 3×3 gradient (a 2D gradient padded with zeros), as their
//! papers define them: WALE vanishes in pure shear, σ in pure shear, solid rotation and every
//! two-dimensional flow; Smagorinsky vanishes only without strain. τ is computed for every
//! particle in `pre` from the host's velocity gradient of the same evaluation (GPUSPH's
//! pre-pass, no lag; DualSPHysics lags τ by one evaluation) and read from the neighbour in
//! `pair`, so the pair term is antisymmetric and conserves momentum. The host's laminar viscous
//! operator stays (molecular ν); ν_t is reported to the host for the viscous time-step limit and
//! the model-dissipation diagnostic, not added to its operator.
//!
//! Without damping, Smagorinsky's ν_t at a no-slip wall is (C_sΔ)² times the wall shear, not
//! zero: with a wall shear u_τ²/ν it is (C_sΔ⁺)² ν at the wall, 9.5 ν for the channel at Re_τ
//! 180 and 14 particles across (Δ⁺ = 25.7). Run there undamped (docs/results/channel3d/les) its
//! first bin's mean ν_t is 2.8 ν, the walls drag 25 % over the driving force and the flow slows
//! (U_c⁺ 13.1 against the DNS's 18.3). WALE and σ vanish there by construction and take no damping.
//!
//! Choices where the issue and the papers are silent: `k_I` for WALE and σ follows the
//! Smagorinsky k–ν_t relation (above) rather than D&R's |S|², which would make a model that must
//! vanish in 2D apply an isotropic stress there; the trace factor is ⅔ in 2D as in 3D (the model
//! is three-dimensional; the flows here are nearly solenoidal, so it hardly matters).
//! `dualsphysics = true` reproduces DualSPHysics v5.4 (`SpsSmag = ⅔(0.12Δ)²`, the ⅔ on the
//! whole shear stress; PHYSICS-NEXT §1.2): use it with `delta = "dx_over_sqrt_d"` to match that
//! code; ν_t is then reported as the viscosity of the shear stress, ⅔(C_sΔ)²|S|.
//!
//! References: R.A. Dalrymple & B.D. Rogers (2006), Coastal Eng. 53:141–147, eqs. 10–12;
//! F. Nicoud & F. Ducros (1999), Flow Turb. Combust. 62:183–200, eq. 13; F. Nicoud, H.B.
//! Toda, O. Cabrit, S. Bose, J. Lee (2011), Phys. Fluids 23:085106, eq. 14; G. Erlebacher,
//! M.Y. Hussaini, C.G. Speziale, T.A. Zang (1992), JFM 238:155.
//!
//! | key        | default        | unit | meaning                                                   |
//! |------------|----------------|------|-----------------------------------------------------------|
//! | `model`    | "smagorinsky"  | -    | "smagorinsky", "wale" or "sigma"                          |
//! | `c_s`      | 0.12           | -    | Smagorinsky constant (also fixes k_I of WALE and σ)       |
//! | `c_w`      | 0.325          | -    | WALE constant                                             |
//! | `c_sigma`  | 1.35           | -    | σ-model constant                                          |
//! | `c_i`      | 0.0066         | -    | isotropic (Blin–Erlebacher) constant; 0 switches k_I off   |
//! | `delta`    | "dx"           | -/m  | filter width: "dx" (D&R, GPUSPH), "dx_over_sqrt_d" (DualSPHysics) or metres |
//! | `gradient` | "plain"        | -    | velocity gradient: "plain" or "corrected" (Bonet & Lok 1999) |
//! | `dualsphysics` | false      | -    | ⅔ on the whole shear stress, as DualSPHysics v5.4         |
//! | `wall`     | "none"         | -    | "none" or "van_driest" (Smagorinsky's length damped at walls) |
//! | `kappa`    | 0.41           | -    | von Kármán constant (`van_driest`)                        |
//! | `a_plus`   | 26             | -    | van Driest's A⁺ (`van_driest`)                            |
//! | `u_tau`    | 0              | m/s  | friction velocity for y⁺ (`van_driest`; required, > 0)     |
//!
//! ```toml
//! [closure]
//! name = "sps"
//! [closure.params]
//! model = "smagorinsky"
//! delta = "dx"
//! ```
//!
//! Output fields: `sps_stress` (τ/ρ, m²/s²). See also: `eddy_viscosity` (ν_t through the host's
//! viscous operator instead of the stress divergence), `delta_les`.

use tsph_sdk::prelude::*;

/// The filter width: a named choice or metres.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(untagged)]
pub enum Width {
    /// "dx" or "dx_over_sqrt_d".
    Named(String),
    /// Metres.
    Metres(f64),
}

/// Parameters.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(default)]
pub struct Params {
    /// "smagorinsky", "wale" or "sigma".
    pub model: String,
    /// Smagorinsky constant.
    pub c_s: f64,
    /// WALE constant.
    pub c_w: f64,
    /// σ-model constant.
    pub c_sigma: f64,
    /// Isotropic constant C_I.
    pub c_i: f64,
    /// Filter width.
    pub delta: Width,
    /// "plain" or "corrected".
    pub gradient: String,
    /// DualSPHysics' ⅔ on the shear stress.
    pub dualsphysics: bool,
    /// "none" or "van_driest" (Smagorinsky's length damped at walls).
    pub wall: String,
    /// von Kármán constant (`van_driest`).
    pub kappa: f64,
    /// van Driest's A⁺ (`van_driest`).
    pub a_plus: f64,
    /// Friction velocity for y⁺ (m/s, `van_driest`).
    pub u_tau: f64,
}

impl Default for Params {
    fn default() -> Self {
        Params {
            model: "smagorinsky".into(),
            c_s: 0.12,
            c_w: 0.325,
            c_sigma: 1.35,
            c_i: 0.0066,
            delta: Width::Named("dx".into()),
            gradient: "plain".into(),
            dualsphysics: false,
            wall: "none".into(),
            kappa: 0.41,
            a_plus: 26.0,
            u_tau: 0.0,
        }
    }
}

/// Which eddy viscosity.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Model {
    /// (C_s Δ)²|S|.
    Smagorinsky,
    /// Nicoud & Ducros (1999).
    Wale,
    /// Nicoud et al. (2011).
    Sigma,
}

const TAU: usize = 0;

/// The SPS closure.
pub struct Sps {
    model: Model,
    /// (C Δ)² of the chosen model.
    c_delta2: f64,
    /// Factor on k_I: C_I Δ² (Smagorinsky, times |S|²) or C_I/(C_s⁴Δ²) (times ν_t²).
    iso: f64,
    /// Factor on the shear stress (1, or ⅔ for DualSPHysics).
    shear: f64,
    gradient: Gradient,
    /// Smagorinsky's length near walls, min(κy(1 − e^{−y⁺/A⁺}), C_sΔ) (`wall = "van_driest"`).
    wall: Option<tsph_sdk::eddy::WallMixingLength>,
}

/// A gradient `∂u_α/∂x_β` as a 3×3 array, a 2D one padded with zeros.
#[inline(always)]
fn embed<D: Dim>(g: &D::M) -> [[f64; 3]; 3] {
    let mut m = [[0.0; 3]; 3];
    for (a, row) in m.iter_mut().enumerate().take(D::D) {
        for (b, x) in row.iter_mut().enumerate().take(D::D) {
            *x = g.at(a, b);
        }
    }
    m
}

fn mul(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let mut m = [[0.0; 3]; 3];
    for (r, row) in m.iter_mut().enumerate() {
        for (c, x) in row.iter_mut().enumerate() {
            *x = (0..3).map(|k| a[r][k] * b[k][c]).sum();
        }
    }
    m
}

fn det(m: &[[f64; 3]; 3]) -> f64 {
    m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
        - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
        + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
}

/// The WALE operator `(S^d:S^d)^{3/2} / ((S:S)^{5/2} + (S^d:S^d)^{5/4})` (1/s).
pub fn wale_operator(g: &[[f64; 3]; 3]) -> f64 {
    let g2 = mul(g, g);
    let tr = (g2[0][0] + g2[1][1] + g2[2][2]) / 3.0;
    let (mut sd2, mut s2) = (0.0, 0.0);
    for a in 0..3 {
        for b in 0..3 {
            let sd = 0.5 * (g2[a][b] + g2[b][a]) - if a == b { tr } else { 0.0 };
            let s = 0.5 * (g[a][b] + g[b][a]);
            sd2 += sd * sd;
            s2 += s * s;
        }
    }
    let den = s2.powf(2.5) + sd2.powf(1.25);
    if den > 0.0 {
        sd2.powf(1.5) / den
    } else {
        0.0
    }
}

/// Singular values σ1 ≥ σ2 ≥ σ3 ≥ 0 of `g`, from the invariants of gᵀg (Nicoud et al. 2011,
/// appendix); σ3 from |det g| = σ1σ2σ3, which keeps it exactly 0 when g is singular (every 2D
/// flow, pure shear, solid rotation about a coordinate axis).
pub fn singular_values(g: &[[f64; 3]; 3]) -> [f64; 3] {
    let mut gg = [[0.0; 3]; 3];
    for (a, row) in gg.iter_mut().enumerate() {
        for (b, x) in row.iter_mut().enumerate() {
            *x = (0..3).map(|k| g[k][a] * g[k][b]).sum();
        }
    }
    let i1 = gg[0][0] + gg[1][1] + gg[2][2];
    let tr2: f64 = (0..3)
        .flat_map(|a| (0..3).map(move |b| (a, b)))
        .map(|(a, b)| gg[a][b] * gg[b][a])
        .sum();
    let i2 = 0.5 * (i1 * i1 - tr2);
    let i3 = det(&gg);
    let a1 = i1 * i1 / 9.0 - i2 / 3.0;
    let (s1, s2) = if a1 > 1e-28 * i1 * i1 {
        let a2 = i1 * i1 * i1 / 27.0 - i1 * i2 / 6.0 + i3 / 2.0;
        let a3 = (a2 / a1.powf(1.5)).clamp(-1.0, 1.0).acos() / 3.0;
        let r = 2.0 * a1.sqrt();
        let third = std::f64::consts::FRAC_PI_3;
        (
            (i1 / 3.0 + r * a3.cos()).max(0.0).sqrt(),
            (i1 / 3.0 - r * (third + a3).cos()).max(0.0).sqrt(),
        )
    } else {
        let s = (i1 / 3.0).max(0.0).sqrt();
        (s, s)
    };
    let s3 = if s1 * s2 > 0.0 {
        (det(g).abs() / (s1 * s2)).min(s2)
    } else {
        0.0
    };
    [s1, s2, s3]
}

/// The σ operator `σ3(σ1 − σ2)(σ2 − σ3)/σ1²` (1/s).
pub fn sigma_operator(g: &[[f64; 3]; 3]) -> f64 {
    let [s1, s2, s3] = singular_values(g);
    if s1 > 0.0 {
        (s3 * (s1 - s2) * (s2 - s3) / (s1 * s1)).max(0.0)
    } else {
        0.0
    }
}

impl Sps {
    /// Eddy viscosity of the chosen model for gradient `g` (m²/s), before the DualSPHysics ⅔.
    #[inline(always)]
    pub fn nu_t<D: Dim>(&self, g: &D::M) -> f64 {
        self.nu_t_with::<D>(g, self.c_delta2)
    }

    /// [`Sps::nu_t`] with `c2` in place of the model's (CΔ)².
    #[inline(always)]
    fn nu_t_with<D: Dim>(&self, g: &D::M, c2: f64) -> f64 {
        match self.model {
            Model::Smagorinsky => {
                let s = g.sym();
                c2 * (2.0 * s.ddot(&s)).sqrt()
            }
            Model::Wale => c2 * wale_operator(&embed::<D>(g)),
            Model::Sigma => c2 * sigma_operator(&embed::<D>(g)),
        }
    }

    /// The kinematic SPS stress τ/ρ (m²/s²) and ν_t for gradient `g`.
    #[inline(always)]
    pub fn stress<D: Dim>(&self, g: &D::M) -> (D::M, f64) {
        self.stress_with::<D>(g, self.c_delta2)
    }

    /// [`Sps::stress`] with the length `(C_sΔ)²` replaced by `c2` (the wall-damped length's
    /// square): ν_t and, for Smagorinsky, k_I = (C_I/C_s²) c2 |S|² scale together.
    #[inline(always)]
    fn stress_with<D: Dim>(&self, g: &D::M, c2: f64) -> (D::M, f64) {
        let s = g.sym();
        let nu = self.nu_t_with::<D>(g, c2);
        let k = match self.model {
            Model::Smagorinsky if c2 == self.c_delta2 => self.iso * 2.0 * s.ddot(&s),
            Model::Smagorinsky => self.iso * (c2 / self.c_delta2) * 2.0 * s.ddot(&s),
            _ => self.iso * nu * nu,
        };
        let tr = s.trace_();
        let t = D::M::from_fn(|a, b| {
            let diag = if a == b {
                -(2.0 / 3.0) * (nu * tr + k)
            } else {
                0.0
            };
            2.0 * self.shear * nu * s.at(a, b) + diag
        });
        (t, self.shear * nu)
    }
}

fn parse_model(m: &str) -> Result<Model, String> {
    Ok(match m {
        "smagorinsky" => Model::Smagorinsky,
        "wale" => Model::Wale,
        "sigma" => Model::Sigma,
        m => {
            return Err(format!(
                "model must be \"smagorinsky\", \"wale\" or \"sigma\", got \"{m}\""
            ))
        }
    })
}

fn filter_width(w: &Width, scene: &Scene) -> Result<f64, String> {
    let d = match w {
        Width::Named(s) if s == "dx" => scene.dx,
        Width::Named(s) if s == "dx_over_sqrt_d" => scene.dx / (scene.dim.max(1) as f64).sqrt(),
        Width::Named(s) => {
            return Err(format!(
                "delta must be \"dx\", \"dx_over_sqrt_d\" or a width in metres, got \"{s}\""
            ))
        }
        Width::Metres(m) => *m,
    };
    if d.is_finite() && d > 0.0 {
        Ok(d)
    } else {
        Err(format!("delta must be a positive width, got {d}"))
    }
}

impl Closure for Sps {
    type Params = Params;
    const NAME: &'static str = "sps";
    const DESCRIPTION: &'static str =
        "Sub-particle-scale LES stress (Smagorinsky, WALE or sigma eddy viscosity)";
    const REFERENCE: &'static str =
        "Dalrymple & Rogers (2006) Coastal Eng. 53:141 eqs. 10-12; Nicoud & Ducros (1999); Nicoud et al. (2011)";
    const HAS_PRE: bool = true;
    const HAS_PAIR: bool = true;

    fn param_docs() -> Vec<ParamDoc> {
        vec![
            ParamDoc::new("model", "-", "\"smagorinsky\", \"wale\" or \"sigma\""),
            ParamDoc::new(
                "c_s",
                "-",
                "Smagorinsky constant (also fixes k_I of wale and sigma)",
            ),
            ParamDoc::new("c_w", "-", "WALE constant"),
            ParamDoc::new("c_sigma", "-", "sigma-model constant"),
            ParamDoc::new(
                "c_i",
                "-",
                "isotropic (Blin-Erlebacher) constant; 0 switches it off",
            ),
            ParamDoc::new(
                "delta",
                "-/m",
                "filter width: \"dx\", \"dx_over_sqrt_d\" (DualSPHysics) or metres",
            ),
            ParamDoc::new(
                "gradient",
                "-",
                "velocity gradient: \"plain\" or \"corrected\"",
            ),
            ParamDoc::new(
                "dualsphysics",
                "-",
                "2/3 on the whole shear stress (DualSPHysics v5.4)",
            ),
        ]
        .into_iter()
        .chain(tsph_sdk::eddy::WallMixingLength::param_docs())
        .collect()
    }

    fn new(p: Params, scene: &Scene) -> Result<Self, String> {
        let model = parse_model(&p.model)?;
        let delta = filter_width(&p.delta, scene)?;
        for (k, v) in [
            ("c_s", p.c_s),
            ("c_w", p.c_w),
            ("c_sigma", p.c_sigma),
            ("c_i", p.c_i),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!("{k} must be finite and >= 0, got {v}"));
            }
        }
        let c = match model {
            Model::Smagorinsky => p.c_s,
            Model::Wale => p.c_w,
            Model::Sigma => p.c_sigma,
        };
        let iso = match model {
            Model::Smagorinsky => p.c_i * delta * delta,
            _ if p.c_s > 0.0 => p.c_i / (p.c_s.powi(4) * delta * delta),
            _ => 0.0,
        };
        let gradient = match p.gradient.as_str() {
            "plain" => Gradient::Plain,
            "corrected" => Gradient::Corrected,
            g => {
                return Err(format!(
                    "gradient must be \"plain\" or \"corrected\", got \"{g}\""
                ))
            }
        };
        let wall = tsph_sdk::eddy::WallMixingLength::new(
            &p.wall,
            p.kappa,
            p.a_plus,
            p.u_tau,
            p.c_s * delta,
            scene,
        )?;
        if wall.is_some() && model != Model::Smagorinsky {
            return Err(format!(
                "wall = \"van_driest\" damps the Smagorinsky length only; model = \"{}\" vanishes at a wall by construction",
                p.model
            ));
        }
        Ok(Sps {
            model,
            c_delta2: (c * delta).powi(2),
            iso,
            shear: if p.dualsphysics { 2.0 / 3.0 } else { 1.0 },
            gradient,
            wall,
        })
    }

    fn spec(&self) -> Spec {
        Spec {
            needs: Needs {
                velocity_gradient: self.gradient,
                wall_distance: self.wall.is_some(),
                ..Needs::default()
            },
            fields: vec![FieldDecl::computed(
                "sps_stress",
                FieldKind::SymTensor,
                "m2/s2",
            )],
            eddy_viscosity: true,
            // The stress divergence below is the model's force; the host's operator keeps ν only.
            apply_eddy_viscosity: false,
            ..Spec::default()
        }
    }

    #[inline(always)]
    fn pre<D: Dim>(&self, i: &Particle<'_, D>, out: &mut Out<D>) {
        let c2 = match &self.wall {
            None => self.c_delta2,
            Some(w) => w.at(i).powi(2),
        };
        let (t, nu) = self.stress_with::<D>(&i.grad_v(), c2);
        out.set_sym(TAU, t);
        out.nu_t = nu;
    }

    #[inline(always)]
    fn pair<D: Dim>(
        &self,
        i: &Particle<'_, D>,
        j: &Particle<'_, D>,
        pair: &Pair<D>,
        out: &mut Out<D>,
    ) {
        // τ_i/ρ_i² + τ_j/ρ_j² with the stored τ/ρ.
        let gw = pair.grad_w();
        let a = i.field_sym(TAU).apply(gw) * (1.0 / i.rho())
            + j.field_sym(TAU).apply(gw) * (1.0 / j.rho());
        out.acc += a * j.mass();
    }
}

tsph_sdk::export_closure!(Sps);

#[cfg(test)]
mod tests;
