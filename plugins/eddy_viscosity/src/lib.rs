//! Mixing-length eddy viscosity (Prandtl; as used in SPH by Violeau, Piccon & Chabard 2002).
//!
//! ```text
//! ν_t,i = L_m² |S_i|,        |S| = sqrt(2 S:S),   S = ½(∇u + ∇uᵀ)      (seed eqs. 2.5–2.7; PHYSICS.md §2.1)
//! ```
//! Near walls (`wall = "van_driest"`, scenes with walls only): Prandtl's wall mixing length with
//! van Driest's damping, capped by the free mixing length (PHYSICS.md §2.1, PHYSICS-NEXT.md §5.5),
//! ```text
//! L_m = min( κ y (1 − exp(−y⁺/A⁺)),  L_cap ),   y⁺ = y u_τ/ν,   κ = 0.41, A⁺ = 26
//! ```
//! with y the host's wall distance, L_cap the `mixing_length`/`mixing_length_dx` value and u_τ a
//! parameter (the friction velocity the run is driven at; for a channel u_τ = sqrt(g δ)). Wall
//! particles get ν_t = 0 (a resolved no-slip wall: the damping takes ν_t to 0 there anyway).
//! Written against the SDK's convenience tier (`EddyViscosityModel`): the closure only computes
//! ν_t; the host's shared viscous operator (Morris or Monaghan–Cleary form)
//! applies ν + ν_t, and the viscous time-step limit uses ν + max ν_t.
//!
//! Reference: D. Violeau, S. Piccon, J.-P. Chabard (2002), "Two attempts of turbulence modelling in
//! smoothed particle hydrodynamics", Advances in Fluid Modeling and Turbulence Measurements, 339–346;
//! D. Violeau & R. Issa (2007), IJNMF 53:277–304, eq. for ν_t = L_m² S.
//!
//! | key             | default | unit | meaning                                                    |
//! |-----------------|---------|------|------------------------------------------------------------|
//! | `mixing_length` | 0.0     | m    | L_m in metres; used when > 0                               |
//! | `mixing_length_dx` | 1.0  | -    | L_m as a multiple of the particle spacing Δx (when `mixing_length` is 0) |
//! | `gradient`      | "plain" | -    | velocity gradient: "plain" or "corrected" (Bonet & Lok 1999) |
//! | `wall`          | "none"  | -    | "none" (L_m uniform) or "van_driest" (wall mixing length, capped by L_m) |
//! | `kappa`         | 0.41    | -    | von Kármán constant κ (`van_driest`)                        |
//! | `a_plus`        | 26      | -    | van Driest's A⁺ (`van_driest`)                              |
//! | `u_tau`         | 0.0     | m/s  | friction velocity for y⁺ (`van_driest`; required, > 0)      |
//!
//! ```toml
//! [closure]
//! name = "eddy_viscosity"
//! [closure.params]
//! mixing_length_dx = 1.0
//! ```
//!
//! See also: `glm` (the Langevin model built on the same mixing length).

use tsph_sdk::prelude::*;

/// Parameters of the mixing-length model.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(default)]
pub struct Params {
    /// Mixing length L_m (m); used when non-zero.
    pub mixing_length: f64,
    /// Mixing length in units of Δx, used when `mixing_length` is 0.
    pub mixing_length_dx: f64,
    /// "plain" or "corrected".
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
            gradient: "plain".into(),
            wall: "none".into(),
            kappa: 0.41,
            a_plus: 26.0,
            u_tau: 0.0,
        }
    }
}

/// The mixing-length closure.
pub struct EddyViscosity {
    lm2: f64,
    gradient: Gradient,
    /// Wall mixing length: (κ, 1/(A⁺ ν/u_τ), L_cap).
    wall: Option<(f64, f64, f64)>,
}

impl EddyViscosityModel for EddyViscosity {
    type Params = Params;
    const NAME: &'static str = "eddy_viscosity";
    const DESCRIPTION: &'static str = "Mixing-length eddy viscosity, nu_t = L_m^2 |S|";
    const REFERENCE: &'static str =
        "Violeau, Piccon & Chabard (2002); Violeau & Issa (2007) IJNMF 53:277, nu_t = L_m^2 S";

