//! The checks of a loaded case: one range table for every numeric key (`numeric_keys`), then
//! one function per section's own rules (shape, box, spectrum, scheme, closure).

use super::{Case, MAX_PARTICLES};

/// The allowed range of a numeric key.
#[derive(Clone, Copy)]
enum Range {
    /// Finite and > 0.
    Positive,
    /// Finite and ≥ 0.
    NonNegative,
    /// Finite and ≥ the bound.
    AtLeast(f64),
    /// Finite, in [a, b].
    Closed(f64, f64),
    /// Finite, in [a, b).
    HalfOpen(f64, f64),
    /// In (0, b].
    UpTo(f64),
    /// > 0, `inf` allowed.
    PositiveOrInf,
    /// Any finite value.
    Finite,
}

impl Range {
    fn holds(self, v: f64) -> bool {
        match self {
            Range::Positive => v.is_finite() && v > 0.0,
            Range::NonNegative => v.is_finite() && v >= 0.0,
            Range::AtLeast(a) => v.is_finite() && v >= a,
            Range::Closed(a, b) => v.is_finite() && (a..=b).contains(&v),
            Range::HalfOpen(a, b) => v.is_finite() && (a..b).contains(&v),
            Range::UpTo(b) => v.is_finite() && v > 0.0 && v <= b,
            Range::PositiveOrInf => v > 0.0,
            Range::Finite => v.is_finite(),
        }
    }
    fn text(self) -> String {
        match self {
            Range::Positive => "finite and > 0".into(),
            Range::NonNegative => "finite and >= 0".into(),
            Range::AtLeast(a) => format!("finite and >= {a}"),
            Range::Closed(a, b) => format!("in [{a}, {b}]"),
            Range::HalfOpen(a, b) => format!("in [{a}, {b})"),
            Range::UpTo(b) => format!("in (0, {b}]"),
            Range::PositiveOrInf => "> 0 (inf for inviscid)".into(),
            Range::Finite => "finite".into(),
        }
    }
}

/// Every real-valued key with its range (docs/case-format.md documents the same; a test walks
/// that table with extreme values).
fn numeric_keys(c: &Case) -> Vec<(&'static str, f64, Range)> {
    use Range::*;
    let mut keys: Vec<(&'static str, f64, Range)> = vec![
        ("t_end", c.t_end, NonNegative),
        ("flow.velocity", c.flow.velocity, Positive),
        ("flow.length", c.flow.length, Positive),
        ("flow.reynolds", c.flow.reynolds, PositiveOrInf),
        ("flow.modes", c.flow.modes as f64, AtLeast(1.0)),
        ("flow.perturbation", c.flow.perturbation, HalfOpen(0.0, 0.5)),
        ("flow.periodic_length", c.flow.periodic_length, Positive),
        ("fluid.rho0", c.fluid.rho0, Positive),
        ("sph.h_over_dx", c.sph.h_over_dx, Positive),
        ("sph.c0", c.sph.c0, Positive),
        ("sph.delta_sph", c.sph.delta_sph, NonNegative),
        (
            "sph.artificial_viscosity",
            c.sph.artificial_viscosity,
            NonNegative,
        ),
        ("sph.shifting", c.sph.shifting, NonNegative),
        ("sph.eta2", c.sph.eta2, UpTo(1.0)),
        // A negative or NaN skin would make the list radius smaller than the support and drop
        // pairs silently; above 1 the list only grows.
        ("sph.verlet_skin", c.sph.verlet_skin, Closed(0.0, 1.0)),
        ("eos.gamma", c.eos.gamma, AtLeast(1.0)),
        (
            "eos.background_pressure",
            c.eos.background_pressure,
            NonNegative,
        ),
        ("time.cfl", c.time.cfl, UpTo(2.0)),
        ("time.viscous", c.time.viscous, Positive),
        ("time.force", c.time.force, Positive),
        (
            "time.energy_growth_limit",
            c.time.energy_growth_limit,
            NonNegative,
        ),
        ("time.dt_max", c.time.dt_max, NonNegative),
        ("output.every", c.output.every, Positive),
        (
            "output.snapshot_every",
            c.output.snapshot_every,
            NonNegative,
        ),
        (
            "checkpoint.every_minutes",
            c.checkpoint.every_minutes,
            NonNegative,
        ),
    ];
    if let Some(s) = &c.statistics {
        keys.push(("statistics.start", s.start, NonNegative));
    }
    if let Some(f) = c.flow.body_force {
        keys.extend(f.iter().map(|&v| ("flow.body_force", v, Finite)));
    }
    keys.extend(
        c.spectrum
            .times
            .iter()
            .map(|&t| ("spectrum.times", t, NonNegative)),
    );
    keys
}

