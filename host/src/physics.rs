//! The host's SPH operators: summation density, EOS, derived fields, and the fused pair loop of
//! continuity, δ-SPH diffusion, pressure gradient, viscosity (ν + ν_t) and artificial viscosity.
//! Every loop is gather form over the CSR list: particle i is written by one task only.

use crate::case::ViscosityForm;
use crate::neighbours::{PairGeom, CHUNK};
use rayon::prelude::*;
use tsph_sdk::{DensityMode, Dim, Matrix, Vector};

#[cfg(target_arch = "x86_64")]
mod lanes;
#[cfg(target_arch = "x86_64")]
mod lanes8;
#[cfg(target_arch = "x86_64")]
mod vector;
/// The quintic spline in lanes, for the geometry pass's eight-lane kernel
/// (`neighbours::lanes::row8`).
#[cfg(target_arch = "x86_64")]
pub(crate) use lanes::quintic;

/// Whether the force loops (3D and 2D) run four particles in AVX2 lanes ([`lanes`]; `TSPH_SIMD=off`
/// turns it off, for timing or checking the scalar loop: both give the same bits).
pub fn simd_lanes() -> bool {
    #[cfg(target_arch = "x86_64")]
    return lanes::available();
    #[cfg(not(target_arch = "x86_64"))]
    false
}

/// Whether the 3D force loop runs eight particles at once in AVX-512 lanes ([`lanes8`]; AVX-512F
/// present, `TSPH_SIMD` neither `off` nor `avx2`).
pub fn simd_lanes8() -> bool {
    #[cfg(target_arch = "x86_64")]
    return lanes8::available();
    #[cfg(not(target_arch = "x86_64"))]
    false
}

/// Whether the lanes run for dimension `D`: they are written for `D3` (so `D::V` is `DVec3`,
/// which the casts to it rely on), and [`simd_lanes`].
fn lanes_3d<D: Dim>() -> bool {
    std::any::TypeId::of::<D>() == std::any::TypeId::of::<tsph_sdk::D3>() && simd_lanes()
}

/// Whether the 2D force loop runs in lanes ([`lanes::rows4_2d`]): `D` is 2D and
/// [`simd_lanes`].
fn lanes_2d<D: Dim>() -> bool {
    std::any::TypeId::of::<D>() == std::any::TypeId::of::<tsph_sdk::D2>() && simd_lanes()
}

/// Constants of the discretisation.
#[derive(Clone, Debug)]
pub struct Params {
    /// Dimension.
    pub dim: usize,
    /// Smoothing length.
    pub h: f64,
    /// Kernel self value W(0).
    pub w0: f64,
    /// Reference density.
    pub rho0: f64,
    /// Speed of sound.
    pub c0: f64,
    /// Molecular kinematic viscosity.
    pub nu: f64,
    /// Tait γ.
    pub gamma: f64,
    /// Background pressure.
    pub pb: f64,
    /// Density mode.
    pub density: DensityMode,
    /// δ-SPH coefficient.
    pub delta: f64,
    /// Viscous form.
    pub viscosity: ViscosityForm,
    /// Artificial viscosity α; the mean sound speed c̄_ij is taken as c0 (exact for the linear
    /// EOS, off by O(Ma²) for Tait γ > 1).
    pub alpha: f64,
    /// Particle-shifting strength ζ (0: off; 1: Sun et al. 2017):
    /// `δv_i = −ζ 2h U Σ_j V_j [1 + R (W_ij/W(Δx))^4] ∇W_ij`, capped at `|δv_i| ≤ U/2`.
    pub shifting: f64,
    /// Velocity scale U of the flow (shifting scale and cap).
    pub u_ref: f64,
    /// `W(Δx)`, the reference kernel value of the shifting term.
    pub w_dx: f64,
    /// Apply the pressure term.
    pub pressure_on: bool,
    /// Apply the continuity term (with continuity density).
    pub continuity_on: bool,
    /// Add the closure's ν_t to the viscous operator.
    pub nu_t_applied: bool,
    /// Apply the viscous term.
    pub viscosity_on: bool,
    /// η² of the pair terms' 1/(r² + η²) (`sph.eta` h, squared).
    pub eta2: f64,
}

impl Params {
    /// Tait/linear EOS.
    #[inline(always)]
    pub fn pressure(&self, rho: f64) -> f64 {
        let b = self.rho0 * self.c0 * self.c0 / self.gamma;
        if self.gamma == 1.0 {
            b * (rho / self.rho0 - 1.0) + self.pb
        } else {
            b * ((rho / self.rho0).powf(self.gamma) - 1.0) + self.pb
        }
    }
    /// Internal (compressional) energy per unit mass stored by the EOS,
    /// `e(ρ) = ∫_{ρ0}^{ρ} p/ρ'² dρ'` (0 at ρ0): with r = ρ/ρ0 and B = ρ0c0²/γ,
    /// `(B/ρ0)[(r^{γ−1} − 1)/(γ − 1) + 1/r − 1] + p_b(1/ρ0 − 1/ρ)`, `ln r` for γ = 1. Kinetic plus
    /// this energy is what an inviscid WCSPH scheme conserves (J/kg).
    pub fn internal_energy(&self, rho: f64) -> f64 {
        let b = self.rho0 * self.c0 * self.c0 / self.gamma;
        let r = rho / self.rho0;
        let g = if self.gamma == 1.0 {
            r.ln()
        } else {
            (r.powf(self.gamma - 1.0) - 1.0) / (self.gamma - 1.0)
        };
        b / self.rho0 * (g + 1.0 / r - 1.0) + self.pb * (1.0 / self.rho0 - 1.0 / rho)
    }
    /// Inverse EOS (initial density from pressure).
    pub fn density(&self, p: f64) -> f64 {
        let b = self.rho0 * self.c0 * self.c0 / self.gamma;
        self.rho0 * ((p - self.pb) / b + 1.0).powf(1.0 / self.gamma)
    }
}

/// Summation density `ρ_i = Σ_j m_j W_ij + m_i W(0)`.
pub fn summation_density<D: Dim, G: PairGeom<D>>(
    pr: &Params,
    g: &G,
    mass: &[f64],
    rho: &mut [f64],
) {
    rho.par_chunks_mut(CHUNK).enumerate().for_each(|(c, out)| {
        for (l, r) in out.iter_mut().enumerate() {
            let i = c * CHUNK + l;
            let mut s = mass[i] * pr.w0;
            for k in g.range(i) {
                let (j, _, _, w, _) = g.pair(i, k);
                s += mass[j] * w;
            }
            *r = s;
        }
    });
}

/// Which derived fields to compute.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct DerivedNeeds {
    /// Velocity gradient.
    pub grad_v: bool,
    /// Bonet–Lok correction of the gradients.
    pub corrected: bool,
    /// Apply the correction to the velocity gradients too (a closure asked for `corrected`);
    /// δ-SPH's renormalised ∇ρ alone does not change a closure's plain ∇u.
    pub corrected_v: bool,
    /// Kernel-smoothed velocity.
    pub smoothed_v: bool,
    /// Its gradient.
    pub grad_smoothed_v: bool,
    /// Density gradient (renormalised when `corrected`).
    pub grad_rho: bool,
}

impl DerivedNeeds {
    /// δ-SPH's alone, the shipped cases' scheme without a closure: the renormalised ∇ρ.
    pub const DELTA_SPH: DerivedNeeds = DerivedNeeds {
        grad_v: false,
        corrected: true,
        corrected_v: false,
        smoothed_v: false,
        grad_smoothed_v: false,
        grad_rho: true,
    };

