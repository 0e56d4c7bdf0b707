//! Case files: TOML → typed [`Case`], with `--set key.path=value` overrides and range checks.
//!
//! Every key, its unit and default is documented in `docs/case-format.md`. Unknown keys are errors
//! naming the key; syntax errors give file:line:col. The types are here; reading and `--set`
//! are in `load.rs`, the range table and per-section rules in `validate.rs`.

mod load;
mod validate;

pub use load::{apply_set, load, load_str, parse_value};

use crate::kernel::KernelKind;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;
use tsph_sdk::DensityMode;

/// A whole case.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Case {
    /// Case name (defaults to the file stem).
    #[serde(default)]
    pub name: String,
    /// 2 or 3.
    pub dimension: u32,
    /// Particles along a box edge.
    pub resolution: u64,
    /// End time (s).
    pub t_end: f64,
    /// Random seed (perturbation and closure streams).
    #[serde(default = "one")]
    pub seed: u64,
    /// Initial condition.
    pub flow: Flow,
    /// Fluid properties.
    #[serde(default)]
    pub fluid: Fluid,
    /// Discretisation.
    #[serde(default)]
    pub sph: Sph,
    /// Equation of state.
    #[serde(default)]
    pub eos: Eos,
    /// Time stepping.
    #[serde(default)]
    pub time: Time,
    /// Outputs.
    #[serde(default)]
    pub output: Output,
    /// Turbulence closure (absent: standard SPH).
    #[serde(default)]
    pub closure: Option<ClosureSel>,
    /// Energy spectra.
    #[serde(default)]
    pub spectrum: SpectrumSel,
    /// Reference data to compare with.
    #[serde(default)]
    pub reference: Option<ReferenceSel>,
    /// A documented sweep (`tsph sweep` adds these `--set` lists to its own).
    #[serde(default)]
    pub sweep: Option<SweepSel>,
    /// Checkpointing.
    #[serde(default)]
    pub checkpoint: CheckpointSel,
    /// Solid walls (only for flows with walls).
    #[serde(default)]
    pub walls: Option<WallsSel>,
    /// Wall-normal profiles of a statistically steady flow (flows with walls only).
    #[serde(default)]
    pub statistics: Option<StatisticsSel>,
}

/// Profile statistics (`profiles.csv`), accumulated at every energy row from `start` on.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StatisticsSel {
    /// Time from which samples are taken (s).
    pub start: f64,
    /// Wall-normal bins across the fluid (0: one per particle layer).
    #[serde(default)]
    pub bins: u64,
    /// A reference mean-velocity profile (file relative to the case file, whitespace-separated
    /// columns, `#` comments), e.g. a DNS `.means` file.
    #[serde(default)]
    pub reference: Option<String>,
    /// Its columns of y⁺ and U⁺ (0-based; MKM's `.means`: 1 and 2).
    #[serde(default = "y_u_columns")]
    pub reference_columns: [usize; 2],
    /// A reference Reynolds-stress profile (e.g. MKM's `.reystress`), read like `reference`.
    #[serde(default)]
    pub reference_stress: Option<String>,
    /// Its columns of y⁺, u'u'⁺, v'v'⁺, w'w'⁺ and u'v'⁺ (MKM's `.reystress`: 1 to 5).
    #[serde(default = "stress_columns")]
    pub reference_stress_columns: [usize; 5],
}

fn y_u_columns() -> [usize; 2] {
    [1, 2]
}

fn stress_columns() -> [usize; 5] {
    [1, 2, 3, 4, 5]
}

/// When checkpoints are written (always also at t_end and on SIGINT/SIGTERM).
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CheckpointSel {
    /// Every this many steps (0: off).
    pub every_steps: u64,
    /// Every this many minutes of wall time (0: off).
    pub every_minutes: f64,
}

/// Settings `tsph sweep` runs the product of.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepSel {
    /// `key=v1,v2,...` entries, as on the command line.
    pub set: Vec<String>,
}

/// Energy spectra written at chosen times.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SpectrumSel {
    /// Times (s) at which `spectrum_<t>.csv` is written (steps land on them).
    pub times: Vec<f64>,
    /// Interpolation to the grid.
    pub interpolation: crate::analysis::spectrum::Interpolation,
    /// Grid points per edge (0: `resolution`).
    pub grid: u64,
    /// Slope fit range in integer wavenumbers (0: initial peak + 1 to grid/4).
    pub k_min: u64,
    /// Upper end of the fit range (0: grid/4).
    pub k_max: u64,
}

