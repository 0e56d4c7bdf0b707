//! Schemes: how a step is taken from one right-hand side to the next, and how long a step may
//! be. The driver calls only [`Scheme::step`] and [`Scheme::dt`] (through `Sim::advance` and
//! `Sim::compute_dt`) and `Sim::evaluate`; a case picks its scheme by name (`sph.scheme`), and
//! a new scheme is one folder here plus its line in [`SCHEMES`] and [`of`]. A projection (ISPH) scheme implements `step` as predictor (the shared pair
//! loop with the pressure term switched off), a pressure Poisson solve over the same CSR
//! neighbour lists, and corrector; see ARCHITECTURE.md.

use crate::case::ViscosityForm;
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
    /// The largest stable step of the current state. Each scheme owns its limits: an explicit
    /// weakly compressible scheme is bound by the sound speed, a projection scheme is not
    /// (it keeps [`shared_limits`] only).
    fn dt(&self, sim: &Sim<D>) -> f64;
}

/// The schemes a case may name in `sph.scheme`.
pub const SCHEMES: [&str; 1] = ["wcsph_kdk"];

/// Refuses a scheme name no folder here implements.
pub fn check_name(name: &str) -> Result<(), String> {
    if SCHEMES.contains(&name) {
        Ok(())
    } else {
        Err(format!(
            "sph.scheme = \"{name}\": unknown scheme (known: {})",
            SCHEMES.join(", ")
        ))
    }
}

/// The scheme a case runs (validated by `check_name` when the case was loaded).
pub fn of<D: Dim>(case: &crate::case::Case) -> &'static dyn Scheme<D> {
    // One scheme today: a second one is a match on `case.sph.scheme` here.
    debug_assert!(SCHEMES.contains(&case.sph.scheme.as_str()));
    &WcsphKdk
}

/// The limits every explicit scheme shares (PHYSICS §1.7): viscous `C_ν h²/(κ(ν + ν_t,max))`,
/// force `C_f √(h/|a|_max)`, the case's `dt_max` and the closure's own bound. The speeds and
/// accelerations are reduced once here; `vmax` is returned for the scheme's own limits.
///
/// κ is the viscous operator's fastest decay rate in units of Morris's: 1 for Morris's form and
/// 3 for Monaghan–Cleary–Gingold's, which tends to ν(∇²u + 2∇(∇·u)), so that its longitudinal
/// modes decay at 3νk². Measured on the Poiseuille start-up (`les-viscosity/poiseuille2d-dt`):
/// Morris's form is stable to about 0.3 h²/ν and MCG's to about 0.09, where C_ν = 0.125 is
/// the default; past its limit the MCG run gains energy instead of blowing up (velocity L2 35 %
/// at 0.125 h²/ν, 9.1 % at 0.09 and below), which a stability check would not catch.
pub fn shared_limits<D: Dim>(sim: &Sim<D>) -> (f64, f64) {
    use rayon::prelude::*;
    use tsph_sdk::Vector;
    let c = &sim.case.time;
    let h = sim.pr.h;
    let (vmax2, amax2) = sim
        .vel
        .par_iter()
        .zip(sim.acc.par_iter())
        .map(|(v, a)| (v.norm2(), a.norm2()))
        .reduce(|| (0.0, 0.0), |a, b| (a.0.max(b.0), a.1.max(b.1)));
    let nut_max = sim.nu_t.par_iter().cloned().reduce(|| 0.0, f64::max);
    let mut dt = sim.closure_dt;
    let kappa = match sim.case.sph.viscosity {
        ViscosityForm::Morris => 1.0,
        ViscosityForm::MonaghanCleary => 3.0,
    };
    let nu_max = kappa * (sim.pr.nu + nut_max);
    if nu_max > 0.0 {
        dt = dt.min(c.viscous * h * h / nu_max);
    }
    if amax2 > 0.0 {
        dt = dt.min(c.force * (h / amax2.sqrt()).sqrt());
    }
    if c.dt_max > 0.0 {
        dt = dt.min(c.dt_max);
    }
    (dt, vmax2.sqrt())
}

/// The name of the scheme a case runs, whatever the dimension.
pub fn name_of(case: &crate::case::Case) -> &'static str {
    of::<tsph_sdk::D2>(case).name()
}
