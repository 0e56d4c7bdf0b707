//! Test kit for closure authors: run one phase of a closure on hand-made particle data, in
//! process, through the same ABI object and chunk driver the host uses.
//!
//! ```ignore
//! let obj = tsph_sdk::create::<MyClosure>("c1 = 2.0", &scene_json)?;
//! let mut s = Inputs::<D2>::new(1000);
//! s.grad_v = vec![...];
//! let out = run_phase(&obj, &s, tsph_sdk::phase::POST)?;
//! ```

use crate::abi::{ChunkIn, ChunkOut, ClosureBox, StepInfo};
use crate::{Dim, FieldMode, Matrix, Spec, Vector};
use abi_stable::std_types::{RSlice, RSliceMut};

/// Per-particle inputs of a phase call (all arrays `n` long; empty derived arrays mean "not
/// computed"). Neighbours: `nbr[i]` lists `(j, x_ij, W, F)`.
#[derive(Clone, Debug)]
pub struct Inputs<D: Dim> {
    /// Step values (phase is set by [`run_phase`]).
    pub info: StepInfo,
    /// Ids.
    pub id: Vec<u64>,
    /// Positions.
    pub pos: Vec<D::V>,
    /// Velocities.
    pub vel: Vec<D::V>,
    /// Densities.
    pub rho: Vec<f64>,
    /// Pressures.
    pub p: Vec<f64>,
    /// Masses.
    pub mass: Vec<f64>,
    /// Eddy viscosity (empty: none).
    pub nu_t: Vec<f64>,
    /// Host acceleration (empty: none).
    pub acc: Vec<D::V>,
    /// Neighbours per particle: (j, x_ij, W, F).
    pub nbr: Vec<Vec<(usize, D::V, f64, f64)>>,
    /// Velocity gradient.
    pub grad_v: Vec<D::M>,
    /// Smoothed velocity.
    pub smoothed_v: Vec<D::V>,
    /// Gradient of the smoothed velocity.
    pub grad_smoothed_v: Vec<D::M>,
    /// Density gradient.
    pub grad_rho: Vec<D::V>,
    /// Own fields, flat, `n·components` each.
    pub fields: Vec<Vec<f64>>,
    /// Declared reductions (empty: computed from `fields` as the host does).
    pub reductions: Vec<f64>,
    /// Particle kinds, 0 fluid, 1 wall (empty: all fluid).
    pub kind: Vec<u8>,
    /// Wall distance and normal, `1 + dim` per particle (empty: none).
    pub wall: Vec<f64>,
    /// Whether the pair phase's call carries the pairs' geometry (`nbr_geom`; default true),
    /// for the chunk's rows only, as the host may pass it (SDK 0.6). Every other phase gets
    /// none whatever this says; false gives a pair phase none, which it must refuse.
    pub pair_geometry: bool,
}

impl<D: Dim> Inputs<D> {
    /// `n` particles at rest, ρ = m = 1, ids 0..n, no neighbours, dt = 1e-3, seed 1.
    pub fn new(n: usize) -> Self {
        Inputs {
            info: StepInfo {
                phase: 0,
                dim: D::D as u32,
                step: 1,
                t: 0.0,
                dt: 1e-3,
                seed: 1,
                n: n as u64,
                stage: 0,
            },
            id: (0..n as u64).collect(),
            pos: vec![D::V::ZERO; n],
            vel: vec![D::V::ZERO; n],
            rho: vec![1.0; n],
            p: vec![0.0; n],
            mass: vec![1.0; n],
            nu_t: Vec::new(),
            acc: Vec::new(),
            nbr: vec![Vec::new(); n],
            grad_v: Vec::new(),
            smoothed_v: Vec::new(),
            grad_smoothed_v: Vec::new(),
            grad_rho: Vec::new(),
            fields: Vec::new(),
            reductions: Vec::new(),
            kind: Vec::new(),
            wall: Vec::new(),
            pair_geometry: true,
        }
    }
}

