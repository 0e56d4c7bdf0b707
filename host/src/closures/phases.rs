//! The closure's phases as the host runs them on a [`Sim`]: init and `pre` before the host's
//! pair loop, the pair stages, `post` and the dt bound after it, the post-integration `step`
//! hook, and the closure's energy and monitors for the diagnostics. Each phase is one pass over
//! chunks of [`CHUNK`] particles on the host's pool, one boundary crossing per chunk.

use super::{ChunkBufs, Instance, PhaseIn};
use crate::neighbours::{Indexed, CHUNK};
use crate::sim::{phase_name, Sim};
use abi_stable::std_types::RSlice;
use rayon::prelude::*;
use std::cell::RefCell;
use std::time::Instant;
use tsph_sdk::abi::StepInfo;
use tsph_sdk::{phase, Dim, Vector};

impl<D: Dim> Sim<D> {
    /// The closure's init phase (first evaluation only) and its `pre` phase.
    pub(crate) fn closure_before_forces(&mut self, info: StepInfo) -> Result<(), String> {
        if self.step == 0
            && !self.initialised
            && self
                .closure
                .as_ref()
                .is_some_and(|c| c.has_phase(phase::INIT))
        {
            self.closure_phase(StepInfo {
                phase: phase::INIT,
                ..info
            })?;
        }
        self.initialised = true;
        if self
            .closure
            .as_ref()
            .is_some_and(|c| c.has_phase(phase::PRE))
        {
            let t = Instant::now();
            self.closure_phase(StepInfo {
                phase: phase::PRE,
                ..info
            })?;
            self.times.closure_pre += t.elapsed().as_secs_f64();
        }
        Ok(())
    }

    /// The closure's pair stages, `post` and time-step bound; returns the pair passes run.
    pub(crate) fn closure_after_forces(&mut self, info: StepInfo) -> Result<u64, String> {
        let mut passes = 0;
        if self
            .closure
            .as_ref()
            .is_some_and(|c| c.has_phase(phase::PAIR))
        {
            let t = Instant::now();
            let stages = self.closure.as_ref().map_or(1, |c| c.spec.pair_stages);
            for stage in 0..stages {
                self.closure_phase(StepInfo {
                    phase: phase::PAIR,
                    stage,
                    ..info
                })?;
                passes += 1;
            }
            self.times.closure_pair += t.elapsed().as_secs_f64();
        }
        let t3 = Instant::now();
        if self
            .closure
            .as_ref()
            .is_some_and(|c| c.has_phase(phase::POST))
        {
            self.closure_phase(StepInfo {
                phase: phase::POST,
                ..info
            })?;
        }
        self.closure_dt = f64::INFINITY;
        if self
            .closure
            .as_ref()
            .is_some_and(|c| c.has_phase(phase::DT))
        {
            self.closure_dt = self.closure_phase(StepInfo {
                phase: phase::DT,
                ..info
            })?;
        }
        self.times.closure_post += t3.elapsed().as_secs_f64();
        Ok(passes)
    }

    /// Runs one closure phase over all chunks on the host's pool. Returns the min dt bound.
    pub(crate) fn closure_phase(&mut self, info: StepInfo) -> Result<f64, String> {
        let Some(inst) = self.closure.take() else {
            return Ok(f64::INFINITY);
        };
        let r = self.closure_phase_with(&inst, info);
        self.closure = Some(inst);
        r.map_err(|e| {
            format!(
                "closure `{}` failed in phase {} at step {}: {e}",
                self.closure.as_ref().unwrap().info.name,
                phase_name(info.phase),
                self.step
            )
        })
    }