    /// Whether the derived-field pass runs at all (∇⟨u⟩ implies ⟨u⟩).
    pub fn any(&self) -> bool {
        self.grad_v || self.grad_rho || self.smoothed_v
    }
}

/// Derived per-particle fields (empty when not needed).
#[derive(Clone, Debug)]
pub struct Derived<D: Dim> {
    /// ∇u.
    pub grad_v: Vec<D::M>,
    /// ⟨u⟩.
    pub smoothed_v: Vec<D::V>,
    /// ∇⟨u⟩.
    pub grad_smoothed_v: Vec<D::M>,
    /// ∇ρ.
    pub grad_rho: Vec<D::V>,
    /// Bonet–Lok matrix inverse, when corrected.
    pub m_inv: Vec<D::M>,
}

impl<D: Dim> Default for Derived<D> {
    fn default() -> Self {
        Derived {
            grad_v: Vec::new(),
            smoothed_v: Vec::new(),
            grad_smoothed_v: Vec::new(),
            grad_rho: Vec::new(),
            m_inv: Vec::new(),
        }
    }
}

/// Corrected inverse of the Bonet–Lok matrix, identity if (near) singular.
#[inline(always)]
fn correction<D: Dim>(m: D::M) -> D::M {
    let det = m.det();
    if det.abs() > 1e-8 {
        m.inv()
    } else {
        D::M::EYE
    }
}

/// `Σ_j V_j (u_j − u_i) ⊗ ∇W` for any per-particle vector field `u`.
#[inline(always)]
fn gradient<D: Dim, G: PairGeom<D>>(geo: &G, i: usize, u: &[D::V], vol: &[f64]) -> D::M {
    let mut g = D::M::ZERO_M;
    let ui = u[i];
    for k in geo.range(i) {
        let (j, dx, _, _, f) = geo.pair(i, k);
        g += (u[j] - ui).outer(dx * (f * vol[j]));
    }
    g
}

/// One chunk's share of the derived-field outputs (empty slices where a field is not needed).
pub struct DerivedChunk<'a, D: Dim> {
    /// First particle of the chunk.
    pub first: usize,
    m_inv: &'a mut [D::M],
    grad_v: &'a mut [D::M],
    grad_rho: &'a mut [D::V],
    smoothed_v: &'a mut [D::V],
}

/// The inputs every derived-field row reads: state and volumes.
pub struct DerivedIn<'a, D: Dim> {
    /// Velocities.
    pub vel: &'a [D::V],
    /// Densities.
    pub rho: &'a [f64],
    /// Volumes m/ρ.
    pub vol: Vec<f64>,
    /// What to compute.
    pub need: DerivedNeeds,
    /// W(0).
    pub w0: f64,
}

/// Sizes the outputs for `need` and splits them into chunks of [`CHUNK`] particles, with the
/// volumes the rows read: the first half of [`derived`], for a caller that runs the rows
/// inside its own pass (the fused geometry pass, `neighbours::update_geometry_with`).
pub fn derived_prepare<'a, D: Dim>(
    pr: &Params,
    vel: &'a [D::V],
    rho: &'a [f64],
    mass: &[f64],
    need: DerivedNeeds,
    out: &'a mut Derived<D>,
) -> (DerivedIn<'a, D>, Vec<DerivedChunk<'a, D>>) {
    let n = vel.len();
    let vol: Vec<f64> = mass
        .par_iter()
        .zip(rho.par_iter())
        .map(|(m, r)| m / r)
        .collect();
    let size = |v: &mut Vec<D::M>, on: bool| {
        v.clear();
        if on {
            v.resize(n, D::M::ZERO_M)
        }
    };
    size(&mut out.m_inv, need.corrected);
    size(&mut out.grad_v, need.grad_v);
    size(&mut out.grad_smoothed_v, need.grad_smoothed_v);
    out.grad_rho.clear();
    if need.grad_rho {
        out.grad_rho.resize(n, D::V::ZERO);
    }
    out.smoothed_v.clear();
    if need.smoothed_v || need.grad_smoothed_v {
        out.smoothed_v.resize(n, D::V::ZERO);
    }
    fn chunks<T>(v: &mut [T], nch: usize) -> Vec<&mut [T]> {
        if v.is_empty() {
            (0..nch).map(|_| Default::default()).collect()
        } else {
            v.chunks_mut(CHUNK).collect()
        }
    }
    let nch = n.div_ceil(CHUNK);
    let work = chunks(&mut out.m_inv, nch)
        .into_iter()
        .zip(chunks(&mut out.grad_v, nch))
        .zip(chunks(&mut out.grad_rho, nch))
        .zip(chunks(&mut out.smoothed_v, nch))
        .enumerate()
        .map(
            |(c, (((m_inv, grad_v), grad_rho), smoothed_v))| DerivedChunk {
                first: c * CHUNK,
                m_inv,
                grad_v,
                grad_rho,
                smoothed_v,
            },
        )
        .collect();
    let inp = DerivedIn {
        vel,
        rho,
        vol,
        need,
        w0: pr.w0,
    };
    (inp, work)
}

/// The derived fields of one chunk's particles: one fused sweep of each particle's pairs for
/// M, ∇u, ∇ρ and ⟨u⟩, then the corrections; over a stored list, four rows at a time in AVX2
/// lanes where [`derived_lanes`] fits.
// Inlined so that it compiles with the target features of its caller, the multiversioned
// `derived`: a generic function of its own was instantiated for the baseline target, SSE2, and
// the diagnostics' ∇u pass (each energy.csv row) spent 3 % of a 3D run in it.
#[inline(always)]
pub fn derived_rows<D: Dim, G: PairGeom<D>>(
    geo: &G,
    inp: &DerivedIn<'_, D>,
    mut out: DerivedChunk<'_, D>,
) {
    let len = (inp.vel.len() - out.first).min(CHUNK);
    let (mut i, end) = (out.first, out.first + len);
    #[cfg(target_arch = "x86_64")]
    if let Some(st) = geo.stored().filter(|_| lanes_fit(inp.need) && simd_lanes()) {
        while i + 4 <= end {
            let ks = [0, 1, 2, 3].map(|q| st.astart[i + q] as usize..st.aend[i + q] as usize);
            derived_lanes(geo, (st.aj, st.geom, 0), ks, inp, &mut out, i);
            i += 4;
        }
    }
    #[cfg(target_arch = "x86_64")]
    if let Some(ix) = geo
        .indexed()
        .filter(|_| lanes_fit(inp.need) && simd_lanes())
    {
        i = derived_indexed(ix, geo, inp, &mut out, i, end);
    }
    #[cfg(target_arch = "x86_64")]
    if plain_grad_v(inp.need) && lanes_3d::<D>() && lanes8::available() {
        i = grad_v_lanes8(geo, inp, &mut out, i, end);
    }
    for i in i..end {
        derived_row(geo, inp, &mut out, i);
    }
}

/// The derived fields of particle `i` of the chunk `out`; δ-SPH's set alone runs a copy of the
/// row compiled for it (the same operations, so the same bits).
#[inline(always)]
pub fn derived_row<D: Dim, G: PairGeom<D>>(
    geo: &G,
    inp: &DerivedIn<'_, D>,
    out: &mut DerivedChunk<'_, D>,
    i: usize,
) {
    let zero = (D::M::ZERO_M, D::M::ZERO_M, D::V::ZERO);
    if inp.need == DerivedNeeds::DELTA_SPH {
        derived_row_with::<D, G, true>(geo, inp, out, i, geo.range(i), zero)
    } else {
        derived_row_with::<D, G, false>(geo, inp, out, i, geo.range(i), zero)
    }
}