impl Default for SpectrumSel {
    fn default() -> Self {
        SpectrumSel {
            times: Vec::new(),
            interpolation: crate::analysis::spectrum::Interpolation::Mls,
            grid: 0,
            k_min: 0,
            k_max: 0,
        }
    }
}

/// A reference dissipation curve ε(t).
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReferenceSel {
    /// File, relative to the case file.
    pub dissipation: String,
    /// Column of t (0-based).
    #[serde(default)]
    pub time_column: usize,
    /// Column of ε (0-based).
    #[serde(default = "two")]
    pub dissipation_column: usize,
}

fn two() -> usize {
    2
}

fn one() -> u64 {
    1
}

/// Initial flow field.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Flow {
    /// `taylor_green_2d` (box [0,L]²) or `taylor_green_3d` (box [0,2πL]³).
    pub kind: FlowKind,
    /// Velocity scale U or V0 (m/s).
    #[serde(default = "unit")]
    pub velocity: f64,
    /// Length scale L (m).
    #[serde(default = "unit")]
    pub length: f64,
    /// Reynolds number U L / ν (`inf` for inviscid).
    pub reynolds: f64,
    /// 2D only: vortex pairs per box edge (1: the classic 2×2 cells... i.e. wavenumber 2π/L; 4: 8×8 vortices).
    #[serde(default = "one")]
    pub modes: u64,
    /// Random initial displacement, as a fraction of Δx (uniform in each component).
    #[serde(default)]
    pub perturbation: f64,
    /// Sweeps of particle relaxation before the flow is sampled (0: none; see `sim/relax.rs`).
    #[serde(default)]
    pub relax: u64,
    /// Walled flows: the box length along each periodic direction, in units of `length`.
    #[serde(default = "unit")]
    pub periodic_length: f64,
    /// A constant body force (acceleration, m/s²) added to the flow's own (absent: none).
    #[serde(default)]
    pub body_force: Option<[f64; 3]>,
    /// Where a flow with a known steady state starts: `solution` (its own initial field) or
    /// `rest` (zero mean velocity: the channels, to test that a run reaches its steady state).
    #[serde(default)]
    pub start: FlowStart,
}

/// `flow.start`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FlowStart {
    /// The flow's own initial field (for the channels, the mixing-length solution).
    #[default]
    Solution,
    /// Zero mean velocity (the 3D channel keeps its divergence-free disturbance).
    Rest,
}

fn unit() -> f64 {
    1.0
}

/// Initial-condition families.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FlowKind {
    /// 2D Taylor–Green vortex (PHYSICS §4.1, §4.2).
    #[serde(rename = "taylor_green_2d")]
    TaylorGreen2d,
    /// 3D Taylor–Green vortex (PHYSICS §4.3).
    #[serde(rename = "taylor_green_3d")]
    TaylorGreen3d,
    /// Start-up plane Poiseuille flow between walls (Morris, Fox & Zhu 1997).
    #[serde(rename = "poiseuille_2d")]
    Poiseuille2d,
    /// The same between plane walls in 3D (periodic in x and z).
    #[serde(rename = "poiseuille_3d")]
    Poiseuille3d,
    /// Start-up plane Couette flow, upper wall moving (Morris, Fox & Zhu 1997).
    #[serde(rename = "couette_2d")]
    Couette2d,
    /// Turbulent channel for RANS closures, from the mixing-length solution (PHYSICS §4.4).
    #[serde(rename = "channel_2d")]
    Channel2d,
    /// Turbulent channel in 3D, the mixing-length profile plus a divergence-free disturbance.
    #[serde(rename = "channel_3d")]
    Channel3d,
}

/// Solid walls (Adami, Hu & Adams 2012), for the flows that have them.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WallsSel {
    /// Layers of wall particles (0: enough to fill the kernel support, ceil(support/Δx)).
    pub layers: u64,
    /// The wall condition on the velocity.
    pub slip: Slip,
    /// Which relative velocity a wall neighbour adds to the continuity equation.
    pub continuity: WallContinuity,
}

