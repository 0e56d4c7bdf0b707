//! Flows: everything tsph knows about one scene lives in one file here — the box, its
//! boundaries, the initial fields, the exact or reference solution, the errors it reports and
//! where its spectrum's initial peak is. The driver, the scheme and the reports ask the
//! [`Flow`] of a case and never match on its kind; a new scene is one new file and one line
//! in [`of`].

use crate::case::{Case, FlowKind};
use crate::io::summary::Errors;

mod channel;
mod channel3d;
mod tgv2d;
mod tgv3d;

pub use channel::{mixing_length_profile, Channel2d, Couette2d, Poiseuille, Poiseuille2d};
pub use channel3d::Channel3d;
pub use tgv2d::TaylorGreen2d;
pub use tgv3d::TaylorGreen3d;

/// The plane walls of a scene: normal to `axis`, one at 0 and one at the fluid box's edge
/// along it, each moving tangentially at a prescribed velocity.
#[derive(Clone, Copy, Debug)]
pub struct WallSpec {
    /// The wall-normal direction (0 x, 1 y, 2 z).
    pub axis: usize,
    /// Velocities of the lower and upper wall.
    pub velocity: [[f64; 3]; 2],
}

/// Where the particles of a case go: the lattice spacing, the fluid lattice, and the
/// computational box. With walls the box grows along the wall-normal axis by the wall layers on
/// both sides and a gap of one list radius (support + skin), so the periodic grid never joins
/// the two walls across its seam; fluid coordinates are box coordinates minus `offset` there.
#[derive(Clone, Debug)]
pub struct Layout {
    /// Lattice spacing Δx.
    pub dx: f64,
    /// Fluid particles along each direction (1 beyond the dimension).
    pub lattice: [usize; 3],
    /// The fluid region's edges.
    pub fluid_box: [f64; 3],
    /// The computational (periodic) box.
    pub box_size: [f64; 3],
    /// The walls, their layers and the fluid offset along the wall axis.
    pub walls: Option<WallLayout>,
}

/// The wall part of a [`Layout`].
#[derive(Clone, Copy, Debug)]
pub struct WallLayout {
    /// The flow's wall description.
    pub spec: WallSpec,
    /// Particle layers per wall.
    pub layers: usize,
    /// The fluid region starts at this box coordinate along the wall axis (= layers Δx).
    pub offset: f64,
    /// Velocity condition.
    pub slip: crate::case::Slip,
}

impl Layout {
    /// Number of fluid particles.
    pub fn fluid_particles(&self) -> usize {
        self.lattice.iter().product()
    }
}

/// The layout of a case (validated cases only: the flow and its keys are consistent).
pub fn layout(case: &Case) -> Layout {
    let f = of(case);
    let dim = case.dimension as usize;
    let dx = f.dx(case);
    let fluid_box = f.box_size(case);
    let mut lattice = [1; 3];
    for d in 0..dim {
        lattice[d] = ((fluid_box[d] / dx).round() as usize).max(1);
    }
    let mut box_size = fluid_box;
    let walls = f.walls(case).map(|spec| {
        let sel = case.walls.clone().unwrap_or_default();
        let support = case.sph.kernel.q_max() * case.sph.h_over_dx * dx;
        let layers = if sel.layers == 0 {
            (support / dx - 1e-9).ceil() as usize
        } else {
            sel.layers as usize
        };
        let offset = layers as f64 * dx;
        box_size[spec.axis] =
            fluid_box[spec.axis] + 2.0 * offset + support * (1.0 + case.sph.verlet_skin);
        WallLayout {
            spec,
            layers,
            offset,
            slip: sel.slip,
        }
    });
    Layout {
        dx,
        lattice,
        fluid_box,
        box_size,
        walls,
    }
}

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
    /// Edges of the fluid region (unused components 0); periodic except along a wall axis.
    fn box_size(&self, case: &Case) -> [f64; 3];
    /// The lattice spacing (default: the first edge over `resolution`).
    fn dx(&self, case: &Case) -> f64 {
        self.box_size(case)[0] / case.resolution as f64
    }
    /// Solid walls (default: none, periodic in every direction).
    fn walls(&self, _case: &Case) -> Option<WallSpec> {
        None
    }
    /// True where the flow sets its own body force (then `flow.body_force` is refused).
    fn sets_body_force(&self) -> bool {
        false
    }
    /// The body force (acceleration) driving the flow (default: `flow.body_force` or none).
    fn body_force(&self, case: &Case) -> [f64; 3] {
        case.flow.body_force.unwrap_or([0.0; 3])
    }
    /// Whether `flow.start = "rest"` means something for this flow (default: no).
    fn starts_at_rest(&self) -> bool {
        false
    }
    /// Velocity and pressure at `x` at t = 0.
    fn initial(&self, case: &Case, x: [f64; 3]) -> ([f64; 3], f64);
    /// Kinetic energy per unit mass at time `t`, where an exact solution is known.
    fn exact_energy(&self, _case: &Case, _t: f64) -> Option<f64> {
        None
    }
    /// The flow's own error measures of a complete run (`summary.json` `errors`), from the
    /// energy rows `(t, E)` and the final state.
    fn errors(&self, _case: &Case, _rows: &[(f64, f64)], _end: &State<'_>) -> Errors {
        Errors::new()
    }
    /// A reference mean-velocity profile U⁺(y⁺) for `profiles.png`, with its label.
    fn reference_profile(&self, _case: &Case) -> Option<(&'static str, Vec<(f64, f64)>)> {
        None
    }
    /// Integer wavenumber of the initial field's energy peak (spectrum fits start above it).
    fn spectrum_peak(&self, case: &Case) -> usize;
}

