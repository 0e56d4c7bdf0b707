//! Schemes: how a step is taken from one right-hand side to the next. The driver calls only
//! [`Scheme::step`] (through `Sim::advance`) and `Sim::evaluate`/`compute_dt`; a new scheme is
//! one folder here. A projection (ISPH) scheme implements `step` as predictor (the shared pair
//! loop with the pressure term switched off), a pressure Poisson solve over the same CSR
//! neighbour lists, and corrector; see ARCHITECTURE.md.

use crate::sim::Sim;
use tsph_sdk::Dim;

mod wcsph;

pub use wcsph::WcsphKdk;

/// One time-integration scheme over the host's particle state.
pub trait Scheme<D: Dim>: Sync {
    /// The name closures see in `Scene::scheme` (and may refuse with `Requires::schemes`).
    fn name(&self) -> &'static str;
    /// Advances the state by `dt`: ends with the right-hand side evaluated at the new state
    /// (accelerations, rates and closure outputs current) and the closure's step hook run.
    fn step(&self, sim: &mut Sim<D>, dt: f64) -> Result<(), String>;
}

/// The scheme a case runs (the weakly compressible KDK scheme is the only one today).
pub fn of<D: Dim>(_case: &crate::case::Case) -> &'static dyn Scheme<D> {
    &WcsphKdk
}

/// The name of the scheme a case runs, whatever the dimension.
pub fn name_of(case: &crate::case::Case) -> &'static str {
    of::<tsph_sdk::D2>(case).name()
}