pub(super) fn validate(c: &Case) -> Result<(), String> {
    validate_shape(c)?;
    for (key, v, range) in numeric_keys(c) {
        if !range.holds(v) {
            return Err(format!("key `{key}` must be {} (got {v})", range.text()));
        }
    }
    validate_box(c)?;
    validate_spectrum(c)?;
    crate::scheme::check_name(&c.sph.scheme)?;
    if let Some(cl) = &c.closure {
        match (&cl.name, &cl.library) {
            (None, None) => return Err("table `closure` needs `name` or `library`".into()),
            (Some(_), Some(_)) => {
                return Err("table `closure`: give `name` or `library`, not both".into())
            }
            _ => {}
        }
    }
    Ok(())
}

/// Dimension, flow and particle count.
fn validate_shape(c: &Case) -> Result<(), String> {
    if c.dimension != 2 && c.dimension != 3 {
        return Err(format!(
            "key `dimension` must be 2 or 3 (got {})",
            c.dimension
        ));
    }
    let flow_dim = crate::flow::of(c).dimension();
    if flow_dim != c.dimension {
        return Err(format!(
            "key `flow.kind` = {:?} is a {flow_dim}D flow and does not match `dimension` = {}",
            c.flow.kind, c.dimension
        ));
    }
    let res = c.resolution;
    if res < 2 {
        return Err(format!("key `resolution` must be >= 2 (got {res})"));
    }
    let n = (res as f64).powi(c.dimension as i32);
    if n > MAX_PARTICLES as f64 {
        // Peak RSS per particle with the pair geometry computed: 3D measured at 9.94×10⁶
        // (docs/results/tgv3d-215, 1515 B), 2D the state's arrays (`tsph bench`).
        let bytes = n * if c.dimension == 3 { 1520.0 } else { 450.0 };
        return Err(format!(
            "key `resolution` = {res} gives {n:.3e} particles, which would need about {:.0} GiB; the limit is {MAX_PARTICLES} particles",
            bytes / (1u64 << 30) as f64
        ));
    }
    Ok(())
}

/// The box must hold at least three kernel supports per periodic edge (cell stencil, minimum
/// image); walls and body forces are the flow's checks.
fn validate_box(c: &Case) -> Result<(), String> {
    let lay = crate::flow::layout(c);
    let wall_axis = lay.walls.map(|w| w.spec.axis);
    for d in (0..c.dimension as usize).filter(|&d| Some(d) != wall_axis) {
        let edge = lay.lattice[d] as f64;
        let cells = edge / (c.sph.h_over_dx * c.sph.kernel.q_max() * (1.0 + c.sph.verlet_skin));
        if cells < 3.0 {
            let key = if wall_axis.is_some() {
                "`flow.periodic_length`"
            } else {
                "`resolution`"
            };
            return Err(format!(
                "the box is smaller than three kernel supports ({edge} particles per edge, support {} Δx): raise {key} or lower `sph.h_over_dx`",
                c.sph.h_over_dx * c.sph.kernel.q_max()
            ));
        }
    }
    crate::flow::validate(c)
}

/// Spectrum grid and fit range.
fn validate_spectrum(c: &Case) -> Result<(), String> {
    let sp = &c.spectrum;
    if sp.grid > 1024 || (sp.grid as f64).powi(c.dimension as i32) > 1e9 {
        return Err(format!("key `spectrum.grid` = {} is too large", sp.grid));
    }
    if sp.grid == 1 {
        return Err("key `spectrum.grid` must be 0 (the resolution) or >= 2 (got 1)".into());
    }
    if sp.k_min > 0 && sp.k_max > 0 && sp.k_max <= sp.k_min {
        return Err(format!(
            "key `spectrum.k_max` = {} must be above `spectrum.k_min` = {}",
            sp.k_max, sp.k_min
        ));
    }
    Ok(())
}