/// Whether [`derived_lanes`] computes `need`: δ-SPH's set, with or without a closure's ∇u.
fn lanes_fit(need: DerivedNeeds) -> bool {
    need.corrected && need.grad_rho && !need.smoothed_v && !need.grad_smoothed_v
}

/// Whether `need` is a plain ∇u alone (the diagnostics' enstrophy and model dissipation),
/// which [`grad_v_lanes8`] computes.
fn plain_grad_v(need: DerivedNeeds) -> bool {
    need.grad_v && !need.corrected && !need.grad_rho && !need.smoothed_v && !need.grad_smoothed_v
}

/// [`derived_row`] of the chunk's rows `i..end` eight at a time where [`plain_grad_v`] and the
/// list is indexed: their ∇u sums in AVX-512 lanes ([`lanes8::grad_v8`], the geometry and
/// kernel recomputed as `IndexedRows8` does), then each row finished by [`derived_row_with`]
/// (the same bits as one row at a time). Returns the first row left (fewer than eight, or all
/// rows of another list). Scalar, this pass (each energy.csv row) took 4 % of a 3D default
/// run's samples (`perf`); in turns against 9a0f18a (`docs/results/bench/turns-9a0f18a`) the
/// output phase took less than half as long (3D default 32³ to t = 0.5). Over a stored list
/// (3D eddy viscosity) the lanes were slower than the scalar rows, which read the stored
/// geometry with no kernel to evaluate (a first run of the same make.sh step with the lanes
/// on both lists: the output phase 0.035 against 0.024 s by the medians), so a stored list
/// keeps the scalar rows.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn grad_v_lanes8<D: Dim, G: PairGeom<D>>(
    geo: &G,
    inp: &DerivedIn<'_, D>,
    out: &mut DerivedChunk<'_, D>,
    mut i: usize,
    end: usize,
) -> usize {
    let Some(ix) = geo.indexed().and_then(lanes::Indexed3::of) else {
        return i;
    };
    let vel: &[f64] = bytemuck::cast_slice(inp.vel);
    while i + 8 <= end {
        // Safety: AVX-512F and AVX2 detected (the caller asks `lanes8::available`), D is D3
        // (3 values per particle in vel), i + 8 ≤ n, and `new` checks the rows in bounds.
        let sums = unsafe {
            lanes8::IndexedRows8::new(&ix, i)
                .map(|(g, lens)| lanes8::grad_v8(&g, lens, &inp.vol, vel, i))
        };
        for q in 0..8 {
            let Some(gv) = &sums else {
                // A row is empty: one row at a time.
                derived_row(geo, inp, out, i + q);
                continue;
            };
            let g = D::M::from_fn(|a, b| gv[b][a][q]);
            let e = geo.range(i + q).end;
            let sums = (D::M::ZERO_M, g, D::V::ZERO);
            derived_row_with::<D, _, false>(geo, inp, out, i + q, e..e, sums);
        }
        i += 8;
    }
    i
}

/// [`derived_row`] of the particles `is` of the fused pass's group of rows: four at once in
/// AVX2 lanes where [`derived_lanes`] fits, else one at a time.
#[inline(always)]
fn derived_group<D: Dim>(
    rows: &crate::neighbours::Rows<'_>,
    inp: &DerivedIn<'_, D>,
    out: &mut DerivedChunk<'_, D>,
    is: std::ops::Range<usize>,
    lanes_on: bool,
) {
    #[cfg(target_arch = "x86_64")]
    if lanes_on && lanes_fit(inp.need) && is.len() == 4 {
        let ks = [0, 1, 2, 3].map(|q| PairGeom::<D>::range(rows, is.start + q));
        let (aj, g) = rows.arrays();
        derived_lanes(rows, (aj, g, 0), ks, inp, out, is.start);
        return;
    }
    let _ = lanes_on;
    for i in is {
        derived_row::<D, _>(rows, inp, out, i)
    }
}

thread_local! {
    /// Each pool thread's scratch of four rows' geometry for [`derived_indexed`].
    static ROWS4: std::cell::RefCell<Vec<f64>> = const { std::cell::RefCell::new(Vec::new()) };
}

/// [`derived_row`] of the chunk's rows `i..end` four at a time over an indexed list, or over
/// the Verlet list where the geometry is computed (`Indexed::verlet`): each group's geometry
/// written into this thread's scratch (`Indexed::write_rows`, the stored list's bits, the
/// skin's pairs with W = F = 0), then [`derived_lanes`] over it as over a stored list.
/// Returns the first row left (fewer than four). With the geometry computed, the 3D default
/// case at 100³ spent about 12 s outside its force loop, list and output phases with the scalar
/// rows, 7.5 s with these (wall less those phases, medians: docs/results/bench/turns-c3bc9ef).
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn derived_indexed<D: Dim, G: PairGeom<D>>(
    ix: &crate::neighbours::Indexed<'_, D>,
    geo: &G,
    inp: &DerivedIn<'_, D>,
    out: &mut DerivedChunk<'_, D>,
    mut i: usize,
    end: usize,
) -> usize {
    let stride = D::D + 3;
    ROWS4.with(|w| {
        let mut w = w.borrow_mut();
        while i + 4 <= end {
            let ks = [0, 1, 2, 3].map(|q| ix.astart[i + q] as usize..ix.aend[i + q] as usize);
            let lo = ks.iter().map(|k| k.start).min().unwrap();
            let hi = ks.iter().map(|k| k.end).max().unwrap().max(lo);
            w.resize((hi - lo) * stride, 0.0);
            ix.write_rows(i..i + 4, lo, &mut w);
            derived_lanes(geo, (&ix.aj[lo..hi], &w, lo), ks, inp, out, i);
            i += 4;
        }
    });
    i
}

/// [`derived_row`] of the particles `i0..i0 + 4` whose rows are the entries `ks` of the list
/// `(aj, g)` (`dim + 3` values per entry; `aj` and `g` start at the list's entry `lo`): M, ∇u
/// and ∇ρ over the entries below the shortest row in AVX2 lanes ([`lanes::derived4`],
/// [`lanes::derived4_2d`]), the rest of each row by [`derived_row_with`] from the lanes' sums
/// (`geo`'s entries), the same bits as one row at a time.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn derived_lanes<D: Dim, G: PairGeom<D>>(
    geo: &G,
    (aj, g, lo): (&[u32], &[f64], usize),
    ks: [std::ops::Range<usize>; 4],
    inp: &DerivedIn<'_, D>,
    out: &mut DerivedChunk<'_, D>,
    i0: usize,
) {
    let n = inp.need;
    let vel: &[f64] = bytemuck::cast_slice(inp.vel);
    let (vol, rho) = (&inp.vol[..], inp.rho);
    let at = ks.clone().map(|k| k.start - lo..k.end - lo);
    // Safety: AVX2 detected (the callers ask `simd_lanes`); the rows' entries `at` lie in aj
    // and g (dim + 3 values each), their j index vol, rho and vel (dim values per particle),
    // and i0 + 4 ≤ n.
    let sums: [(D::M, D::M, D::V); 4] = unsafe {
        if D::D == 3 {
            let s = if n.grad_v {
                lanes::derived4::<true>(aj, g, at.clone(), vol, rho, vel, i0)
            } else {
                lanes::derived4::<false>(aj, g, at.clone(), vol, rho, vel, i0)
            };
            let mat = |m: glam::DMat3| D::M::from_fn(|a, b| m.col(b)[a]);
            s.map(|(m, gv, gr)| (mat(m), mat(gv), D::V::from_slice_(&gr.to_array())))
        } else {
            let s = if n.grad_v {
                lanes::derived4_2d::<true>(aj, g, at.clone(), vol, rho, vel, i0)
            } else {
                lanes::derived4_2d::<false>(aj, g, at.clone(), vol, rho, vel, i0)
            };
            let mat = |m: [[f64; 2]; 2]| D::M::from_fn(|a, b| m[b][a]);
            s.map(|(m, gv, gr)| (mat(m), mat(gv), D::V::from_slice_(&gr)))
        }
    };
    let from = ks.iter().map(|k| k.len()).min().unwrap();
    for (q, s) in sums.into_iter().enumerate() {
        let (i, ks) = (i0 + q, ks[q].start + from..ks[q].end);
        if n == DerivedNeeds::DELTA_SPH {
            derived_row_with::<D, _, true>(geo, inp, out, i, ks, s);
        } else {
            derived_row_with::<D, _, false>(geo, inp, out, i, ks, s);
        }
    }
}