impl Default for WallsSel {
    fn default() -> Self {
        WallsSel {
            layers: 0,
            slip: Slip::NoSlip,
            continuity: WallContinuity::Ghost,
        }
    }
}

/// A wall neighbour's term in the continuity equation.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WallContinuity {
    /// `m_w (u_i − u_w)·∇W` with the ghost velocity u_w, as every other pair term.
    Ghost,
    /// Its wall-normal part only, `m_w (u_i − u_w)_n (∇W)_n`: the no-slip ghost velocity
    /// mirrors both components with a sign, a field of divergence −2∂u/∂x that compresses
    /// the first fluid layers wherever the flow along the wall varies.
    Normal,
    /// The free-slip ghost velocity (normal part mirrored, tangential part extended evenly,
    /// `walls` module docs) in continuity only, the no-slip ghost in every other term: the
    /// even extension carries ∂u/∂x across the wall unchanged and the odd one ∂v/∂y, so a
    /// solenoidal fluid field meets a solenoidal ghost field. With free-slip walls it is `ghost`.
    /// Measured worse than `normal` near a wall (`tests/walls.rs`): ũ is one average per wall
    /// particle, not the field at its mirror point, so the extension overshoots.
    Mirror,
}

/// Velocity condition at a wall.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Slip {
    /// The extrapolated (ghost) velocity `2 v_w − ũ` in every pair term (Adami 2012 eq. 23).
    NoSlip,
    /// Only the wall-normal part mirrored: no penetration, no shear.
    FreeSlip,
}

/// Fluid properties.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Fluid {
    /// Reference density ρ0 (kg/m³).
    pub rho0: f64,
}

impl Default for Fluid {
    fn default() -> Self {
        Fluid { rho0: 1.0 }
    }
}

/// Laminar viscous operator.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ViscosityForm {
    /// Morris, Fox & Zhu (1997).
    Morris,
    /// Monaghan–Cleary–Gingold (Cleary & Monaghan 1999), `2(d+2)` prefactor.
    MonaghanCleary,
}

/// How summation-density runs set their particle masses.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum SummationMass {
    /// `m_i = ρ_i,exact / Σ_j W_ij` at the initial positions: the summed density is the exact
    /// initial density, so the EOS pressure is the flow's initial pressure (no start-up
    /// transient from the lattice's kernel-sum error or the lost pressure field).
    KernelSum,
    /// `m_i = ρ0 Δx^d` (uniform): the initial density is whatever the lattice sums to, and the
    /// initial pressure field is lost (the behaviour before 2026-12-16, kept for comparison).
    Uniform,
}

/// Where the host's pair passes get the pair geometry (`x_ij`, r, W, F); results are the same
/// bits either way, only the speed differs.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum PairGeometry {
    /// `stored` unless plain WCSPH's one pass reads it and it exceeds
    /// `neighbours::STORE_LIMIT_BYTES` (not in 2D with the AVX2 lanes), or it exceeds
    /// `neighbours::STORE_MAX_BYTES`; in 3D with the lanes `indices` with the quintic spline,
    /// else `indexed`, but `computed` for plain WCSPH's one pass (no geometry pass); stored whenever the walls read it, and with a closure's pair phase
    /// while it fits half the machine's memory (`sim::closure_store_bytes`; beyond, indexed,
    /// the pair phase getting each chunk's geometry as it runs). With a closure never
    /// `computed` (its view needs an active list): indexed past the bounds where the AVX2
    /// lanes run, stored elsewhere.
    Auto,
    /// Computed once per step for the pairs within the support and stored (`dim + 3` f64 and
    /// an index per listed pair).
    Stored,
    /// Computed by each pass from the positions (no per-pair array).
    Computed,
    /// The pairs within the support listed once per step (an index and a shift code per
    /// pair), each pass recomputing their geometry: the stored list's pairs at a tenth of its
    /// memory traffic. Stored instead where the walls read the geometry.
    Indexed,
    /// As `indexed`, without W and F either (an index and a shift code per pair): each pass
    /// recomputes the kernel too (the 3D force lanes in AVX2 for the quintic spline).
    Indices,
}

