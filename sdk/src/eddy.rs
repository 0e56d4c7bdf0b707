//! The convenience tier for the commonest closure: an eddy viscosity computed from local fields.
//! Implement [`EddyViscosityModel`] (parameters, `new`, and `nu_t` for one particle) and export
//! it with [`export_eddy_viscosity!`](crate::export_eddy_viscosity); the SDK supplies the
//! `Closure` (a `pre` phase that writes ν_t, the declared needs, `eddy_viscosity = true`).

use crate::{Closure, Dim, Gradient, Needs, Out, ParamDoc, Particle, Scene, Spec, VersionOf};
use serde::{de::DeserializeOwned, Serialize};

/// An eddy-viscosity model: ν_t of one particle from its local fields. The host adds ν_t to its
/// viscous operator and to the viscous time-step limit.
pub trait EddyViscosityModel: Sized + Send + Sync + 'static {
    /// Parameters from `[closure.params]` (unknown keys are rejected).
    type Params: Serialize + DeserializeOwned + Default;
    /// Name used in case files; also the library stem.
    const NAME: &'static str;
    /// One-line description.
    const DESCRIPTION: &'static str;
    /// Paper and equation.
    const REFERENCE: &'static str;
    /// Units and meaning of each parameter.
    fn param_docs() -> Vec<ParamDoc> {
        Vec::new()
    }
    /// Builds the model.
    fn new(params: Self::Params, scene: &Scene) -> Result<Self, String>;
    /// The velocity gradient `nu_t` reads (`Particle::grad_v`, `strain_norm`, `vorticity`);
    /// `Gradient::None` for a model that needs none.
    fn gradient(&self) -> Gradient {
        Gradient::Plain
    }
    /// True where `nu_t` reads `Particle::wall_distance` (the host then computes it, and
    /// refuses scenes without walls).
    fn wall_distance(&self) -> bool {
        false
    }
    /// ν_t of particle `i` (m²/s).
    fn nu_t<D: Dim>(&self, i: &Particle<'_, D>) -> f64;
}

/// The `Closure` of an [`EddyViscosityModel`].
pub struct EddyViscosity<M>(pub M);

impl<M: EddyViscosityModel> Closure for EddyViscosity<M> {
    type Params = M::Params;
    const NAME: &'static str = M::NAME;
    const DESCRIPTION: &'static str = M::DESCRIPTION;
    const REFERENCE: &'static str = M::REFERENCE;
    const HAS_PRE: bool = true;
    fn param_docs() -> Vec<ParamDoc> {
        M::param_docs()
    }
    fn new(params: M::Params, scene: &Scene) -> Result<Self, String> {
        M::new(params, scene).map(EddyViscosity)
    }
    fn spec(&self) -> Spec {
        Spec {
            needs: Needs {
                velocity_gradient: self.0.gradient(),
                wall_distance: self.0.wall_distance(),
                ..Needs::default()
            },
            eddy_viscosity: true,
            ..Spec::default()
        }
    }
    #[inline(always)]
    fn pre<D: Dim>(&self, i: &Particle<'_, D>, out: &mut Out<D>) {
        out.nu_t = self.0.nu_t(i);
    }
}

impl<M: EddyViscosityModel + VersionOf> VersionOf for EddyViscosity<M> {
    const VERSION: &'static str = M::VERSION;
}

/// Exports an [`EddyViscosityModel`] as a tsph plugin: `tsph_sdk::export_eddy_viscosity!(MyModel);`.
#[macro_export]
macro_rules! export_eddy_viscosity {
    ($t:ty) => {
        impl $crate::VersionOf for $t {
            const VERSION: &'static str = env!("CARGO_PKG_VERSION");
        }
        $crate::export_closure!(@module $crate::eddy::EddyViscosity<$t>);
    };
}

/// Prandtl's wall mixing length with van Driest's damping, capped (PHYSICS.md §2.1,
/// PHYSICS-NEXT.md §5.5): `L_m = min(κ y (1 − exp(−y⁺/A⁺)), L_cap)`, `y⁺ = y u_τ/ν`, with y the
/// host's wall distance (`needs.wall_distance`). Shared by the mixing-length closures
/// (`eddy_viscosity`, `glm`) so that they use the same length near walls.
#[derive(Clone, Copy, Debug)]
pub struct WallMixingLength {
    kappa: f64,
    /// u_τ/(A⁺ ν).
    inv_ya: f64,
    cap: f64,
}

impl WallMixingLength {
    /// The documentation of the four parameters a closure using it takes (`wall`, `kappa`,
    /// `a_plus`, `u_tau`), for its `param_docs`.
    pub fn param_docs() -> Vec<ParamDoc> {
        vec![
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

    /// From the closures' `wall` parameter: `"none"` gives None (a uniform L_m = `cap`),
    /// `"van_driest"` the wall form; errors name the bad parameter.
    pub fn new(
        wall: &str,
        kappa: f64,
        a_plus: f64,
        u_tau: f64,
        cap: f64,
        scene: &Scene,
    ) -> Result<Option<WallMixingLength>, String> {
        match wall {
            "none" => Ok(None),
            "van_driest" => {
                if !scene.walls {
                    return Err("wall = \"van_driest\" needs a scene with walls".into());
                }
                let ok = |x: f64| x.is_finite() && x > 0.0;
                if !(ok(kappa) && ok(a_plus) && ok(u_tau) && scene.nu > 0.0) {
                    return Err(format!(
                        "wall = \"van_driest\" needs kappa, a_plus, u_tau and the fluid viscosity finite and > 0 (kappa = {kappa}, a_plus = {a_plus}, u_tau = {u_tau}, nu = {})",
                        scene.nu
                    ));
                }
                Ok(Some(WallMixingLength {
                    kappa,
                    inv_ya: u_tau / (a_plus * scene.nu),
                    cap,
                }))
            }
            w => Err(format!(
                "wall must be \"none\" or \"van_driest\", got \"{w}\""
            )),
        }
    }

    /// L_m at particle `i` (0 on a wall particle: a resolved no-slip wall).
    #[inline(always)]
    pub fn at<D: Dim>(&self, i: &Particle<'_, D>) -> f64 {
        if i.is_wall() {
            return 0.0;
        }
        let y = i.wall_distance().max(0.0);
        (self.kappa * y * (1.0 - (-y * self.inv_ya).exp())).min(self.cap)
    }
}