/// [`derived_row`] with `inp.need`, a constant when `DELTA_SPH`, over the entries `ks` of the
/// row with the sums of M, ∇u and ∇ρ starting from `sums`.
#[inline(always)]
fn derived_row_with<D: Dim, G: PairGeom<D>, const DELTA_SPH: bool>(
    geo: &G,
    inp: &DerivedIn<'_, D>,
    out: &mut DerivedChunk<'_, D>,
    i: usize,
    ks: std::ops::Range<usize>,
    sums: (D::M, D::M, D::V),
) {
    let need = if DELTA_SPH {
        DerivedNeeds::DELTA_SPH
    } else {
        inp.need
    };
    let (vel, rho, vol) = (inp.vel, inp.rho, &inp.vol);
    let want_sv = need.smoothed_v || need.grad_smoothed_v;
    {
        let l = i - out.first;
        let (vi, rhoi) = (vel[i], rho[i]);
        let (mut m, mut g, mut gr) = sums;
        let mut sv = vi * (vol[i] * inp.w0);
        let mut shepard = vol[i] * inp.w0;
        for k in ks {
            let (j, dx, _, w, f) = geo.pair(i, k);
            let vgw = dx * (f * vol[j]);
            if need.corrected {
                // (x_j − x_i) ⊗ ∇W V_j, with x_j − x_i = −x_ij.
                m += (-dx).outer(vgw);
            }
            if need.grad_v {
                g += (vel[j] - vi).outer(vgw);
            }
            if need.grad_rho {
                gr += vgw * (rho[j] - rhoi);
            }
            if want_sv {
                sv += vel[j] * (vol[j] * w);
                shepard += vol[j] * w;
            }
        }
        let minv = if need.corrected {
            correction::<D>(m)
        } else {
            D::M::EYE
        };
        if need.corrected {
            out.m_inv[l] = minv;
        }
        if need.grad_v {
            out.grad_v[l] = if need.corrected_v { g.matmul(&minv) } else { g };
        }
        if need.grad_rho {
            // For ρ = a·x the raw sum is Mᵀa, so the renormalised gradient is M⁻ᵀ s.
            out.grad_rho[l] = if need.corrected {
                minv.tr().apply(gr)
            } else {
                gr
            };
        }
        if want_sv {
            // Shepard-normalised: a uniform field is its own mean, so u' = u − ⟨u⟩ carries
            // no (1 − Σ V_j W_ij) u_i part that a closure would damp as a fluctuation.
            out.smoothed_v[l] = sv * (1.0 / shepard);
        }
    }
}

/// ∇⟨u⟩, which needs every ⟨u⟩ first: the second half of [`derived`].
pub fn derived_finish<D: Dim, G: PairGeom<D>>(
    geo: &G,
    vol: &[f64],
    need: DerivedNeeds,
    out: &mut Derived<D>,
) {
    if !need.grad_smoothed_v {
        return;
    }
    let (sv, m_inv) = (&out.smoothed_v, &out.m_inv);
    out.grad_smoothed_v
        .par_iter_mut()
        .enumerate()
        .for_each(|(i, g)| {
            let raw = gradient::<D, G>(geo, i, sv, vol);
            *g = if need.corrected_v {
                raw.matmul(&m_inv[i])
            } else {
                raw
            };
        });
}

/// The geometry pass ([`update_geometry_with`](crate::neighbours::update_geometry_with)) with
/// the derived fields computed in it, each particle's row while it is in cache.
#[allow(clippy::too_many_arguments)]
#[multiversion::multiversion(targets("x86_64+avx+avx2"))]
pub fn derived_fused<D: Dim>(
    pr: &Params,
    grid: &crate::neighbours::Grid,
    kernel: &crate::kernel::Kernel,
    pos: &[D::V],
    nb: &mut crate::neighbours::Neighbours,
    vel: &[D::V],
    rho: &[f64],
    mass: &[f64],
    need: DerivedNeeds,
    out: &mut Derived<D>,
) {
    let (inp, chunks) = derived_prepare(pr, vel, rho, mass, need, out);
    let lanes_on = simd_lanes();
    crate::neighbours::update_geometry_with::<D, _>(
        grid,
        kernel,
        pos,
        nb,
        chunks,
        |rows, c, is| derived_group::<D>(rows, &inp, c, is, lanes_on),
    );
    let vol = inp.vol;
    crate::with_geom!(&*nb, grid, kernel, pos, |g| derived_finish::<D, _>(
        g, &vol, need, out
    ));
}

/// Computes the requested derived fields.
#[multiversion::multiversion(targets("x86_64+avx+avx2"))]
pub fn derived<D: Dim, G: PairGeom<D>>(
    pr: &Params,
    geo: &G,
    vel: &[D::V],
    rho: &[f64],
    mass: &[f64],
    need: DerivedNeeds,
    out: &mut Derived<D>,
) {
    let (inp, work) = derived_prepare(pr, vel, rho, mass, need, out);
    work.into_par_iter()
        .for_each(|c| derived_rows::<D, G>(geo, &inp, c));
    let vol = inp.vol;
    derived_finish::<D, G>(geo, &vol, need, out);
}

/// Inputs of the force loop.
pub struct ForceIn<'a, D: Dim> {
    /// Each particle's velocity, density, mass, `m/ρ` and `p/ρ²` in one cache line
    /// ([`pair_data`]).
    pub particles: &'a [PairData<D::V>],
    /// Eddy viscosity (empty: none).
    pub nu_t: &'a [f64],
    /// Density gradient for δ-SPH (empty: Molteni–Colagrossi form without the correction).
    pub grad_rho: &'a [D::V],
    /// Particle kinds (`walls::FLUID`/`WALL`; empty: all fluid). Wall particles get no rates
    /// and take no part in δ-SPH diffusion.
    pub kind: &'a [u8],
    /// Body force (acceleration) added to every fluid particle.
    pub body_force: D::V,
    /// `walls.continuity` other than `ghost` (with the wall-normal axis): the velocity a wall
    /// neighbour's continuity term reads ([`terms::wall_continuity`]).
    pub wall_continuity: Option<(crate::case::WallContinuity, usize)>,
    /// The walls' prescribed velocities (read with `wall_continuity` only).
    pub wall_vel: &'a [D::V],
}