    pub(crate) fn closure_phase_with(
        &mut self,
        inst: &Instance,
        info: StepInfo,
    ) -> Result<f64, String> {
        let n = self.n();
        // Recomputed from the current fields before every phase: a function of the state, so
        // restarts stay exact.
        let reductions = inst.reductions(&self.fields);
        let dim = D::D;
        let nc = inst.ncomp(dim);
        // Copies into buffers kept between calls (`PhaseScratch`): no per-particle allocation.
        let mut scratch = std::mem::take(&mut self.phase_scratch);
        let PhaseScratch {
            acc: host_acc,
            fields: computed_out,
            nu_t: nu_t_out,
        } = &mut scratch;
        if info.phase == phase::POST || info.phase == phase::DT {
            host_acc.clone_from(&self.acc);
        } else {
            host_acc.clear();
        }
        // Outputs of computed fields start from their current value and replace it after the
        // phase; integrated fields accumulate into their rates.
        // In the step and init phases every field's value is offered and replaced.
        let values = info.phase == phase::STEP || info.phase == phase::INIT;
        let computed: Vec<bool> = (0..nc.len())
            .map(|k| !inst.integrated(k) || values)
            .collect();
        computed_out.resize_with(nc.len(), Vec::new);
        for (k, out) in computed_out.iter_mut().enumerate() {
            if computed[k] {
                out.clone_from(&self.fields[k]);
            }
        }
        nu_t_out.clone_from(&self.nu_t);
        let dt_min;
        {
            let inp = PhaseIn {
                info,
                id: &self.id,
                pos: bytemuck::cast_slice(&self.pos),
                vel: bytemuck::cast_slice(&self.vel),
                rho: &self.rho,
                p: &self.p,
                mass: &self.mass,
                nu_t: &self.nu_t,
                acc: bytemuck::cast_slice(host_acc.as_slice()),
                nbr_start: &self.nb.astart,
                nbr_end: &self.nb.aend,
                nbr_j: &self.nb.aj,
                grad_v: bytemuck::cast_slice(&self.derived.grad_v),
                smoothed_v: bytemuck::cast_slice(&self.derived.smoothed_v),
                grad_smoothed_v: bytemuck::cast_slice(&self.derived.grad_smoothed_v),
                grad_rho: bytemuck::cast_slice(&self.derived.grad_rho),
                fields: self.fields.iter().map(|f| f.as_slice()).collect(),
                reductions: &reductions,
                kind: &self.kind,
                wall: &self.wall_distance,
            };
            let fields_in: Vec<RSlice<'_, f64>> =
                inp.fields.iter().map(|f| RSlice::from_slice(f)).collect();
            let work = chunk_work::<D>(
                n,
                [&mut self.acc, &mut self.shift],
                &mut self.drho,
                nu_t_out,
                computed_out
                    .iter_mut()
                    .zip(&mut self.rates)
                    .zip(&nc)
                    .zip(&computed),
            );
            // The pair phase reads the pairs' geometry: the stored list's, or an indexed
            // list's written chunk by chunk into a scratch window (SDK 0.6); no other phase
            // reads it.
            let pair = info.phase == phase::PAIR;
            let stored: &[f64] = if pair && self.nb.stored {
                &self.nb.geom
            } else {
                &[]
            };
            let ix = (pair && self.nb.indexed)
                .then(|| Indexed::<D>::new(&self.nb, &self.grid, &self.kernel, &self.pos));
            let results: Vec<Result<f64, String>> = work
                .into_par_iter()
                .map(|b| match &ix {
                    Some(ix) => {
                        let rows = b.start..b.start + b.drho.len();
                        with_window(ix, rows, |g| inst.call(&inp, &fields_in, b, g))
                    }
                    None => inst.call(&inp, &fields_in, b, (stored, 0)),
                })
                .collect();
            let mut m = f64::INFINITY;
            for r in results {
                m = m.min(r?);
            }
            dt_min = m;
        }
        for (k, co) in computed_out.iter_mut().enumerate() {
            if computed[k] {
                std::mem::swap(&mut self.fields[k], co);
            }
        }
        std::mem::swap(&mut self.nu_t, nu_t_out);
        self.phase_scratch = scratch;
        Ok(dt_min)
    }

    /// The post-integration hook (`phase::STEP`): the closure's velocity increments are added
    /// once and its fields' values replaced. The host's acceleration, density rate and shift
    /// of the last evaluation are kept aside (the next step's first kick needs them).
    pub fn closure_step(&mut self, dt: f64) -> Result<(), String> {
        if !self
            .closure
            .as_ref()
            .is_some_and(|c| c.has_phase(phase::STEP))
        {
            return Ok(());
        }
        let t = Instant::now();
        // The step phase writes into scratch buffers swapped in for acc, drho and shift
        // (allocated once, zeroed each step), so the last evaluation's rates stay intact.
        let n = self.n();
        let (acc_s, drho_s, shift_s) = &mut self.step_scratch;
        if acc_s.len() != n {
            *acc_s = vec![D::V::ZERO; n];
            *drho_s = vec![0.0; n];
            *shift_s = vec![D::V::ZERO; n];
        }
        acc_s.par_iter_mut().for_each(|a| *a = D::V::ZERO);
        drho_s.par_iter_mut().for_each(|a| *a = 0.0);
        shift_s.par_iter_mut().for_each(|a| *a = D::V::ZERO);
        self.swap_step_scratch();
        let r = self.closure_phase(self.step_info(phase::STEP, dt));
        self.swap_step_scratch();
        r?;
        for &i in &self.wall_index {
            self.step_scratch.0[i as usize] = D::V::ZERO;
        }
        self.vel
            .par_iter_mut()
            .zip(self.step_scratch.0.par_iter())
            .for_each(|(v, d)| *v += *d);
        self.times.closure_post += t.elapsed().as_secs_f64();
        Ok(())
    }

    pub(crate) fn swap_step_scratch(&mut self) {
        std::mem::swap(&mut self.acc, &mut self.step_scratch.0);
        std::mem::swap(&mut self.drho, &mut self.step_scratch.1);
        std::mem::swap(&mut self.shift, &mut self.step_scratch.2);
    }