/// The host's reduction of one scalar field (max and min order-free, sums in index order).
pub fn reduce(op: crate::ReduceOp, values: &[f64]) -> f64 {
    match op {
        crate::ReduceOp::Max => values.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        crate::ReduceOp::Min => values.iter().copied().fold(f64::INFINITY, f64::min),
        crate::ReduceOp::Sum => values.iter().sum(),
    }
}

/// What one phase wrote.
#[derive(Clone, Debug)]
pub struct Outputs<D: Dim> {
    /// Acceleration added.
    pub acc: Vec<D::V>,
    /// Density rate added.
    pub drho: Vec<f64>,
    /// Shift added.
    pub shift: Vec<D::V>,
    /// Eddy viscosity.
    pub nu_t: Vec<f64>,
    /// Own-field outputs (values or rates).
    pub fields: Vec<Vec<f64>>,
    /// dt bound.
    pub dt: f64,
}

/// The closure's declared spec.
pub fn spec(obj: &ClosureBox) -> Spec {
    serde_json::from_str(obj.spec_json().as_str()).unwrap_or_default()
}

/// Runs `phase` on all particles in one chunk, as the host does: computed fields start from
/// `inp.fields` (or 0), integrated fields' rates start from 0 (in the `step` phase, from the
/// values), and the acceleration, density rate and shift from 0.
pub fn run_phase<D: Dim>(
    obj: &ClosureBox,
    inp: &Inputs<D>,
    phase: u32,
) -> Result<Outputs<D>, String> {
    let sp = spec(obj);
    let n = inp.id.len();
    chunk_call(inp, &sp, phase, (0, n), |ci, co| {
        obj.run_chunk(ci, co)
            .into_result()
            .map_err(|e| e.to_string())
    })
}

/// As [`run_phase`], for particles `[start, end)` only (one chunk of a split call).
pub fn run_phase_range<D: Dim>(
    obj: &ClosureBox,
    inp: &Inputs<D>,
    phase: u32,
    range: (usize, usize),
) -> Result<Outputs<D>, String> {
    let sp = spec(obj);
    chunk_call(inp, &sp, phase, range, |ci, co| {
        obj.run_chunk(ci, co)
            .into_result()
            .map_err(|e| e.to_string())
    })
}

/// The neighbour lists as the host's arrays: first entries, ends, indices, and per pair `x_ij,
/// r, W, F`. Each list is followed by one unused entry, so that a closure reading
/// `nbr_start[i + 1]` for the end of `i`'s list (the CSR of SDK ≤ 0.4) fails here as it would in
/// the host, whose lists have gaps.
fn csr<V: Vector>(nbr: &[Vec<(usize, V, f64, f64)>]) -> (Vec<u32>, Vec<u32>, Vec<u32>, Vec<f64>) {
    let (mut start, mut end) = (Vec::new(), Vec::new());
    let mut nbr_j = Vec::new();
    let mut geom = Vec::new();
    for l in nbr {
        start.push(nbr_j.len() as u32);
        for &(j, dx, w, f) in l {
            nbr_j.push(j as u32);
            for c in 0..V::N {
                geom.push(dx.get(c));
            }
            geom.push(dx.norm());
            geom.push(w);
            geom.push(f);
        }
        end.push(nbr_j.len() as u32);
        // The gap: a pair no list owns, with NaN geometry.
        nbr_j.push(0);
        geom.extend(std::iter::repeat_n(f64::NAN, V::N + 3));
    }
    (start, end, nbr_j, geom)
}

/// The neighbour arrays of `inp` ([`csr`]) for `phase` and the chunk `lo..hi`, the geometry
/// as narrow as the host may pass it (SDK 0.6): in the pair phase only (where
/// `inp.pair_geometry` holds) and for the chunk's rows only, a window beginning at the entry
/// returned last; outside it every phase gets none.
fn neighbour_arrays<D: Dim>(
    inp: &Inputs<D>,
    phase: u32,
    (lo, hi): (usize, usize),
) -> (Vec<u32>, Vec<u32>, Vec<u32>, Vec<f64>, u64) {
    let (start, end, nbr_j, mut geom) = csr(&inp.nbr);
    if !inp.pair_geometry || phase != crate::phase::PAIR || lo == hi {
        geom.clear();
        return (start, end, nbr_j, geom, 0);
    }
    let stride = D::D + 3;
    let (a, b) = (start[lo] as usize, end[hi - 1] as usize);
    let window = geom[a * stride..b * stride].to_vec();
    (start, end, nbr_j, window, a as u64)
}

