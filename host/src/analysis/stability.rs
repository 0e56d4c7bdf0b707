//! The blow-up checks of a state: what is non-finite or out of range, and which particles.

use crate::sim::Sim;
use rayon::prelude::*;
use tsph_sdk::{Dim, Vector};

/// What the blow-up checks found.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Instability {
    /// Which check failed.
    pub check: String,
    /// The first field affected.
    pub field: String,
    /// Ids of the first particles affected.
    pub particles: Vec<u64>,
    /// Their current indices.
    #[serde(skip)]
    pub indices: Vec<usize>,
    /// One line for the user.
    pub detail: String,
}

impl<D: Dim> Sim<D> {
    /// The first particles with a non-finite or out-of-range value (up to 8, in index order),
    /// and what is wrong with the first. Checks: non-finite position, velocity, acceleration,
    /// density or closure field; density ratio outside (0, 10]; a step longer than a cell.
    pub fn check_state(&self) -> Option<Instability> {
        let cell = self.grid.cell_size[..D::D]
            .iter()
            .cloned()
            .fold(f64::INFINITY, f64::min);
        let fields = &self.fields;
        let bad_fields = |i: usize| -> Option<usize> {
            fields.iter().position(|f| {
                let c = f.len() / self.n().max(1);
                f[i * c..(i + 1) * c].iter().any(|x| !x.is_finite())
            })
        };
        let is_bad = |i: usize| {
            !(self.vel[i].finite()
                && self.acc[i].finite()
                && self.rho[i].is_finite()
                && self.pos[i].finite())
                || !(self.rho[i] > 0.0)
                || self.rho[i] / self.pr.rho0 > 10.0
                || (!self.nu_t.is_empty() && !self.nu_t[i].is_finite())
                || bad_fields(i).is_some()
        };
        let first = (0..self.n()).into_par_iter().find_first(|&i| is_bad(i));
        if first.is_none() {
            if let Some(c) = self.wall_crossing() {
                return Some(c);
            }
        }
        let Some(bad) = first else {
            if self.max_step_disp > cell {
                return Some(Instability {
                    check: "particle moved more than a cell in one step".into(),
                    field: "position".into(),
                    particles: Vec::new(),
                    indices: Vec::new(),
                    detail: format!(
                        "a particle moved {:.3e} in one step (cell {:.3e})",
                        self.max_step_disp, cell
                    ),
                });
            }
            return None;
        };
        let (check, field) = if !self.pos[bad].finite() {
            ("non-finite value", "position".to_string())
        } else if !self.vel[bad].finite() {
            ("non-finite value", "velocity".to_string())
        } else if !self.acc[bad].finite() {
            ("non-finite value", "acceleration".to_string())
        } else if !self.rho[bad].is_finite() {
            ("non-finite value", "density".to_string())
        } else if !self.nu_t.is_empty() && !self.nu_t[bad].is_finite() {
            ("non-finite value", "nu_t".to_string())
        } else if let Some(k) = bad_fields(bad) {
            (
                "non-finite value",
                self.closure
                    .as_ref()
                    .map(|c| c.spec.fields[k].name.clone())
                    .unwrap_or_default(),
            )
        } else {
            ("density ratio out of range (0, 10]", "density".to_string())
        };
        let indices: Vec<usize> = (bad..self.n()).filter(|&i| is_bad(i)).take(8).collect();
        Some(Instability {
            check: check.into(),
            field: field.clone(),
            particles: indices.iter().map(|&i| self.id[i]).collect(),
            detail: format!(
                "{check}: {field} at particle id {} (x = {:?}, rho = {:e})",
                self.id[bad], self.pos[bad], self.rho[bad]
            ),
            indices,
        })
    }

    /// Fluid particles outside the fluid region along the wall axis (they went through a wall).
    pub(crate) fn wall_crossing(&self) -> Option<Instability> {
        let w = self.layout.walls?;
        let (ax, surface) = (w.spec.axis, w.offset);
        // A fluid particle has crossed when its centre is past the first wall layer's, half a
        // spacing beyond the wall surface: up to there every wall particle lies on the far side
        // and the wall's pressure pushes it back (a particle touching the surface is common in
        // a turbulent channel and returns); past it the wall no longer confines it.
        let half = 0.5 * w.offset / w.layers as f64;
        let (lo, hi) = (surface - half, surface + self.layout.fluid_box[ax] + half);
        let outside = |i: usize| {
            let y = self.grid.wrap(self.pos[i]).get(ax);
            self.is_fluid(i) && !(lo..=hi).contains(&y)
        };
        // Every step: a parallel search for the first, then the next few in order.
        let first = (0..self.n()).into_par_iter().find_first(|&i| outside(i))?;
        let out: Vec<usize> = (first..self.n()).filter(|&i| outside(i)).take(8).collect();
        Some(Instability {
            check: "fluid particle crossed a wall".into(),
            field: "position".into(),
            particles: out.iter().map(|&i| self.id[i]).collect(),
            detail: format!(
                "fluid particle id {} is outside the walls (x = {:?}, past the first wall layer: allowed {lo:.4e}..{hi:.4e} along axis {ax})",
                self.id[first], self.pos[first]
            ),
            indices: out,
        })
    }
}