impl PairGeometry {
    /// `indexed` or `indices`: the active list holds the pairs' indices (and maybe W and F).
    pub fn is_indexed(self) -> bool {
        matches!(self, PairGeometry::Indexed | PairGeometry::Indices)
    }
}

/// Whether the derived fields (∇ρ, ∇u, ⟨u⟩) are computed inside the geometry pass, each
/// particle's right after its row (same bits; a speed trade only). Only where the geometry is
/// stored and nothing changes the state between the two passes (no summation density, no
/// walls); elsewhere the separate pass runs whatever the setting.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum FuseDerived {
    /// Fused in 3D, where it measured faster; not in 2D, where it made no measurable difference.
    Auto,
    /// Fused whenever possible.
    On,
    /// Never fused.
    Off,
}

/// Discretisation settings.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Sph {
    /// The time-integration scheme by name (`crate::scheme::SCHEMES`).
    pub scheme: String,
    /// Kernel family.
    pub kernel: KernelKind,
    /// Stored or computed pair geometry (a speed trade only).
    pub pair_geometry: PairGeometry,
    /// Derived fields inside the geometry pass or after it (a speed trade only).
    pub fuse_derived: FuseDerived,
    /// h / Δx.
    pub h_over_dx: f64,
    /// Artificial speed of sound c0 (m/s).
    pub c0: f64,
    /// Density: continuity or summation.
    pub density: DensityMode,
    /// δ-SPH density-diffusion coefficient (0: off; 0.1 typical).
    pub delta_sph: f64,
    /// Viscous operator form.
    pub viscosity: ViscosityForm,
    /// Monaghan artificial viscosity α (0: off).
    pub artificial_viscosity: f64,
    /// Particle-shifting strength ζ (0: off; 1: Sun et al. 2017, δu = −ζ 2hU Σ…, see physics.rs).
    pub shifting: f64,
    /// Verlet skin as a fraction of the kernel support: the list holds pairs within
    /// support·(1 + skin) and is rebuilt when a particle has moved half the skin (0: every step).
    pub verlet_skin: f64,
    /// Masses of a summation-density run (ignored with continuity, where `m = ρ Δx^d`).
    pub summation_mass: SummationMass,
    /// Regularisation of the pair terms' 1/(r² + η²), as η²/h² (Morris et al. 1997: 0.01). It
    /// biases the viscous operator low by about η²/r² (0.8 % at 0.01 on a lattice with h = Δx):
    /// the wall-bounded laminar cases, whose convergence it would floor, use 1e-4.
    pub eta2: f64,
}

impl Default for Sph {
    fn default() -> Self {
        Sph {
            scheme: "wcsph_kdk".into(),
            kernel: KernelKind::Quintic,
            pair_geometry: PairGeometry::Auto,
            fuse_derived: FuseDerived::Auto,
            h_over_dx: 1.0,
            c0: 10.0,
            density: DensityMode::Continuity,
            delta_sph: 0.0,
            viscosity: ViscosityForm::Morris,
            artificial_viscosity: 0.0,
            shifting: 0.0,
            verlet_skin: 0.1,
            summation_mass: SummationMass::KernelSum,
            eta2: 0.01,
        }
    }
}

/// Equation of state `p = B[(ρ/ρ0)^γ − 1] + p_b`, `B = ρ0 c0²/γ`.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Eos {
    /// γ (1: linear EOS).
    pub gamma: f64,
    /// Background pressure p_b (Pa).
    pub background_pressure: f64,
}

impl Default for Eos {
    fn default() -> Self {
        Eos {
            gamma: 1.0,
            background_pressure: 0.0,
        }
    }
}

/// Time-step control: `dt = min(cfl h/(c0+|u|max), viscous h²/ν_max, force sqrt(h/|a|max), closure)`.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Time {
    /// Acoustic CFL number.
    pub cfl: f64,
    /// Viscous limit factor C_ν of `dt ≤ C_ν h²/(κ ν_max)`, κ = 1 for Morris's operator and 3
    /// for Monaghan–Cleary–Gingold's (its longitudinal modes decay 3× as fast; scheme/mod.rs).
    pub viscous: f64,
    /// Force limit factor.
    pub force: f64,
    /// Upper bound on dt (s); 0: none.
    pub dt_max: f64,
    /// Stop after this many steps (0: no limit); the run is then marked incomplete in the summary.
    pub max_steps: u64,
    /// The run is unstable when the kinetic energy exceeds this multiple of its initial value
    /// (the shipped flows only decay or conserve energy; 0: no check).
    pub energy_growth_limit: f64,
}