/// The closure's fields' components, their values (`inp.fields`, or 0) and the declared
/// reductions (`inp.reductions`, or computed from the values as the host does).
fn fields_of<D: Dim>(inp: &Inputs<D>, sp: &Spec) -> (Vec<usize>, Vec<Vec<f64>>, Vec<f64>) {
    let n = inp.id.len();
    let ncomp: Vec<usize> = sp.fields.iter().map(|f| f.kind.components(D::D)).collect();
    let fields_in: Vec<Vec<f64>> = ncomp
        .iter()
        .enumerate()
        .map(|(k, c)| {
            inp.fields
                .get(k)
                .cloned()
                .unwrap_or_else(|| vec![0.0; n * c])
        })
        .collect();
    let reductions: Vec<f64> = if inp.reductions.is_empty() {
        sp.reductions
            .iter()
            .map(|r| reduce(r.op, &fields_in[r.field]))
            .collect()
    } else {
        inp.reductions.clone()
    };
    (ncomp, fields_in, reductions)
}

/// Builds the chunk arrays of `inp` as the host lays them out and hands them to `call`.
fn chunk_call<D: Dim>(
    inp: &Inputs<D>,
    sp: &Spec,
    phase: u32,
    (lo, hi): (usize, usize),
    call: impl FnOnce(&ChunkIn<'_>, &mut ChunkOut<'_>) -> Result<f64, String>,
) -> Result<Outputs<D>, String> {
    let (n, len) = (inp.id.len(), hi - lo);
    let (start, end, nbr_j, geom, geom_first) = neighbour_arrays(inp, phase, (lo, hi));
    // The host passes flat f64 views of its vector and matrix arrays.
    let (pos, vel, acc_in): (&[f64], &[f64], &[f64]) = (
        bytemuck::cast_slice(&inp.pos),
        bytemuck::cast_slice(&inp.vel),
        bytemuck::cast_slice(&inp.acc),
    );
    let (gv, sv, gsv, gr): (&[f64], &[f64], &[f64], &[f64]) = (
        bytemuck::cast_slice(&inp.grad_v),
        bytemuck::cast_slice(&inp.smoothed_v),
        bytemuck::cast_slice(&inp.grad_smoothed_v),
        bytemuck::cast_slice(&inp.grad_rho),
    );
    let (ncomp, fields_in, reductions) = fields_of(inp, sp);
    let fin: Vec<RSlice<'_, f64>> = fields_in.iter().map(|f| RSlice::from_slice(f)).collect();
    let ci = ChunkIn {
        info: StepInfo {
            phase,
            n: n as u64,
            dim: D::D as u32,
            ..inp.info
        },
        start: lo as u64,
        end: hi as u64,
        id: RSlice::from_slice(&inp.id),
        pos: RSlice::from_slice(pos),
        vel: RSlice::from_slice(vel),
        rho: RSlice::from_slice(&inp.rho),
        p: RSlice::from_slice(&inp.p),
        mass: RSlice::from_slice(&inp.mass),
        nu_t: RSlice::from_slice(&inp.nu_t),
        acc: RSlice::from_slice(acc_in),
        nbr_start: RSlice::from_slice(&start),
        nbr_end: RSlice::from_slice(&end),
        nbr_j: RSlice::from_slice(&nbr_j),
        nbr_geom: RSlice::from_slice(&geom),
        nbr_geom_first: geom_first,
        grad_v: RSlice::from_slice(gv),
        smoothed_v: RSlice::from_slice(sv),
        grad_smoothed_v: RSlice::from_slice(gsv),
        grad_rho: RSlice::from_slice(gr),
        fields: RSlice::from_slice(&fin),
        reductions: RSlice::from_slice(&reductions),
        kind: RSlice::from_slice(&inp.kind),
        wall: RSlice::from_slice(&inp.wall),
    };
    let mut acc = vec![0.0; len * D::D];
    let mut drho = vec![0.0; len];
    let mut shift = vec![0.0; len * D::D];
    let mut nu_t = if sp.eddy_viscosity {
        vec![0.0; len]
    } else {
        Vec::new()
    };
    // The host zeroes the rates of integrated fields before each evaluation.
    let mut fout: Vec<Vec<f64>> = fields_in
        .iter()
        .zip(&sp.fields)
        .zip(&ncomp)
        .map(|((f, d), &c)| {
            if d.mode == FieldMode::Integrated
                && phase != crate::phase::STEP
                && phase != crate::phase::INIT
            {
                vec![0.0; len * c]
            } else {
                f[lo * c..hi * c].to_vec()
            }
        })
        .collect();
    let dt;
    {
        let mut fo: Vec<RSliceMut<'_, f64>> = fout
            .iter_mut()
            .map(|f| RSliceMut::from_mut_slice(f))
            .collect();
        let mut co = ChunkOut {
            acc: RSliceMut::from_mut_slice(&mut acc),
            drho: RSliceMut::from_mut_slice(&mut drho),
            shift: RSliceMut::from_mut_slice(&mut shift),
            nu_t: RSliceMut::from_mut_slice(&mut nu_t),
            fields: RSliceMut::from_mut_slice(&mut fo),
        };
        dt = call(&ci, &mut co)?;
    }
    let vecs = |v: Vec<f64>| -> Vec<D::V> { v.chunks(D::D).map(D::V::from_slice_).collect() };
    Ok(Outputs {
        acc: vecs(acc),
        drho,
        shift: vecs(shift),
        nu_t,
        fields: fout,
        dt,
    })
}

