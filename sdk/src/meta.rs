//! What a closure declares about itself and what the host tells it about the scene.
//!
//! These types cross the ABI as JSON text (serde on both sides, as abi_stable's own examples pass
//! commands), so adding an optional field with `#[serde(default)]` does not change any
//! `#[repr(C)]` layout.

use serde::{Deserialize, Serialize};

/// Name, version and provenance of a closure, shown by `tsph plugins` and written to outputs.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct Info {
    /// Name used in case files (`closure = "<name>"`); equals the library stem.
    pub name: String,
    /// The closure crate's version.
    pub version: String,
    /// One line: what the model is.
    pub description: String,
    /// The paper (and equation) the implementation follows.
    pub reference: String,
    /// Version of `tsph-sdk` the plugin was compiled against.
    pub sdk_version: String,
    /// Parameters with defaults and units.
    pub params: Vec<ParamDoc>,
}

/// Documentation of one closure parameter.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct ParamDoc {
    /// Key in the case file's `[closure.params]` table.
    pub key: String,
    /// Default value, as TOML text (filled in by the SDK from `Params::default()`).
    #[serde(default)]
    pub default: String,
    /// Unit (SI), or `"-"` for dimensionless.
    pub unit: String,
    /// What it is.
    pub description: String,
}

impl ParamDoc {
    /// A parameter's documentation; the default is filled in by the SDK.
    pub fn new(key: &str, unit: &str, description: &str) -> Self {
        ParamDoc {
            key: key.into(),
            default: String::new(),
            unit: unit.into(),
            description: description.into(),
        }
    }
}

/// How the host computes the density.
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum DensityMode {
    /// Continuity equation, `dρ/dt = Σ m_j u_ij·∇W`.
    #[default]
    Continuity,
    /// Summation density, `ρ_i = m_i Σ_j W_ij` (number-density form).
    Summation,
}

/// The scene as the host has set it up, handed to `Closure::new`.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct Scene {
    /// 2 or 3.
    pub dim: u32,
    /// Number of particles.
    pub particles: u64,
    /// Initial particle spacing Δx (m).
    pub dx: f64,
    /// Smoothing length h (m).
    pub h: f64,
    /// Kernel support radius (m), e.g. 3h for the quintic spline.
    pub support: f64,
    /// Periodic box edge lengths (m); unused components are 0.
    pub box_size: [f64; 3],
    /// Reference density ρ0 (kg/m³).
    pub rho0: f64,
    /// Artificial speed of sound c0 (m/s).
    pub c0: f64,
    /// Kinematic (molecular) viscosity ν (m²/s).
    pub nu: f64,
    /// Tait exponent γ (1 = linear EOS).
    pub gamma: f64,
    /// Background pressure added by the EOS (Pa).
    pub background_pressure: f64,
    /// Density computation.
    pub density: DensityMode,
    /// Random seed of the run.
    pub seed: u64,
}

/// Which velocity-gradient operator the host uses.
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq, Eq, PartialOrd, Ord)]
#[serde(rename_all = "snake_case")]
pub enum Gradient {
    /// Not needed.
    #[default]
    None,
    /// `Σ V_j (u_j − u_i) ⊗ ∇W` (PHYSICS §0.1).
    Plain,
    /// Bonet & Lok (1999) corrected: the plain sum times `M⁻¹`.
    Corrected,
}

/// Host-derived per-particle fields a closure reads; the host computes only these.
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq, Eq)]
#[serde(default)]
pub struct Needs {
    /// Velocity gradient `∂u_α/∂x_β` (also gives strain rate and vorticity).
    pub velocity_gradient: Gradient,
    /// Kernel-smoothed velocity, Shepard-normalised: `⟨u⟩_i = Σ_j V_j u_j W_ij / Σ_j V_j W_ij`
    /// (j includes i), so that a uniform field is its own mean.
    pub smoothed_velocity: bool,
    /// Gradient of `⟨u⟩` (same operator as `velocity_gradient`, plain if that is `None`).
    pub smoothed_velocity_gradient: bool,
    /// Density gradient `Σ V_j (ρ_j − ρ_i) ∇W`.
    pub density_gradient: bool,
}

impl Needs {
    /// Union of two sets of needs.
    pub fn union(self, o: Needs) -> Needs {
        Needs {
            velocity_gradient: self.velocity_gradient.max(o.velocity_gradient),
            smoothed_velocity: self.smoothed_velocity
                || o.smoothed_velocity
                || self.smoothed_velocity_gradient
                || o.smoothed_velocity_gradient,
            smoothed_velocity_gradient: self.smoothed_velocity_gradient
                || o.smoothed_velocity_gradient,
            density_gradient: self.density_gradient || o.density_gradient,
        }
    }
}