/// What a pair term reads of its neighbour, packed so that one cache line holds it (the force
/// loop gathers it for every pair; from five arrays that is five lines). `vol = m/ρ` and
/// `p_r2 = p/ρ²` are divided once per particle instead of once per pair (the same operations,
/// so the same bits; the loop is bound by divisions).
#[derive(Clone, Copy, Debug, Default)]
#[repr(C, align(64))]
pub struct PairData<V> {
    /// Velocity.
    pub v: V,
    /// Density.
    pub rho: f64,
    /// Mass.
    pub m: f64,
    /// `m/ρ`.
    pub vol: f64,
    /// `p/ρ²`.
    pub p_r2: f64,
    /// 0, so that the SIMD force loop loads initialised memory when it reads the four values
    /// `m, vol, p_r2, pad` at once ([`lanes`]).
    pub pad: f64,
}

/// Fills `out` with each particle's [`PairData`] for [`ForceIn::particles`].
pub fn pair_data<V: Vector>(
    vel: &[V],
    mass: &[f64],
    rho: &[f64],
    p: &[f64],
    out: &mut Vec<PairData<V>>,
) {
    out.resize(mass.len(), PairData::default());
    out.par_iter_mut().enumerate().for_each(|(i, o)| {
        let (m, r) = (mass[i], rho[i]);
        *o = PairData {
            v: vel[i],
            rho: r,
            m,
            vol: m / r,
            p_r2: p[i] / (r * r),
            pad: 0.0,
        };
    });
}

/// The weakly compressible scheme's pair terms, one small function each: the fused loop of
/// [`forces`] calls them in this order, and `tests/terms.rs` checks each against the continuum
/// operator it discretises. `dx = x_i − x_j`, `dv = u_i − u_j`, `gw = ∇_i W_ij = F dx`.
pub mod terms {
    use tsph_sdk::Vector;

    /// Continuity, `m_j (u_i − u_j)·∇_i W_ij` (dρ_i/dt).
    #[inline(always)]
    pub fn continuity<V: Vector>(mj: f64, dv: V, gw: V) -> f64 {
        mj * dv.dot_(gw)
    }

    /// A wall neighbour's continuity term with `walls.continuity` = `normal` or `mirror`
    /// (`ghost` is [`continuity`]); `uw` is the no-slip ghost velocity 2v_w − ũ and `vw` the
    /// wall's own. `normal`: m_w (u_i − u_w)_n (∇W)_n. `mirror`: m_w (u_i − u_m)·∇W with the
    /// free-slip ghost u_m, tangential part ũ = 2v_w − u_w, normal part that of u_w.
    #[inline(always)]
    pub fn wall_continuity<V: Vector>(
        mode: crate::case::WallContinuity,
        axis: usize,
        mj: f64,
        vi: V,
        uw: V,
        vw: V,
        gw: V,
    ) -> f64 {
        use crate::case::WallContinuity::*;
        match mode {
            Ghost => continuity(mj, vi - uw, gw),
            Normal => mj * (vi.get(axis) - uw.get(axis)) * gw.get(axis),
            Mirror => {
                let mut um = vw * 2.0 - uw;
                um.set(axis, uw.get(axis));
                continuity(mj, vi - um, gw)
            }
        }
    }

    /// δ-SPH density diffusion with the renormalised gradient (Antuono et al. 2010; PHYSICS
    /// §1.2): `δhc0 (m_j/ρ_j) ψ_ij·∇W`, ψ_ij·∇W = −2F [(ρ_j − ρ_i) + ½(∇ρ_i + ∇ρ_j)·x_ij]
    /// (x_j − x_i = −x_ij); `delta_hc = δ h c0`, `vj = m_j/ρ_j`.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub fn density_diffusion<V: Vector>(
        delta_hc: f64,
        vj: f64,
        rhoi: f64,
        rhoj: f64,
        gi: V,
        gj: V,
        dx: V,
        f: f64,
    ) -> f64 {
        let diff = (rhoj - rhoi) + 0.5 * (gi + gj).dot_(dx);
        delta_hc * vj * (-2.0 * f) * diff
    }

    /// Pressure gradient, symmetric form: the coefficient of ∇_i W_ij,
    /// `−m_j (p_i/ρ_i² + p_j/ρ_j²)`; `pi_r2 = p_i/ρ_i²`, `pj_r2 = p_j/ρ_j²`.
    #[inline(always)]
    pub fn pressure(mj: f64, pi_r2: f64, pj_r2: f64) -> f64 {
        -(mj * (pi_r2 + pj_r2))
    }

    /// Monaghan's artificial viscosity (β = 0, c̄ = c0): the coefficient of ∇_i W_ij,
    /// `−m_j Π_ij`, `Π_ij = −α h c0 μ_ij / ρ̄_ij`, `μ_ij = u_ij·x_ij/(r² + η²)`, for approaching
    /// pairs only; `alpha_h_c = α h c0`.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub fn artificial_viscosity(
        mj: f64,
        alpha_h_c: f64,
        vdotx: f64,
        r2: f64,
        eta2: f64,
        rhoi: f64,
        rhoj: f64,
    ) -> f64 {
        if vdotx >= 0.0 {
            return 0.0;
        }
        let mu = vdotx / (r2 + eta2);
        let pi_ij = -alpha_h_c * mu / (0.5 * (rhoi + rhoj));
        -(mj * pi_ij)
    }

    /// Morris, Fox & Zhu (1997) viscous term: the coefficient of u_ij,
    /// `m_j (ρ_iν_i + ρ_jν_j)/(ρ_iρ_j) · r²F/(r² + η²)`, written `(ν_i V_j + ν_j m_j/ρ_i) ·
    /// r²F/(r² + η²)` with `V_j = m_j/ρ_j` and `1/ρ_i` computed once per particle: one
    /// division per pair instead of two (the divider bounds the force loop).
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub fn viscosity_morris(
        mj: f64,
        vj: f64,
        inv_rhoi: f64,
        nui: f64,
        nuj: f64,
        r2: f64,
        f: f64,
        eta2: f64,
    ) -> f64 {
        (nui * vj + nuj * (mj * inv_rhoi)) * (r2 * f) / (r2 + eta2)
    }

    /// Monaghan–Cleary–Gingold viscous term: the coefficient of ∇_i W_ij,
    /// `m_j K ν̄_ij u_ij·x_ij / (ρ̄_ij (r² + η²))`, K = 2(d + 2).
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub fn viscosity_mcg(
        mj: f64,
        k: f64,
        nui: f64,
        nuj: f64,
        vdotx: f64,
        rhoi: f64,
        rhoj: f64,
        r2: f64,
        eta2: f64,
    ) -> f64 {
        mj * k * 0.5 * (nui + nuj) * vdotx / (0.5 * (rhoi + rhoj) * (r2 + eta2))
    }

    /// Fickian shifting with the anti-clumping term of Sun et al. (2017), R = 0.2, n = 4: the
    /// weight of ∇_i W_ij, `V_j [1 + R (W_ij/W(Δx))⁴]` (the host scales the sum by −ζ 2hU).
    #[inline(always)]
    pub fn shifting_weight(vj: f64, w: f64, inv_wdx: f64) -> f64 {
        let q = w * inv_wdx;
        let q2 = q * q;
        vj * (1.0 + 0.2 * q2 * q2)
    }
}

/// `v` scaled down to length `cap` if it is longer (the shifting cap `|δu| ≤ U_max/2`).
#[inline(always)]
pub fn cap_length<V: Vector>(v: V, cap: f64) -> V {
    let l2 = v.dot_(v);
    if l2 > cap * cap {
        v * (cap / l2.sqrt())
    } else {
        v
    }
}

/// Which terms the force loop evaluates: fixed for a run, so a constant copy of a common set
/// lets the compiler drop every test from the pair loop ([`forces_with`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Terms {
    continuity: bool,
    /// Some neighbours are wall particles.
    walls: bool,
    wall_continuity: bool,
    diffusion: bool,
    grad_rho: bool,
    pressure: bool,
    artificial: bool,
    viscosity: Option<ViscosityForm>,
    nu_t: bool,
    shifting: bool,
}