/// Two particles one Δx apart, each the other's neighbour, with every derived array filled:
/// enough for any phase of any closure to run its own code.
fn probe_inputs<D: Dim>(scene: &crate::Scene, sp: &Spec) -> Inputs<D> {
    let dx = if scene.dx > 0.0 { scene.dx } else { 0.1 };
    let mut s = Inputs::<D>::new(2);
    let mut x = D::V::ZERO;
    x.set(0, dx);
    s.pos = vec![D::V::ZERO, x];
    s.vel = vec![D::V::ZERO, x * 0.1];
    s.nbr = vec![vec![(1, -x, 0.1, -1.0)], vec![(0, x, 0.1, -1.0)]];
    s.acc = vec![D::V::ZERO; 2];
    s.grad_v = vec![D::M::EYE * 0.1; 2];
    s.grad_smoothed_v = s.grad_v.clone();
    s.smoothed_v = s.vel.clone();
    s.grad_rho = vec![D::V::ZERO; 2];
    if sp.eddy_viscosity {
        s.nu_t = vec![0.0; 2];
    }
    s
}

/// Runs `phase` of an adapter once on [`probe_inputs`] (see `Adapter::check_phases`).
pub(crate) fn probe<C: crate::Closure>(
    adapter: &crate::Adapter<C>,
    dim: u32,
    phase: u32,
) -> Result<(), String> {
    let sp = &adapter.spec;
    let scene: crate::Scene = adapter.scene.clone();
    let r = if dim == 3 {
        let inp = probe_inputs::<crate::D3>(&scene, sp);
        chunk_call(&inp, sp, phase, (0, 2), |ci, co| {
            crate::guarded(|| adapter.run::<crate::D3>(ci, co))
                .into_result()
                .map_err(|e| e.to_string())
        })
        .map(|_| ())
    } else {
        let inp = probe_inputs::<crate::D2>(&scene, sp);
        chunk_call(&inp, sp, phase, (0, 2), |ci, co| {
            crate::guarded(|| adapter.run::<crate::D2>(ci, co))
                .into_result()
                .map_err(|e| e.to_string())
        })
        .map(|_| ())
    };
    r
}
