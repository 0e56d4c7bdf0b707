//! Mixing-length eddy viscosity (Prandtl; as used in SPH by Violeau, Piccon & Chabard 2002).
//!
//! ```text
//! ν_t,i = L_m² |S_i|,        |S| = sqrt(2 S:S),   S = ½(∇u + ∇uᵀ)      (seed eqs. 2.5–2.7; PHYSICS.md §2.1)
//! ```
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
}

impl Default for Params {
    fn default() -> Self {
        Params {
            mixing_length: 0.0,
            mixing_length_dx: 1.0,
            gradient: "plain".into(),
        }
    }
}

/// The mixing-length closure.
pub struct EddyViscosity {
    lm2: f64,
    gradient: Gradient,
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
        Ok(EddyViscosity {
            lm2: lm * lm,
            gradient,
        })
    }

    fn gradient(&self) -> Gradient {
        self.gradient
    }

    #[inline(always)]
    fn nu_t<D: Dim>(&self, i: &Particle<'_, D>) -> f64 {
        self.lm2 * i.strain_norm()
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