impl Default for Time {
    fn default() -> Self {
        Time {
            cfl: 0.25,
            viscous: 0.125,
            force: 0.25,
            dt_max: 0.0,
            max_steps: 0,
            energy_growth_limit: 1.25,
        }
    }
}

/// Output settings.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Output {
    /// Interval between `energy.csv` rows (s).
    pub every: f64,
    /// Interval between VTK snapshots (s); 0: only the first and last.
    pub snapshot_every: f64,
    /// Write VTK snapshots at all.
    pub snapshots: bool,
}

impl Default for Output {
    fn default() -> Self {
        Output {
            every: 0.02,
            snapshot_every: 0.0,
            snapshots: true,
        }
    }
}

/// Which closure to load.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClosureSel {
    /// Closure name; the library `lib<name>.so` is searched on the plugin path.
    #[serde(default)]
    pub name: Option<String>,
    /// Library file: a bare name is searched on the plugin path, a path with a folder is taken
    /// relative to the case file.
    #[serde(default)]
    pub library: Option<String>,
    /// The closure's own parameters.
    #[serde(default)]
    pub params: toml::Table,
}

/// A loaded case: the typed case plus where it came from.
#[derive(Clone, Debug)]
pub struct LoadedCase {
    /// The case.
    pub case: Case,
    /// The file it was read from.
    pub path: PathBuf,
    /// Its folder (relative library paths resolve against it).
    pub dir: PathBuf,
    /// The effective case (overrides applied) as TOML.
    pub effective_toml: String,
}

/// Largest particle count accepted (beyond 4 GiB of pair geometry it is computed, not stored:
/// the state then holds about 1.4 kB per particle in 3D and 0.45 kB in 2D, `tsph bench`).
pub const MAX_PARTICLES: u64 = 50_000_000;

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    const OK: &str = "dimension = 2\nresolution = 20\nt_end = 0.1\n[flow]\nkind = \"taylor_green_2d\"\nreynolds = 100.0\n";

    fn load_s(text: &str, sets: &[&str]) -> Result<LoadedCase, String> {
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        load_str(text, Path::new("cases/x.toml"), &sets)
    }

    #[test]
    fn defaults_fill_in_and_set_overrides() {
        let c = load_s(
            OK,
            &[
                "resolution=40",
                "sph.kernel=wendland_c2",
                "flow.reynolds=inf",
            ],
        )
        .unwrap()
        .case;
        assert_eq!(c.resolution, 40);
        assert_eq!(c.sph.kernel, KernelKind::WendlandC2);
        assert!(c.flow.reynolds.is_infinite());
        assert_eq!(c.sph.c0, 10.0);
        assert_eq!(c.name, "x");
    }

    #[test]
    fn syntax_error_gives_line_and_column() {
        let e = load_s("dimension = 2\nresolution = = 3\n", &[]).unwrap_err();
        assert!(e.starts_with("cases/x.toml:2:"), "{e}");
    }

    #[test]
    fn unknown_key_is_named_with_its_line() {
        let e = load_s(&format!("{OK}[sph]\nkernal = \"cubic\"\n"), &[]).unwrap_err();
        assert!(e.contains("kernal"), "{e}");
        assert!(e.contains(":8:1"), "{e}");
    }

    #[test]
    fn out_of_range_values_are_refused_with_the_key() {
        for (set, key) in [
            ("resolution=0", "resolution"),
            ("resolution=-3", "resolution"),
            ("sph.c0=0", "sph.c0"),
            ("flow.reynolds=-5", "flow.reynolds"),
            ("flow.reynolds=nan", "flow.reynolds"),
            ("t_end=inf", "t_end"),
            ("sph.h_over_dx=5", "resolution"),
            ("resolution=100000", "resolution"),
        ] {
            let e = load_s(OK, &[set]).unwrap_err();
            assert!(e.contains(key), "{set}: {e}");
        }
        let e = load_s(OK, &["resolution=100000"]).unwrap_err();
        assert!(e.contains("GiB"), "{e}");
    }
}
