//! Flows: everything tsph knows about one scene lives in one file here — the box, its
//! boundaries, the initial fields, the exact or reference solution, the errors it reports and
//! where its spectrum's initial peak is. The driver, the scheme and the reports ask the
//! [`Flow`] of a case and never match on its kind; a new scene is one new file and one line
//! in [`of`].

use crate::case::{Case, FlowKind};
use serde_json::{Map, Value};

mod tgv2d;
mod tgv3d;

pub use tgv2d::TaylorGreen2d;
pub use tgv3d::TaylorGreen3d;

/// The state a flow's error measures read: wrapped positions and velocities as 3-vectors.
pub struct State<'a> {
    /// Time.
    pub t: f64,
    /// Positions (unused components 0).
    pub pos: &'a [[f64; 3]],
    /// Velocities (unused components 0).
    pub vel: &'a [[f64; 3]],
}

/// One scene.
pub trait Flow: Sync {
    /// The dimension the flow is defined in.
    fn dimension(&self) -> u32;
    /// Edges of the (periodic) box (unused components 0).
    fn box_size(&self, case: &Case) -> [f64; 3];
    /// Velocity and pressure at `x` at t = 0.
    fn initial(&self, case: &Case, x: [f64; 3]) -> ([f64; 3], f64);
    /// Kinetic energy per unit mass at time `t`, where an exact solution is known.
    fn exact_energy(&self, _case: &Case, _t: f64) -> Option<f64> {
        None
    }
    /// The flow's own error measures of a complete run (`summary.json` `errors`), from the
    /// energy rows `(t, E)` and the final state.
    fn errors(&self, _case: &Case, _rows: &[(f64, f64)], _end: &State<'_>) -> Map<String, Value> {
        Map::new()
    }
    /// Integer wavenumber of the initial field's energy peak (spectrum fits start above it).
    fn spectrum_peak(&self, case: &Case) -> usize;
}

/// The flow a case describes.
pub fn of(case: &Case) -> &'static dyn Flow {
    match case.flow.kind {
        FlowKind::TaylorGreen2d => &TaylorGreen2d,
        FlowKind::TaylorGreen3d => &TaylorGreen3d,
    }
}

/// Kinematic viscosity from the Reynolds number (0 for `inf`): ν = U L / Re.
pub fn viscosity(case: &Case) -> f64 {
    if case.flow.reynolds.is_infinite() {
        0.0
    } else {
        case.flow.velocity * case.flow.length / case.flow.reynolds
    }
}