impl Terms {
    /// The shipped Taylor–Green cases' scheme: continuity with δ-SPH (renormalised ∇ρ),
    /// pressure, Morris's viscosity and shifting; no walls, no ν_t, no artificial viscosity.
    const DEFAULT: Terms = Terms {
        continuity: true,
        walls: false,
        wall_continuity: false,
        diffusion: true,
        grad_rho: true,
        pressure: true,
        artificial: false,
        viscosity: Some(ViscosityForm::Morris),
        nu_t: false,
        shifting: true,
    };
    /// Plain WCSPH, the case format's defaults: [`Terms::DEFAULT`] without δ-SPH and shifting.
    const PLAIN: Terms = Terms {
        diffusion: false,
        grad_rho: false,
        shifting: false,
        ..Terms::DEFAULT
    };
    /// An eddy-viscosity closure's set (the shipped `tgv3d-eddy` and LES cases): the default
    /// with ν_t in Morris's viscosity.
    const EDDY: Terms = Terms {
        nu_t: true,
        ..Terms::DEFAULT
    };
    /// δ-LES's set (`plugins/delta_les`: its own diffusion and viscous terms, no shifting):
    /// [`Terms::PLAIN`] without the viscous operator, so continuity and pressure only.
    const INVISCID: Terms = Terms {
        viscosity: None,
        ..Terms::PLAIN
    };
    /// The SPH-ε and SPH-α closures' set (`plugins/sph_epsilon`, `plugins/sph_alpha`: they
    /// write the continuity term themselves): [`Terms::DEFAULT`] without continuity.
    const OWN_CONTINUITY: Terms = Terms {
        continuity: false,
        ..Terms::DEFAULT
    };
    /// No term at all (`plugins/msph` replaces every one): the loop adds only the body force.
    const NONE: Terms = Terms {
        continuity: false,
        diffusion: false,
        grad_rho: false,
        pressure: false,
        viscosity: None,
        shifting: false,
        ..Terms::DEFAULT
    };

    fn of<D: Dim>(pr: &Params, inp: &ForceIn<'_, D>) -> Terms {
        Terms {
            continuity: pr.density == DensityMode::Continuity && pr.continuity_on,
            walls: !inp.kind.is_empty(),
            wall_continuity: inp.wall_continuity.is_some(),
            diffusion: delta_hc(pr) != 0.0,
            // ∇ρ enters only δ-SPH's term: a closure that asks for it (δ-LES) without the
            // host's diffusion leaves the loop in a set without it.
            grad_rho: delta_hc(pr) != 0.0 && !inp.grad_rho.is_empty(),
            pressure: pr.pressure_on,
            artificial: pr.alpha * pr.h * pr.c0 != 0.0,
            viscosity: pr.viscosity_on.then_some(pr.viscosity),
            nu_t: !inp.nu_t.is_empty(),
            shifting: zeta_of(pr) != 0.0,
        }
    }
}

/// δ-SPH's `δ h c0`, 0 without the continuity density.
fn delta_hc(pr: &Params) -> f64 {
    if pr.density == DensityMode::Continuity {
        pr.delta * pr.h * pr.c0
    } else {
        0.0
    }
}

/// Sun et al. 2017 (δ⁺-SPH) scale the shift with the flow, CFL·Ma·(2h)² per step of
/// CFL·2h/c0, i.e. a velocity 2hU: it must not grow with the artificial c0.
fn zeta_of(pr: &Params) -> f64 {
    pr.shifting * 2.0 * pr.h * pr.u_ref
}

/// The fused pair loop; adds to `acc`, `drho` and (with shifting) `shift`. The common term
/// sets run a copy of the loop compiled for them (the same operations, so the same bits).
/// Returns the set's name (`summary.json`'s `force_terms`): `default`, `plain`, `eddy`,
/// `inviscid`, `own_continuity` (each with lanes where the CPU has them), `none` (no pair
/// visited) or `general` (the scalar loop, testing each term per pair).
pub fn forces<D: Dim, G: PairGeom<D>>(
    pr: &Params,
    geo: &G,
    inp: &ForceIn<'_, D>,
    acc: &mut [D::V],
    drho: &mut [f64],
    shift: &mut [D::V],
) -> &'static str {
    let t = Terms::of(pr, inp);
    let (set, name) = [
        (Terms::DEFAULT, 1, "default"),
        (Terms::PLAIN, 2, "plain"),
        (Terms::EDDY, 3, "eddy"),
        (Terms::INVISCID, 4, "inviscid"),
        (Terms::OWN_CONTINUITY, 5, "own_continuity"),
        (Terms::NONE, 6, "none"),
    ]
    .into_iter()
    .find(|s| s.0 == t)
    .map_or((0, "general"), |s| (s.1, s.2));
    match set {
        1 => forces_with::<D, G, 1>(pr, geo, inp, acc, drho, shift, t),
        2 => forces_with::<D, G, 2>(pr, geo, inp, acc, drho, shift, t),
        3 => forces_with::<D, G, 3>(pr, geo, inp, acc, drho, shift, t),
        4 => forces_with::<D, G, 4>(pr, geo, inp, acc, drho, shift, t),
        5 => forces_with::<D, G, 5>(pr, geo, inp, acc, drho, shift, t),
        6 => body_force_only(inp, acc, drho),
        _ => forces_with::<D, G, 0>(pr, geo, inp, acc, drho, shift, t),
    }
    name
}

/// [`forces`] without a term: what the pair loop would add, row by row (`0 + f` and `+ 0.0`,
/// so the same bits, signed zeros included), without visiting a pair.
fn body_force_only<D: Dim>(inp: &ForceIn<'_, D>, acc: &mut [D::V], drho: &mut [f64]) {
    let fluid = |i: usize| inp.kind.is_empty() || inp.kind[i] == crate::walls::FLUID;
    acc.par_iter_mut()
        .zip(drho.par_iter_mut())
        .enumerate()
        .filter(|(i, _)| fluid(*i))
        .for_each(|(_, (a, dr))| {
            *a += D::V::ZERO + inp.body_force;
            *dr += 0.0;
        });
}

/// The force loop's SIMD lanes where they apply ([`lanes`]): 3D (stored or indexed list) or 2D
/// (stored list), a term set 1 to 5 of [`forces_with`], AVX2 (and `TSPH_SIMD` not `off`);
/// elsewhere `rows4` is `None`.
struct Lanes<'a, D: Dim> {
    #[cfg(target_arch = "x86_64")]
    on: Option<LanesOn<'a>>,
    _d: std::marker::PhantomData<(&'a (), D)>,
}

/// What [`lanes::rows4`] reads.
#[cfg(target_arch = "x86_64")]
struct LanesOn<'a> {
    /// The stored active list, or (`None`) the indexed one `ix`.
    st: Option<crate::neighbours::Stored<'a>>,
    ix: Option<lanes::Indexed3<'a>>,
    /// The particles in 3D (empty in 2D), in 2D (empty in 3D).
    parts: &'a [PairData<glam::DVec3>],
    parts2: &'a [PairData<glam::DVec2>],
    grad: &'a [f64],
    nu_t: &'a [f64],
    consts: Coeffs,
    set: u8,
    /// Whether the 3D rows run eight at a time in AVX-512 lanes ([`lanes8`]).
    wide: bool,
}

