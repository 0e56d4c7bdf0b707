//! The state arrays of a checkpoint: what a [`Sim`] saves and restores so that a restart
//! continues bit for bit (ARCHITECTURE.md, "Restart is exact").

use super::checkpoint::{Array, Section};
use crate::neighbours;
use crate::sim::Sim;
use tsph_sdk::{Dim, Vector};

impl<D: Dim> Sim<D> {
    /// The state arrays a checkpoint holds (everything a step reads that the step does not
    /// recompute first).
    pub fn save_arrays(&self) -> Vec<(String, Section<'_>)> {
        fn f<V: bytemuck::Pod>(v: &[V]) -> Section<'_> {
            Section::F64(bytemuck::cast_slice(v))
        }
        let mut a = vec![
            ("id".to_string(), Section::U64(&self.id)),
            ("pos".to_string(), f(&self.pos)),
            ("vel".to_string(), f(&self.vel)),
            ("rho".to_string(), Section::F64(&self.rho)),
            ("mass".to_string(), Section::F64(&self.mass)),
            ("acc".to_string(), f(&self.acc)),
            ("drho".to_string(), Section::F64(&self.drho)),
            ("shift".to_string(), f(&self.shift)),
            ("nu_t".to_string(), Section::F64(&self.nu_t)),
            ("pos_ref".to_string(), f(&self.pos_ref)),
        ];
        if !self.kind.is_empty() {
            a.push(("kind".to_string(), Section::U8(&self.kind)));
            a.push(("wall_vel".to_string(), f(&self.wall_vel)));
        }
        for k in 0..self.fields.len() {
            a.push((format!("field{k}"), Section::F64(&self.fields[k])));
            a.push((format!("rate{k}"), Section::F64(&self.rates[k])));
        }
        a
    }

    /// Restores the arrays of [`Sim::save_arrays`] (lengths checked) and rebuilds the neighbour
    /// list exactly as it was: from the reference positions of its last build, which are already
    /// sorted by cell (or, from a build with another cell order, are sorted here with the state).
    pub fn load_arrays(&mut self, arrays: &[(String, Array)]) -> Result<(), String> {
        let n = self.n();
        let get = |name: &str| {
            arrays
                .iter()
                .find(|a| a.0 == name)
                .map(|a| &a.1)
                .ok_or(format!("checkpoint lacks array `{name}`"))
        };
        let fl = |name: &str, want: usize| -> Result<Vec<f64>, String> {
            match get(name)? {
                Array::F64(v) if v.len() == want => Ok(v.clone()),
                Array::F64(v) => Err(format!(
                    "checkpoint array `{name}` has {} values, this case needs {want}",
                    v.len()
                )),
                _ => Err(format!("checkpoint array `{name}` has the wrong type")),
            }
        };
        let vecs = |name: &str| -> Result<Vec<D::V>, String> {
            Ok(fl(name, n * D::D)?
                .chunks(D::D)
                .map(D::V::from_slice_)
                .collect())
        };
        self.id = match get("id")? {
            Array::U64(v) if v.len() == n => v.clone(),
            _ => return Err(format!("checkpoint array `id` does not hold {n} ids")),
        };
        self.pos = vecs("pos")?;
        self.vel = vecs("vel")?;
        self.rho = fl("rho", n)?;
        self.mass = fl("mass", n)?;
        self.acc = vecs("acc")?;
        self.drho = fl("drho", n)?;
        self.shift = vecs("shift")?;
        self.nu_t = fl("nu_t", self.nu_t.len())?;
        self.pos_ref = vecs("pos_ref")?;
        if !self.kind.is_empty() {
            self.kind = match get("kind")? {
                Array::U64(v) if v.len() == n && v.iter().all(|&k| k <= 1) => {
                    v.iter().map(|&k| k as u8).collect()
                }
                _ => {
                    return Err(format!(
                        "checkpoint array `kind` does not hold {n} particle kinds"
                    ))
                }
            };
            self.wall_vel = vecs("wall_vel")?;
            self.wall_index = crate::walls::index(&self.kind);
        }
        for k in 0..self.fields.len() {
            self.fields[k] = fl(&format!("field{k}"), self.fields[k].len())?;
            self.rates[k] = fl(&format!("rate{k}"), self.rates[k].len())?;
        }
        self.fields_half = self.fields.clone();
        self.vel_half = self.vel.clone();
        self.rho_half = self.rho.clone();
        let (perm, cell_start) = neighbours::sort_by_cell::<D>(&self.grid, &self.pos_ref);
        if perm.iter().enumerate().any(|(i, &p)| p as usize != i) {
            // Written by a build that ordered the cells otherwise (3D, before the rows of cells
            // were put on a Hilbert curve): the same state, put in this build's order.
            self.pos_ref = perm.iter().map(|&k| self.pos_ref[k as usize]).collect();
            self.permute_all(&perm);
            self.permute_rates(&perm);
            self.wall_index = crate::walls::index(&self.kind);
        }
        let pr = &self.pr;
        self.p = self.rho.iter().map(|&r| pr.pressure(r)).collect();
        neighbours::build::<D>(
            &self.grid,
            &self.stencil,
            self.kernel.support + self.skin,
            &self.pos_ref,
            cell_start,
            &mut self.nb,
        );
        if self.stores_geometry() {
            self.nb.index_only = self.indexes_geometry();
            self.nb.recompute_kernel = self.recomputes_kernel();
            neighbours::update_geometry::<D>(&self.grid, &self.kernel, &self.pos, &mut self.nb);
        }
        Ok(())
    }
}