    /// The step values a closure phase sees.
    pub(crate) fn step_info(&self, phase: u32, dt: f64) -> StepInfo {
        StepInfo {
            phase,
            dim: D::D as u32,
            step: self.step,
            t: self.t,
            dt,
            seed: self.case.seed,
            n: self.n() as u64,
            stage: 0,
        }
    }

    /// The closure's energy `Σ m e` over fluid particles (`Spec::energy_field`; 0 without one)
    /// and its monitored reductions of the current field values (`Spec::monitors`).
    pub fn closure_energy_and_monitors(&self) -> (f64, Vec<f64>) {
        let Some(inst) = &self.closure else {
            return (0.0, Vec::new());
        };
        let e = inst.spec.energy_field.map_or(0.0, |k| {
            (0..self.n())
                .filter(|&i| self.is_fluid(i))
                .map(|i| self.mass[i] * self.fields[k][i])
                .sum()
        });
        let red = inst.reductions(&self.fields);
        let mon = inst
            .spec
            .monitors
            .iter()
            .map(|m| red[m.reduction])
            .collect();
        (e, mon)
    }
}

/// One phase's chunk-local output slices, chunk by chunk: the acceleration and shift, the
/// density rate, ν_t, and each field's values (computed) or rates (integrated).
fn chunk_work<'a, D: Dim>(
    n: usize,
    [acc, shift]: [&'a mut Vec<D::V>; 2],
    drho: &'a mut [f64],
    nu_t: &'a mut [f64],
    fields: impl Iterator<Item = (((&'a mut Vec<f64>, &'a mut Vec<f64>), &'a usize), &'a bool)>,
) -> Vec<ChunkBufs<'a>> {
    let dim = D::D;
    let mut acc_it = bytemuck::cast_slice_mut::<D::V, f64>(acc).chunks_mut(CHUNK * dim);
    let mut shift_it = bytemuck::cast_slice_mut::<D::V, f64>(shift).chunks_mut(CHUNK * dim);
    let mut drho_it = drho.chunks_mut(CHUNK);
    let mut nut_it = nu_t.chunks_mut(CHUNK);
    let mut field_its: Vec<_> = fields
        .map(|(((value, rate), &c), &computed)| {
            if computed {
                value.chunks_mut(CHUNK * c)
            } else {
                rate.chunks_mut(CHUNK * c)
            }
        })
        .collect();
    (0..n.div_ceil(CHUNK))
        .map(|c| ChunkBufs {
            start: c * CHUNK,
            acc: acc_it.next().unwrap(),
            drho: drho_it.next().unwrap(),
            shift: shift_it.next().unwrap(),
            nu_t: nut_it.next().unwrap_or(&mut []),
            fields: field_its
                .iter_mut()
                .map(|it| it.next().unwrap_or(&mut []))
                .collect(),
        })
        .collect()
}

thread_local! {
    /// Each pool thread's scratch window of pair geometry (`with_window`), kept between calls.
    static WINDOW: RefCell<Vec<f64>> = const { RefCell::new(Vec::new()) };
}

/// Runs `call` with the geometry of the rows `rows` of the indexed list `ix` written into this
/// thread's scratch window, as `(window, first entry)`: the entries from the rows' first to
/// their last, `dim + 3` values each (`x_ij`, r, W, F; `Indexed::write_rows`, the stored
/// list's bits). The gaps between rows are left as they were (no pass reads them).
fn with_window<D: Dim, R>(
    ix: &Indexed<'_, D>,
    rows: std::ops::Range<usize>,
    call: impl FnOnce((&[f64], u64)) -> R,
) -> R {
    let stride = D::D + 3;
    let lo = rows.clone().map(|i| ix.astart[i]).min().unwrap_or(0) as usize;
    let hi = rows.clone().map(|i| ix.aend[i]).max().unwrap_or(0) as usize;
    WINDOW.with(|w| {
        let mut w = w.borrow_mut();
        w.resize(hi.saturating_sub(lo) * stride, 0.0);
        ix.write_rows(rows, lo, &mut w);
        call((&w, lo as u64))
    })
}

/// What a closure phase copies (the host's acceleration for `post` and `dt`, the computed
/// fields and ν_t it replaces), kept in [`Sim`] between calls: `clone_from` reuses the
/// buffers, and the swaps at the end hand the old arrays back for the next call.
pub struct PhaseScratch<D: Dim> {
    acc: Vec<D::V>,
    fields: Vec<Vec<f64>>,
    nu_t: Vec<f64>,
}

impl<D: Dim> Default for PhaseScratch<D> {
    fn default() -> Self {
        PhaseScratch {
            acc: Vec::new(),
            fields: Vec::new(),
            nu_t: Vec::new(),
        }
    }
}