/// Shape of a closure-owned field.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum FieldKind {
    /// One value.
    Scalar,
    /// `d` values.
    Vector,
    /// `d(d+1)/2` values: xx, yy, (zz), xy, (xz, yz).
    SymTensor,
}

impl FieldKind {
    /// Number of stored components in dimension `dim`.
    pub fn components(self, dim: usize) -> usize {
        match self {
            FieldKind::Scalar => 1,
            FieldKind::Vector => dim,
            FieldKind::SymTensor => dim * (dim + 1) / 2,
        }
    }
}

/// How the host treats a closure-owned field.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum FieldMode {
    /// Recomputed each step: the value the closure writes is the value.
    Computed,
    /// Time-integrated by the host: the closure writes `d(field)/dt`.
    Integrated,
}

/// A closure-owned per-particle field. All of them go to the snapshots.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct FieldDecl {
    /// Output name (snake_case).
    pub name: String,
    /// Shape.
    pub kind: FieldKind,
    /// Computed or integrated.
    pub mode: FieldMode,
    /// Unit (SI).
    pub unit: String,
    /// Initial value of every component.
    #[serde(default)]
    pub initial: f64,
}

impl FieldDecl {
    /// A field recomputed every step.
    pub fn computed(name: &str, kind: FieldKind, unit: &str) -> Self {
        FieldDecl {
            name: name.into(),
            kind,
            mode: FieldMode::Computed,
            unit: unit.into(),
            initial: 0.0,
        }
    }
    /// A field the host integrates from the rate the closure writes.
    pub fn integrated(name: &str, kind: FieldKind, unit: &str, initial: f64) -> Self {
        FieldDecl {
            name: name.into(),
            kind,
            mode: FieldMode::Integrated,
            unit: unit.into(),
            initial,
        }
    }
}

/// What the closure requires of the scene; the host checks these before step 0 and names the case
/// key to change.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
#[serde(default)]
pub struct Requires {
    /// Summation density (`density.mode = "summation"`).
    pub summation_density: bool,
    /// Linear EOS (`eos.gamma = 1`).
    pub linear_eos: bool,
    /// Allowed dimensions (empty: any).
    pub dims: Vec<u32>,
    /// No EOS background pressure (`eos.background_pressure = 0`), e.g. because the closure
    /// applies its own background pressure to the transport velocity only.
    pub no_background_pressure: bool,
}

/// Everything the host needs to know to schedule a closure. `Spec::default()` keeps the host's
/// pressure and viscous terms and declares nothing else.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(default)]
pub struct Spec {
    /// Derived fields read.
    pub needs: Needs,
    /// Own fields, in the order the closure indexes them.
    pub fields: Vec<FieldDecl>,
    /// Scene requirements.
    pub requires: Requires,
    /// The closure writes an eddy viscosity `nu_t` in its `pre` phase; the host adds it to ν in its
    /// shared viscous operator and in the viscous time-step limit.
    pub eddy_viscosity: bool,
    /// The host applies its pressure-gradient term (set false when the closure supplies its own).
    pub host_pressure: bool,
    /// The host applies its viscous term (set false when the closure supplies its own).
    pub host_viscosity: bool,
    /// The host applies its particle shifting `sph.shifting` (set false when the closure moves
    /// particles with its own transport velocity).
    pub host_shifting: bool,
    /// Phases implemented: bit 0 pre, 1 pair, 2 post, 3 dt bound.
    pub phases: u32,
}

impl Default for Spec {
    fn default() -> Self {
        Spec {
            needs: Needs::default(),
            fields: Vec::new(),
            requires: Requires::default(),
            eddy_viscosity: false,
            host_pressure: true,
            host_viscosity: true,
            host_shifting: true,
            phases: 0,
        }
    }
}

/// Phase numbers, in the order the host calls them within a right-hand-side evaluation.
pub mod phase {
    /// Per particle, after density and derived fields, before the host's pair loop.
    pub const PRE: u32 = 0;
    /// Per pair (gather form), after the host's pair loop.
    pub const PAIR: u32 = 1;
    /// Per particle, after all forces are known.
    pub const POST: u32 = 2;
    /// Per particle: the closure's time-step bound.
    pub const DT: u32 = 3;
}