impl<'a, D: Dim> Lanes<'a, D> {
    #[allow(unused_variables)]
    fn new<G: PairGeom<D>>(geo: &'a G, inp: &ForceIn<'a, D>, set: u8, pr: &Params) -> Self {
        #[cfg(target_arch = "x86_64")]
        let on = {
            let st = geo.stored();
            let ix = geo.indexed().and_then(lanes::Indexed3::of);
            let listed = st.is_some() || ix.is_some();
            let d2 = lanes_2d::<D>() && listed;
            ((lanes_3d::<D>() && listed || d2) && (1..=5).contains(&set)).then(|| {
                // D is D3 (D::V is DVec3, the particles PairData<DVec3>) or D2 (DVec2).
                let n = inp.particles.len();
                let (n3, n2) = if d2 { (0, n) } else { (n, 0) };
                let ptr = inp.particles.as_ptr();
                LanesOn {
                    st,
                    ix,
                    parts: unsafe { std::slice::from_raw_parts(ptr as *const _, n3) },
                    parts2: unsafe { std::slice::from_raw_parts(ptr as *const _, n2) },
                    grad: bytemuck::cast_slice(inp.grad_rho),
                    nu_t: inp.nu_t,
                    consts: Coeffs::of(pr),
                    set,
                    wide: !d2 && lanes8::available(),
                }
            })
        };
        Lanes {
            #[cfg(target_arch = "x86_64")]
            on,
            _d: std::marker::PhantomData,
        }
    }

    /// Rows `i..i + 8`'s sums over all their entries in AVX-512 lanes ([`lanes8::rows8`]),
    /// where they run (3D) and no row is empty.
    #[inline(always)]
    #[allow(unused_variables)]
    fn rows8(&self, i: usize) -> Option<[Sums<D>; 8]> {
        #[cfg(target_arch = "x86_64")]
        if let Some(o) = self.on.as_ref().filter(|o| o.wide) {
            // Safety: AVX-512F and AVX2 detected (`wide`), the list is the particles' own,
            // i + 8 ≤ n (the caller's chunk holds rows i..i + 8), grad and nu_t as in rows4.
            let sums = unsafe {
                match (&o.st, &o.ix) {
                    (Some(st), _) => {
                        let (g, lens) = lanes8::StoredRows8::new(st, i)?;
                        o.rows8(&g, lens, i)
                    }
                    (None, Some(ix)) => {
                        let (g, lens) = lanes8::IndexedRows8::new(ix, i)?;
                        o.rows8(&g, lens, i)
                    }
                    (None, None) => unreachable!("LanesOn has a list"),
                }
            };
            let v = |x: glam::DVec3| D::V::from_slice_(&x.to_array());
            return Some(sums.map(|(a, sh, dr)| (v(a), v(sh), dr)));
        }
        None
    }

    /// Rows `i..i + 4`'s sums over their first `m` entries, with `m` (see [`lanes::rows4`]).
    #[inline(always)]
    #[allow(unused_variables)]
    fn rows4(&self, i: usize) -> Option<([Sums<D>; 4], usize)> {
        #[cfg(target_arch = "x86_64")]
        if let Some(o) = &self.on {
            // Safety: AVX2 was detected, the list is the particles' own, i + 4 ≤ n (the
            // caller's chunk holds rows i..i + 4), grad holds 3 values per particle (sets 1,
            // 3 and 5: `grad_rho` in their terms) and nu_t one (set 3).
            if !o.parts2.is_empty() {
                // Safety: as below, with grad 2 values per particle.
                let (sums, m) = unsafe {
                    match (&o.st, &o.ix) {
                        (Some(st), _) => {
                            let (g, m) = lanes::StoredRows::<5>::new(st, i);
                            (o.rows4_2d(&g, m, i), m)
                        }
                        (None, Some(ix)) => {
                            let (g, m) = lanes::IndexedRows2::new(ix, i);
                            (o.rows4_2d(&g, m, i), m)
                        }
                        (None, None) => unreachable!("LanesOn has a list"),
                    }
                };
                let v = |x: glam::DVec2| D::V::from_slice_(&x.to_array());
                return Some((sums.map(|(a, sh, dr)| (v(a), v(sh), dr)), m));
            }
            let (sums, m) = unsafe {
                match (&o.st, &o.ix) {
                    (Some(st), _) => {
                        let (g, m) = lanes::StoredRows::<6>::new(st, i);
                        (o.rows4(&g, m, i), m)
                    }
                    (None, Some(ix)) => {
                        let (g, m) = lanes::IndexedRows::new(ix, i);
                        (o.rows4(&g, m, i), m)
                    }
                    (None, None) => unreachable!("LanesOn has a list"),
                }
            };
            let v = |x: glam::DVec3| D::V::from_slice_(&x.to_array());
            return Some((sums.map(|(a, sh, dr)| (v(a), v(sh), dr)), m));
        }
        None
    }
}

#[cfg(target_arch = "x86_64")]
impl LanesOn<'_> {
    /// [`lanes::rows4`] of the term set over `m` entries of `geo`, rows `i..i + 4`.
    ///
    /// # Safety
    /// As [`lanes::rows4`].
    #[inline(always)]
    unsafe fn rows4<G: lanes::Geo4>(&self, geo: &G, m: usize, i: usize) -> [Sums<tsph_sdk::D3>; 4] {
        let (p, g, nt, k) = (self.parts, self.grad, self.nu_t, &self.consts);
        match self.set {
            1 => lanes::rows4::<false, false, true, true, G>(geo, m, p, g, nt, k, i),
            2 => lanes::rows4::<true, false, true, true, G>(geo, m, p, g, nt, k, i),
            3 => lanes::rows4::<false, true, true, true, G>(geo, m, p, g, nt, k, i),
            4 => lanes::rows4::<true, false, false, true, G>(geo, m, p, g, nt, k, i),
            _ => lanes::rows4::<false, false, true, false, G>(geo, m, p, g, nt, k, i),
        }
    }

    /// [`lanes8::rows8`] of the term set over the rows `i..i + 8` of `geo`.
    ///
    /// # Safety
    /// As [`lanes8::rows8`].
    #[inline(always)]
    unsafe fn rows8<G: lanes8::Geo8>(
        &self,
        geo: &G,
        lens: lanes8::Lens,
        i: usize,
    ) -> [Sums<tsph_sdk::D3>; 8] {
        let (p, g, nt, k) = (self.parts, self.grad, self.nu_t, &self.consts);
        match self.set {
            1 => lanes8::rows8::<false, false, true, true, G>(geo, lens, p, g, nt, k, i),
            2 => lanes8::rows8::<true, false, true, true, G>(geo, lens, p, g, nt, k, i),
            3 => lanes8::rows8::<false, true, true, true, G>(geo, lens, p, g, nt, k, i),
            4 => lanes8::rows8::<true, false, false, true, G>(geo, lens, p, g, nt, k, i),
            _ => lanes8::rows8::<false, false, true, false, G>(geo, lens, p, g, nt, k, i),
        }
    }

    /// [`lanes::rows4_2d`] of the term set over `m` entries of `geo`, rows `i..i + 4`.
    ///
    /// # Safety
    /// As [`lanes::rows4_2d`].
    #[inline(always)]
    unsafe fn rows4_2d<G: lanes::Geo2>(
        &self,
        geo: &G,
        m: usize,
        i: usize,
    ) -> [Sums<tsph_sdk::D2>; 4] {
        let (p, g, nt, k) = (self.parts2, self.grad, self.nu_t, &self.consts);
        match self.set {
            1 => lanes::rows4_2d::<false, false, true, true, G>(geo, m, p, g, nt, k, i),
            2 => lanes::rows4_2d::<true, false, true, true, G>(geo, m, p, g, nt, k, i),
            3 => lanes::rows4_2d::<false, true, true, true, G>(geo, m, p, g, nt, k, i),
            4 => lanes::rows4_2d::<true, false, false, true, G>(geo, m, p, g, nt, k, i),
            _ => lanes::rows4_2d::<false, false, true, false, G>(geo, m, p, g, nt, k, i),
        }
    }
}

