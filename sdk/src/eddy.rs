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