/// The flow a case describes.
pub fn of(case: &Case) -> &'static dyn Flow {
    match case.flow.kind {
        FlowKind::TaylorGreen2d => &TaylorGreen2d,
        FlowKind::TaylorGreen3d => &TaylorGreen3d,
        FlowKind::Poiseuille2d => &Poiseuille::<2>,
        FlowKind::Poiseuille3d => &Poiseuille::<3>,
        FlowKind::Couette2d => &Couette2d,
        FlowKind::Channel2d => &Channel2d,
        FlowKind::Channel3d => &Channel3d,
    }
}

/// The case checks that belong to flows and walls: a `[walls]` table only where the flow has
/// walls, no `flow.body_force` where the flow sets its own, walls at least as thick as the
/// kernel support, and a channel at least two supports wide (else a particle's support spans
/// both walls and the lattice has no interior).
pub fn validate(case: &Case) -> Result<(), String> {
    let f = of(case);
    let lay = layout(case);
    if case.flow.body_force.is_some() && f.sets_body_force() {
        return Err(format!(
            "key `flow.body_force`: flow `{}` sets its own body force from `flow.velocity` and `flow.reynolds`; remove the key",
            kind_name(case)
        ));
    }
    if case.flow.start == crate::case::FlowStart::Rest && !f.starts_at_rest() {
        return Err(format!(
            "key `flow.start` = \"rest\": flow `{}` has no start other than its own field (rest is for channel_2d and channel_3d); remove the key",
            kind_name(case)
        ));
    }
    let support = case.sph.kernel.q_max() * case.sph.h_over_dx * lay.dx;
    let Some(w) = lay.walls else {
        if case.statistics.is_some() {
            return Err(format!(
                "table `statistics`: flow `{}` has no walls; profiles are for wall-bounded flows",
                kind_name(case)
            ));
        }
        if case.walls.is_some() {
            return Err(format!(
                "table `walls`: flow `{}` has no walls (it is periodic in every direction); remove the table",
                kind_name(case)
            ));
        }
        return Ok(());
    };
    if (w.layers as f64) * lay.dx < support - 1e-9 * lay.dx {
        return Err(format!(
            "key `walls.layers` = {}: {} layers of Δx = {:.4e} are thinner than the kernel support {:.4e}; use at least {} (or 0 for that many)",
            w.layers,
            w.layers,
            lay.dx,
            support,
            (support / lay.dx - 1e-9).ceil()
        ));
    }
    if case.flow.relax > 0 {
        return Err(format!(
            "key `flow.relax` = {}: particle relaxation is for periodic boxes, and flow `{}` has walls; remove the key",
            case.flow.relax,
            kind_name(case)
        ));
    }
    let across = lay.lattice[w.spec.axis];
    if (across as f64) * lay.dx < 2.0 * support {
        return Err(format!(
            "key `resolution` = {across}: the channel is {across} particles across, less than two kernel supports ({:.1} Δx); raise `resolution` or lower `sph.h_over_dx`",
            2.0 * support / lay.dx
        ));
    }
    Ok(())
}

fn kind_name(case: &Case) -> String {
    serde_json::to_value(case.flow.kind)
        .ok()
        .and_then(|v| v.as_str().map(String::from))
        .unwrap_or_default()
}

/// Kinematic viscosity from the Reynolds number (0 for `inf`): ν = U L / Re.
pub fn viscosity(case: &Case) -> f64 {
    if case.flow.reynolds.is_infinite() {
        0.0
    } else {
        case.flow.velocity * case.flow.length / case.flow.reynolds
    }
}