    fn param_docs() -> Vec<ParamDoc> {
        vec![
            ParamDoc::new(
                "mixing_length",
                "m",
                "mixing length L_m (used when non-zero)",
            ),
            ParamDoc::new(
                "mixing_length_dx",
                "-",
                "L_m in units of the particle spacing (used when mixing_length = 0)",
            ),
            ParamDoc::new(
                "gradient",
                "-",
                "velocity gradient operator: \"plain\" or \"corrected\"",
            ),
            ParamDoc::new(
                "wall",
                "-",
                "\"none\" or \"van_driest\": L_m = min(kappa y (1 - exp(-y+/A+)), L_m)",
            ),
            ParamDoc::new("kappa", "-", "von Karman constant (van_driest)"),
            ParamDoc::new("a_plus", "-", "van Driest A+ (van_driest)"),
            ParamDoc::new("u_tau", "m/s", "friction velocity for y+ (van_driest, > 0)"),
        ]
    }

    fn new(p: Params, scene: &Scene) -> Result<Self, String> {
        let lm = tsph_sdk::mixing_length(p.mixing_length, p.mixing_length_dx, scene.dx)?;
        let gradient = match p.gradient.as_str() {
            "plain" => Gradient::Plain,
            "corrected" => Gradient::Corrected,
            g => {
                return Err(format!(
                    "gradient must be \"plain\" or \"corrected\", got \"{g}\""
                ))
            }
        };
        let wall = match p.wall.as_str() {
            "none" => None,
            "van_driest" => {
                if !scene.walls {
                    return Err("wall = \"van_driest\" needs a scene with walls".into());
                }
                let ok = |x: f64| x.is_finite() && x > 0.0;
                if !(ok(p.kappa) && ok(p.a_plus) && ok(p.u_tau) && scene.nu > 0.0) {
                    return Err(format!(
                        "wall = \"van_driest\" needs kappa, a_plus, u_tau and the fluid viscosity finite and > 0 (kappa = {}, a_plus = {}, u_tau = {}, nu = {})",
                        p.kappa, p.a_plus, p.u_tau, scene.nu
                    ));
                }
                Some((p.kappa, p.u_tau / (p.a_plus * scene.nu), lm))
            }
            w => {
                return Err(format!(
                    "wall must be \"none\" or \"van_driest\", got \"{w}\""
                ))
            }
        };
        Ok(EddyViscosity {
            lm2: lm * lm,
            gradient,
            wall,
        })
    }

    fn gradient(&self) -> Gradient {
        self.gradient
    }

    fn wall_distance(&self) -> bool {
        self.wall.is_some()
    }

    #[inline(always)]
    fn nu_t<D: Dim>(&self, i: &Particle<'_, D>) -> f64 {
        match self.wall {
            None => self.lm2 * i.strain_norm(),
            Some(_) if i.is_wall() => 0.0,
            Some((kappa, inv_ya, cap)) => {
                let y = i.wall_distance().max(0.0);
                let lm = (kappa * y * (1.0 - (-y * inv_ya).exp())).min(cap);
                lm * lm * i.strain_norm()
            }
        }
    }
}

tsph_sdk::export_eddy_viscosity!(EddyViscosity);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parameters_unknown_key_is_rejected_by_name() {
        let e = tsph_sdk::parse_params::<tsph_sdk::eddy::EddyViscosity<EddyViscosity>>(
            "mixing_lenght = 0.1",
        )
        .unwrap_err();
        assert!(e.contains("mixing_lenght"), "{e}");
        let p = tsph_sdk::parse_params::<tsph_sdk::eddy::EddyViscosity<EddyViscosity>>(
            "mixing_length = 0.1",
        )
        .unwrap();
        assert_eq!(p.mixing_length, 0.1);
    }

    #[test]
    fn negative_mixing_length_is_an_error() {
        let s = Scene {
            dx: 0.02,
            ..Scene::default()
        };
        let p = Params {
            mixing_length: -1.0,
            ..Params::default()
        };
        assert!(<EddyViscosity as EddyViscosityModel>::new(p, &s).is_err());
    }

    /// The SDK's conformance kit: no effect without strain, Galilean invariance, the same bits
    /// however the host chunks the particles. Catches: ν_t from the velocity instead of its
    /// gradient, a chunk-dependent result.
    #[test]
    fn conformance() {
        use tsph_sdk::conformance as cf;
        let obj = tsph_sdk::create::<tsph_sdk::eddy::EddyViscosity<EddyViscosity>>(
            "",
            &cf::scene_json::<tsph_sdk::D2>(12),
        )
        .unwrap();
        let cloud = cf::cloud::<tsph_sdk::D2>(12, 7);
        assert_eq!(cf::zero_strain(&obj, &cloud).unwrap(), 0.0);
        assert!(cf::galilean(&obj, &cloud).unwrap() < 1e-12);
        assert!(cf::chunking(&obj, &cloud).unwrap());
    }
}
