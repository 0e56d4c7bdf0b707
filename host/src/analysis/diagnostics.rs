//! The diagnostics of one state: the row of `energy.csv` ([`Diag`]) and the dissipation
//! series of a finished table.

use crate::physics::{self, Derived, DerivedNeeds};
use crate::sim::Sim;
use tsph_sdk::{Dim, Matrix, Vector};

/// One row of `energy.csv`.
#[derive(Clone, Debug, Default)]
pub struct Diag {
    /// Time.
    pub t: f64,
    /// Kinetic energy per unit mass of the box, `Σ m ½|u|² / (ρ0 |Ω|)`.
    pub kinetic_energy: f64,
    /// Exact value (NaN where unknown).
    pub kinetic_energy_exact: f64,
    /// −dE/dt from the time series (backward difference while running, central in the final file).
    pub dissipation: f64,
    /// Enstrophy `ζ = (1/|Ω|) Σ V ½|ω|²`.
    pub enstrophy: f64,
    /// `2 ν ζ`.
    pub dissipation_enstrophy: f64,
    /// `(1/|Ω|) Σ V 2 ν_t S:S` (NaN without an eddy viscosity).
    pub dissipation_model: f64,
    /// Total momentum `Σ m u`.
    pub momentum: [f64; 3],
    /// EOS (compressional) energy `(1/(ρ0|Ω|)) Σ m e(ρ)`, normalised as `kinetic_energy`.
    pub compressional_energy: f64,
    /// The closure's part of the kinetic energy (`Spec::energy_field`), `(1/(ρ0|Ω|)) Σ m e`,
    /// normalised as `kinetic_energy` (0 without one).
    pub model_energy: f64,
    /// The closure's monitored reductions (`Spec::monitors`), in declaration order; stored in
    /// checkpoints as their own array.
    pub monitors: Vec<f64>,
    /// max |u| / c0.
    pub max_mach: f64,
    /// Step.
    pub step: u64,
    /// Time step.
    pub dt: f64,
}

impl Diag {
    /// Kinetic + compressional + model energy: the invariant of an inviscid run.
    pub fn total_energy(&self) -> f64 {
        self.kinetic_energy + self.compressional_energy + self.model_energy
    }

    /// Values per row in a checkpoint.
    pub const ROW: usize = 15;

    /// The row as stored in a checkpoint (raw f64, NaN and ∞ kept).
    pub fn to_row(&self) -> [f64; Self::ROW] {
        let m = self.momentum;
        [
            self.step as f64,
            self.t,
            self.kinetic_energy,
            self.kinetic_energy_exact,
            self.dissipation,
            self.enstrophy,
            self.dissipation_enstrophy,
            self.dissipation_model,
            m[0],
            m[1],
            m[2],
            self.max_mach,
            self.dt,
            self.compressional_energy,
            self.model_energy,
        ]
    }

    /// Inverse of [`Diag::to_row`].
    pub fn from_row(r: &[f64; Self::ROW]) -> Diag {
        Diag {
            step: r[0] as u64,
            t: r[1],
            kinetic_energy: r[2],
            kinetic_energy_exact: r[3],
            dissipation: r[4],
            enstrophy: r[5],
            dissipation_enstrophy: r[6],
            dissipation_model: r[7],
            momentum: [r[8], r[9], r[10]],
            max_mach: r[11],
            dt: r[12],
            compressional_energy: r[13],
            model_energy: r[14],
            monitors: Vec::new(),
        }
    }
}

/// Computes the diagnostics of the current state (vorticity from a fresh plain-gradient pass).
pub fn diagnostics<D: Dim>(sim: &Sim<D>, exact_e: Option<f64>, dt: f64) -> Diag {
    let mut e = 0.0;
    let mut mom = [0.0; 3];
    let mut vmax2: f64 = 0.0;
    let mut ec = 0.0;
    for i in (0..sim.n()).filter(|&i| sim.is_fluid(i)) {
        let v = sim.vel[i];
        let m = sim.mass[i];
        let v2 = v.norm2();
        e += 0.5 * m * v2;
        ec += m * sim.pr.internal_energy(sim.rho[i]);
        vmax2 = vmax2.max(v2);
        for d in 0..D::D {
            mom[d] += m * v.get(d);
        }
    }
    let (zeta, eps_model) = sim.enstrophy_and_model_dissipation();
    let (em, monitors) = sim.closure_energy_and_monitors();
    let vol = sim.box_volume();
    Diag {
        t: sim.t,
        kinetic_energy: e / (sim.pr.rho0 * vol),
        kinetic_energy_exact: exact_e.unwrap_or(f64::NAN),
        dissipation: f64::NAN,
        enstrophy: zeta,
        dissipation_enstrophy: 2.0 * sim.pr.nu * zeta,
        dissipation_model: eps_model,
        momentum: mom,
        compressional_energy: ec / (sim.pr.rho0 * vol),
        model_energy: em / (sim.pr.rho0 * vol),
        monitors,
        max_mach: vmax2.sqrt() / sim.pr.c0,
        step: sim.step,
        dt,
    }
}

/// −dE/dt at each row: central differences inside (non-uniform spacing), one-sided at the ends.
pub fn dissipation_series(rows: &mut [Diag]) {
    let n = rows.len();
    if n < 2 {
        return;
    }
    let e: Vec<(f64, f64)> = rows.iter().map(|r| (r.t, r.kinetic_energy)).collect();
    for k in 0..n {
        let (a, b) = if k == 0 {
            (0, 1)
        } else if k == n - 1 {
            (n - 2, n - 1)
        } else {
            (k - 1, k + 1)
        };
        rows[k].dissipation = -(e[b].1 - e[a].1) / (e[b].0 - e[a].0);
    }
}

impl<D: Dim> Sim<D> {
    /// Enstrophy `(1/|Ω|) Σ V ½|ω|²` and model dissipation `(1/|Ω|) Σ V 2 ν_t S:S` (NaN without
    /// an eddy viscosity), from a plain velocity gradient of the current velocities.
    pub fn enstrophy_and_model_dissipation(&self) -> (f64, f64) {
        let mut d = Derived::<D>::default();
        let need = DerivedNeeds {
            grad_v: true,
            ..Default::default()
        };
        crate::with_geom!(&self.nb, &self.grid, &self.kernel, &self.pos, |g| {
            physics::derived::<D, _>(&self.pr, g, &self.vel, &self.rho, &self.mass, need, &mut d)
        });
        let (mut z, mut em) = (0.0, 0.0);
        for i in (0..self.n()).filter(|&i| self.is_fluid(i)) {
            let g = d.grad_v[i];
            let vol = self.mass[i] / self.rho[i];
            // |ω|² = 2 R:R with R the antisymmetric part.
            let r = (g - g.tr()) * 0.5;
            z += vol * r.ddot(&r);
            if !self.nu_t.is_empty() {
                let s = g.sym();
                em += vol * 2.0 * self.nu_t[i] * s.ddot(&s);
            }
        }
        let v = self.box_volume();
        (
            z / v,
            if self.nu_t.is_empty() {
                f64::NAN
            } else {
                em / v
            },
        )
    }
}