/// The force loop's constants of a run.
#[derive(Clone, Copy)]
struct Coeffs {
    /// ν (ν_i = ν + ν_t,i, or ν + 0 without ν_t).
    nu: f64,
    eta2: f64,
    delta: f64,
    zeta: f64,
    mcg: f64,
    alpha_h_c: f64,
    shift_cap: f64,
    inv_wdx: f64,
}

impl Coeffs {
    fn of(pr: &Params) -> Coeffs {
        Coeffs {
            nu: pr.nu,
            eta2: pr.eta2,
            delta: delta_hc(pr),
            zeta: zeta_of(pr),
            mcg: 2.0 * (pr.dim as f64 + 2.0),
            alpha_h_c: pr.alpha * pr.h * pr.c0,
            shift_cap: 0.5 * pr.u_ref,
            inv_wdx: 1.0 / pr.w_dx,
        }
    }
}

/// A particle's sums of pair terms: acceleration, shifting sum, dρ/dt.
type Sums<D> = (<D as Dim>::V, <D as Dim>::V, f64);

/// Particle `i`'s pair terms `t` over the entries `ks` of its row, added to `sums` in the
/// row's order (the force loop's scalar body; [`lanes`] does the same operations).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn row<D: Dim, G: PairGeom<D>>(
    t: Terms,
    k: &Coeffs,
    pr: &Params,
    geo: &G,
    inp: &ForceIn<'_, D>,
    i: usize,
    ks: std::ops::Range<usize>,
    sums: Sums<D>,
) -> Sums<D> {
    let Coeffs {
        eta2,
        delta,
        mcg,
        alpha_h_c,
        inv_wdx,
        ..
    } = *k;
    let is_fluid = |i: usize| !t.walls || inp.kind[i] == crate::walls::FLUID;
    let pd = &inp.particles[i];
    let (vi, rhoi, pi_r2) = (pd.v, pd.rho, pd.p_r2);
    let inv_rhoi = 1.0 / rhoi;
    let nui = pr.nu + if t.nu_t { inp.nu_t[i] } else { 0.0 };
    let gi = if t.grad_rho {
        inp.grad_rho[i]
    } else {
        D::V::ZERO
    };
    let (mut a, mut sh, mut dr) = sums;
    for k in ks {
        let (j, dx, r, w, f) = geo.pair(i, k);
        let pj = &inp.particles[j];
        let (mj, rhoj, vj, pj_r2) = (pj.m, pj.rho, pj.vol, pj.p_r2);
        let dv = vi - pj.v;
        let gw = dx * f;
        let r2 = r * r;
        if t.continuity {
            dr += match inp.wall_continuity {
                Some((mode, axis)) if t.wall_continuity && !is_fluid(j) => {
                    terms::wall_continuity(mode, axis, mj, vi, pj.v, inp.wall_vel[j], gw)
                }
                _ => terms::continuity(mj, dv, gw),
            };
        }
        if t.diffusion && is_fluid(j) {
            let gj = if t.grad_rho {
                inp.grad_rho[j]
            } else {
                D::V::ZERO
            };
            dr += terms::density_diffusion(delta, vj, rhoi, rhoj, gi, gj, dx, f);
        }
        let mut coef = 0.0;
        if t.pressure {
            coef += terms::pressure(mj, pi_r2, pj_r2);
        }
        let vdotx = dv.dot_(dx);
        if t.artificial {
            coef += terms::artificial_viscosity(mj, alpha_h_c, vdotx, r2, eta2, rhoi, rhoj);
        }
        if let Some(form) = t.viscosity {
            let nuj = pr.nu + if t.nu_t { inp.nu_t[j] } else { 0.0 };
            match form {
                ViscosityForm::Morris => {
                    a += dv * terms::viscosity_morris(mj, vj, inv_rhoi, nui, nuj, r2, f, eta2);
                }
                ViscosityForm::MonaghanCleary => {
                    coef += terms::viscosity_mcg(mj, mcg, nui, nuj, vdotx, rhoi, rhoj, r2, eta2);
                }
            }
        }
        a += gw * coef;
        if t.shifting {
            sh += gw * terms::shifting_weight(vj, w, inv_wdx);
        }
    }
    (a, sh, dr)
}

/// [`forces`] with the term set `t`, a constant when `SET` names one (1: [`Terms::DEFAULT`],
/// 2: [`Terms::PLAIN`], 3: [`Terms::EDDY`], 4: [`Terms::INVISCID`], 5: [`Terms::OWN_CONTINUITY`];
/// 0: `t` as given).
#[allow(clippy::too_many_arguments)]
#[multiversion::multiversion(targets("x86_64+avx+avx2"))]
fn forces_with<D: Dim, G: PairGeom<D>, const SET: u8>(
    pr: &Params,
    geo: &G,
    inp: &ForceIn<'_, D>,
    acc: &mut [D::V],
    drho: &mut [f64],
    shift: &mut [D::V],
    t: Terms,
) {
    // The set is chosen again inside the chunk closure: rayon calls that closure through a
    // reference to its captures, so a `t` captured from out here would be read from memory at
    // every test, and the three copies would compile to the same code.
    let terms = move || match SET {
        1 => Terms::DEFAULT,
        2 => Terms::PLAIN,
        3 => Terms::EDDY,
        4 => Terms::INVISCID,
        5 => Terms::OWN_CONTINUITY,
        _ => t,
    };
    let k = Coeffs::of(pr);
    let simd = Lanes::<D>::new(geo, inp, SET, pr);
    acc.par_chunks_mut(CHUNK)
        .zip(drho.par_chunks_mut(CHUNK))
        .zip(shift.par_chunks_mut(CHUNK))
        .enumerate()
        .for_each(|(c, ((acc_c, drho_c), shift_c))| {
            let t = terms();
            let is_fluid = |i: usize| !t.walls || inp.kind[i] == crate::walls::FLUID;
            let zero: Sums<D> = (D::V::ZERO, D::V::ZERO, 0.0);
            let len = acc_c.len();
            let row = |i, ks, sums| row::<D, G>(t, &k, pr, geo, inp, i, ks, sums);
            let mut write = |l: usize, (a, sh, dr): Sums<D>| {
                acc_c[l] += a + inp.body_force;
                drho_c[l] += dr;
                if t.shifting {
                    shift_c[l] -= cap_length(sh * k.zeta, k.shift_cap);
                }
            };
            let mut l = 0;
            while l < len {
                let i = c * CHUNK + l;
                if l + 8 <= len {
                    if let Some(sums) = simd.rows8(i) {
                        for (q, s) in sums.into_iter().enumerate() {
                            write(l + q, s);
                        }
                        l += 8;
                        continue;
                    }
                }
                if l + 4 <= len {
                    if let Some((sums, m)) = simd.rows4(i) {
                        for (q, s) in sums.into_iter().enumerate() {
                            let ks = geo.range(i + q);
                            write(l + q, row(i + q, ks.start + m..ks.end, s));
                        }
                        l += 4;
                        continue;
                    }
                }
                if is_fluid(i) {
                    write(l, row(i, geo.range(i), zero));
                }
                l += 1;
            }
        });
}
