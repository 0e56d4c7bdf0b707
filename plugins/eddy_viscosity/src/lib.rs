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
    /// Wall mixing length (`wall = "van_driest"`).
    wall: Option<tsph_sdk::eddy::WallMixingLength>,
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
        .into_iter()
        .chain(tsph_sdk::eddy::WallMixingLength::param_docs())
        .collect()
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
        let wall =
            tsph_sdk::eddy::WallMixingLength::new(&p.wall, p.kappa, p.a_plus, p.u_tau, lm, scene)?;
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
        match &self.wall {
            None => self.lm2 * i.strain_norm(),
            Some(w) => w.at(i).powi(2) * i.strain_norm(),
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

    /// The wall mixing length: ν_t = (κy)²|S| far from the wall (y⁺ = 500: damping 1 − e^{−19}),
    /// ≈ (κ y y⁺/A⁺)²|S| deep in the sublayer (y⁺ = 0.1), the cap where κy exceeds it, 0 on a
    /// wall particle, and refused in a scene without walls or without u_τ. Catches a y⁺ from the
    /// wrong viscosity, a missing damping, the cap ignored.
    #[test]
    fn van_driest_wall_mixing_length() {
        use tsph_sdk::{testkit, D2};
        let scene = Scene {
            dim: 2,
            dx: 0.01,
            nu: 1e-3,
            walls: true,
            ..Scene::default()
        };
        let js = |s: &Scene| serde_json::to_string(s).unwrap();
        let obj = tsph_sdk::create::<tsph_sdk::eddy::EddyViscosity<EddyViscosity>>(
            "wall = \"van_driest\"\nu_tau = 0.5\nmixing_length = 0.04",
            &js(&scene),
        )
        .unwrap();
        // y⁺ = y u_τ/ν = 500 y: y = 1 (y⁺ 500, capped: κy = 0.41 > 0.04), 0.05 (y⁺ 25),
        // 2e-4 (y⁺ 0.1), and a wall particle.
        let ys = [1.0, 0.05, 2e-4, -0.005];
        let mut inp = testkit::Inputs::<D2>::new(4);
        inp.grad_v = vec![tsph_sdk::glam::DMat2::from_cols_array(&[0.0, 0.0, 2.0, 0.0]); 4];
        inp.kind = vec![0, 0, 0, 1];
        inp.wall = ys.iter().flat_map(|&y| [y, 0.0, 1.0]).collect();
        let out = testkit::run_phase(&obj, &inp, tsph_sdk::phase::PRE).unwrap();
        let s = 2.0; // |S| = sqrt(2 S:S) for ∂u/∂y = 2
        let lm = |y: f64| 0.41 * y * (1.0 - (-y * 500.0 / 26.0).exp());
        assert!(
            (out.nu_t[0] - 0.04f64.powi(2) * s).abs() < 1e-15,
            "{:?}",
            out.nu_t
        );
        assert!((out.nu_t[1] / (lm(0.05).powi(2) * s) - 1.0).abs() < 1e-12);
        let deep = (0.41f64 * 2e-4 * 0.1 / 26.0).powi(2) * s;
        assert!(
            (out.nu_t[2] / deep - 1.0).abs() < 0.01,
            "{} vs {deep}",
            out.nu_t[2]
        );
        assert_eq!(out.nu_t[3], 0.0);
        let no_walls = Scene {
            walls: false,
            ..scene.clone()
        };
        let e = tsph_sdk::create::<tsph_sdk::eddy::EddyViscosity<EddyViscosity>>(
            "wall = \"van_driest\"\nu_tau = 0.5",
            &js(&no_walls),
        )
        .err()
        .unwrap();
        assert!(e.to_string().contains("walls"), "{e}");
        let e = tsph_sdk::create::<tsph_sdk::eddy::EddyViscosity<EddyViscosity>>(
            "wall = \"van_driest\"",
            &js(&scene),
        )
        .err()
        .unwrap();
        assert!(e.to_string().contains("u_tau"), "{e}");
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
