//! The 3D force loop of the default and plain term sets (and [`rows4_2d`], its 2D twin) with
//! four particles in the four f64 lanes of an AVX2 register: lane `q` walks row `i + q` of the stored active list, entry `k`
//! of every row at once, for `k` below the shortest of the four rows; the rest of each row is
//! left to the scalar loop, which carries on from the lane's sums.
//!
//! Same bits as the scalar loop: each lane does the scalar loop's operations on its own
//! particle in the same order (no FMA, no reassociation; `x + 0.0`, negations and divisions
//! kept as written), so the four sums are the scalar sums, entry for entry. The vectors run
//! across particles, not across one particle's pairs, for that reason: a sum over pairs split
//! into lanes would be a different sum. The rows are read as they are stored (`x_ij, r, W, F`
//! per entry, one `PairData` cache line per neighbour) and transposed in registers.
//!
//! The terms of one entry live once, for both dimensions and both widths: [`pair_terms`]
//! (forces; generic over `D` and the vector, four lanes here and eight in `lanes8`) and
//! [`derived_pair`] (M, ∇u, ∇ρ), generic over `D` and the vector as `pair_terms`; the loops
//! around them only load and transpose each layout's entries.

use super::vector::Lane;
use super::{Coeffs, PairData, Sums};
use crate::neighbours::Stored;
use core::arch::x86_64::*;
use glam::DVec3;
use tsph_sdk::D3;

/// Whether this process runs [`rows4`] (AVX2 present and `TSPH_SIMD` not `off`: the switch
/// lets a user or a test time or check the scalar loop on the same machine).
pub(super) fn available() -> bool {
    use std::sync::OnceLock;
    static ON: OnceLock<bool> = OnceLock::new();
    *ON.get_or_init(|| {
        std::env::var("TSPH_SIMD").map_or(true, |v| v != "off")
            && std::arch::is_x86_feature_detected!("avx")
            && std::arch::is_x86_feature_detected!("avx2")
    })
}

/// `(a₀b₀ + a₁b₁) + a₂b₂` (in 2D `a₀b₀ + a₁b₁`), the order of glam's `dot`.
#[inline(always)]
unsafe fn dot<V: Lane, const D: usize>(a: [V; D], b: [V; D]) -> V {
    let mut s = a[0].mul(b[0]);
    for c in 1..D {
        s = s.add(a[c].mul(b[c]));
    }
    s
}

/// Pressure: `0 + −(m_j (p_i/ρ_i² + p_j/ρ_j²))`, the scalar `0.0 + terms::pressure`.
#[inline(always)]
unsafe fn pressure<V: Lane>(mj: V, pi_r2: V, pj_r2: V) -> V {
    V::splat(0.0).add(mj.mul(pi_r2.add(pj_r2)).neg())
}

/// Morris: `(ν_i V_j + ν_j m_j/ρ_i) r²F/(r² + η²)`, as `terms::viscosity_morris`.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
unsafe fn morris<V: Lane>(nui: V, nuj: V, vj: V, mj: V, inv_rhoi: V, r2: V, f: V, eta2: V) -> V {
    let nv = nui.mul(vj).add(nuj.mul(mj.mul(inv_rhoi)));
    nv.mul(r2.mul(f)).div(r2.add(eta2))
}

/// Shifting weight `V_j (1 + 0.2 q²q²)`, `q = W/W(Δx)`, as `terms::shifting_weight`.
#[inline(always)]
unsafe fn shift_weight<V: Lane>(vj: V, w: V, inv_wdx: V) -> V {
    let q = w.mul(inv_wdx);
    let q2 = q.mul(q);
    let t = V::splat(0.2).mul(q2).mul(q2);
    vj.mul(V::splat(1.0).add(t))
}

/// The lanes' particles' own values and the run's constants, as [`pair_terms`] reads them.
pub(super) struct Own<V, const D: usize> {
    v: [V; D],
    rho: V,
    p_r2: V,
    inv_rho: V,
    /// ∇ρ (zero in the plain set).
    g: [V; D],
    /// ν_i: ν + ν_t,i, or ν + 0 (also ν_j then).
    nui: V,
    /// ν, for ν_j = ν + ν_t,j.
    nu0: V,
    eta2: V,
    delta: V,
    inv_wdx: V,
}

impl<V: Lane, const D: usize> Own<V, D> {
    /// The own values of particles `i..i + LANES` (`nu_t`: one value per particle, read if
    /// `NU_T`).
    #[inline(always)]
    pub(super) unsafe fn new<const NU_T: bool>(
        (v, rho, p_r2, g): ([V; D], V, V, [V; D]),
        c: &Coeffs,
        nu_t: &[f64],
        i: usize,
    ) -> Self {
        let nu0 = V::splat(c.nu);
        // ν_i = ν + ν_t,i (or ν + 0).
        let nui = if NU_T {
            nu0.add(V::loadu(nu_t.as_ptr().add(i)))
        } else {
            V::splat(c.nu + 0.0)
        };
        Own {
            v,
            rho,
            p_r2,
            inv_rho: V::splat(1.0).div(rho),
            g,
            nui,
            nu0,
            eta2: V::splat(c.eta2),
            delta: V::splat(c.delta),
            inv_wdx: V::splat(c.inv_wdx),
        }
    }
}

/// One entry of the lanes' rows: `x_ij`, r, W, F and the neighbours' `[v, ρ, m, V, p/ρ²]`.
pub(super) struct Pair<V, const D: usize> {
    pub dx: [V; D],
    pub r: V,
    pub w: V,
    pub f: V,
    pub v: [V; D],
    pub rho: V,
    pub m: V,
    pub vol: V,
    pub p_r2: V,
}

/// The running sums of the lanes' rows: acceleration, shifting sum, dρ/dt.
pub(super) struct Acc<V, const D: usize> {
    pub a: [V; D],
    pub sh: [V; D],
    pub dr: V,
}

impl<V: Lane, const D: usize> Acc<V, D> {
    #[inline(always)]
    pub(super) unsafe fn zero() -> Self {
        let z = V::splat(0.0);
        Acc {
            a: [z; D],
            sh: [z; D],
            dr: z,
        }
    }
}

/// Adds one entry's terms to the sums of the lanes in `m`, the scalar loop's operations in its
/// order (`row` in `physics.rs`): continuity (if `CONT`), δ-SPH (unless `PLAIN`; `gj` the
/// neighbours' ∇ρ),
/// pressure, Morris viscosity (if `VISC`; with `nut_j`, the neighbours' ν_t, if `NU_T`),
/// shifting (unless `PLAIN`).
#[inline(always)]
pub(super) unsafe fn pair_terms<
    V: Lane,
    const D: usize,
    const PLAIN: bool,
    const NU_T: bool,
    const VISC: bool,
    const CONT: bool,
>(
    o: &Own<V, D>,
    p: &Pair<V, D>,
    gj: [V; D],
    nut_j: V,
    s: &mut Acc<V, D>,
    m: V::Mask,
) {
    let mut dv = o.v;
    let mut gw = p.dx;
    for c in 0..D {
        dv[c] = o.v[c].sub(p.v[c]);
        gw[c] = p.dx[c].mul(p.f);
    }
    let r2 = p.r.mul(p.r);
    if CONT {
        // Continuity: m_j dv·gw.
        s.dr = s.dr.add_in(p.m.mul(dot(dv, gw)), m);
    }
    if !PLAIN {
        // δ-SPH: δhc0 V_j (−2F) [(ρ_j − ρ_i) + ½(∇ρ_i + ∇ρ_j)·x_ij].
        let mut sum = gj;
        for c in 0..D {
            sum[c] = o.g[c].add(gj[c]);
        }
        let sdot = dot(sum, p.dx);
        let diff = p.rho.sub(o.rho).add(V::splat(0.5).mul(sdot));
        let m2f = V::splat(-2.0).mul(p.f);
        let k = o.delta.mul(p.vol).mul(m2f);
        s.dr = s.dr.add_in(k.mul(diff), m);
    }
    let coef = pressure(p.m, o.p_r2, p.p_r2);
    if VISC {
        let nuj = if NU_T { o.nu0.add(nut_j) } else { o.nui };
        let visc = morris(o.nui, nuj, p.vol, p.m, o.inv_rho, r2, p.f, o.eta2);
        for c in 0..D {
            s.a[c] = s.a[c].add_in(dv[c].mul(visc), m);
        }
    }
    for c in 0..D {
        s.a[c] = s.a[c].add_in(gw[c].mul(coef), m);
    }
    if !PLAIN {
        let sw = shift_weight(p.vol, p.w, o.inv_wdx);
        for c in 0..D {
            s.sh[c] = s.sh[c].add_in(gw[c].mul(sw), m);
        }
    }
}

/// The four lanes of `v`.
#[inline(always)]
unsafe fn out(v: __m256d) -> [f64; 4] {
    let mut x = [0.0; 4];
    _mm256_storeu_pd(x.as_mut_ptr(), v);
    x
}

/// Transposes four rows `[x y z w]` into the columns `x`, `y`, `z`, `w`.
#[inline(always)]
pub(super) unsafe fn transpose(r: [__m256d; 4]) -> [__m256d; 4] {
    let t0 = _mm256_unpacklo_pd(r[0], r[1]);
    let t1 = _mm256_unpackhi_pd(r[0], r[1]);
    let t2 = _mm256_unpacklo_pd(r[2], r[3]);
    let t3 = _mm256_unpackhi_pd(r[2], r[3]);
    [
        _mm256_permute2f128_pd(t0, t2, 0x20),
        _mm256_permute2f128_pd(t1, t3, 0x20),
        _mm256_permute2f128_pd(t0, t2, 0x31),
        _mm256_permute2f128_pd(t1, t3, 0x31),
    ]
}

/// Where [`rows4`] gets the geometry of entry `k` of its four rows.
pub(super) trait Geo4 {
    /// The four rows' neighbours `j` at entry `k` and their `[x_ij (3), r, W, F]` in lanes.
    ///
    /// # Safety
    /// AVX2 must be present; `k` below the shortest row's length.
    unsafe fn at(&self, k: usize) -> ([usize; 4], [__m256d; 6]);
}

/// Four rows of a stored active list, `PER` values per entry (`x_ij, r, W, F`: 6 in 3D, read
/// as [`Geo4`], 5 in 2D, as [`Geo2`]).
pub(super) struct StoredRows<const PER: usize> {
    g0: [*const f64; 4],
    j0: [*const u32; 4],
}

impl<const PER: usize> StoredRows<PER> {
    /// Four rows from their entries' pointers: `g0[q]` row `q`'s entry 0's `PER` values, `j0[q]`
    /// its `j` (for `lanes8`, which points them at each row's entry of the step).
    pub(super) fn from_parts(g0: [*const f64; 4], j0: [*const u32; 4]) -> Self {
        StoredRows { g0, j0 }
    }

    /// Rows `i..i + 4` of `st`, with the shortest row's length.
    pub(super) fn new(st: &Stored<'_>, i: usize) -> (Self, usize) {
        let row = |q: usize| st.astart[i + q] as usize..st.aend[i + q] as usize;
        let m = (0..4).map(|q| row(q).len()).min().unwrap();
        assert!((0..4).all(|q| row(q).end <= st.aj.len() && PER * row(q).end <= st.geom.len()));
        let g0 = [0, 1, 2, 3].map(|q| st.geom[row(q).start * PER..].as_ptr());
        let j0 = [0, 1, 2, 3].map(|q| st.aj[row(q).start..].as_ptr());
        (StoredRows { g0, j0 }, m)
    }
}

// The `at`s use loops, not closures: a closure has no target features of its own, so the
// intrinsics in it would not inline (`at` inlines into rows4, which has AVX2).
impl Geo4 for StoredRows<6> {
    #[inline(always)]
    unsafe fn at(&self, k: usize) -> ([usize; 4], [__m256d; 6]) {
        let mut rows = [_mm256_setzero_pd(); 4];
        let mut wf = [_mm_setzero_pd(); 4];
        let mut j = [0; 4];
        for q in 0..4 {
            let e = self.g0[q].add(6 * k);
            rows[q] = _mm256_loadu_pd(e);
            wf[q] = _mm_loadu_pd(e.add(4));
            j[q] = *self.j0[q].add(k) as usize;
        }
        let [dx, dy, dz, r] = transpose(rows);
        // W and F of the four entries: [w0 f0 w2 f2] and [w1 f1 w3 f3] unpacked.
        let t0 = _mm256_set_m128d(wf[2], wf[0]);
        let t1 = _mm256_set_m128d(wf[3], wf[1]);
        let (w, f) = (_mm256_unpacklo_pd(t0, t1), _mm256_unpackhi_pd(t0, t1));
        (j, [dx, dy, dz, r, w, f])
    }
}

/// An indexed active list (`neighbours::Indexed`) as [`IndexedRows`] (3D) and [`IndexedRows2`]
/// (2D) read it.
pub(super) struct Indexed3<'a> {
    pub astart: &'a [u32],
    pub aend: &'a [u32],
    pub aj: &'a [u32],
    pub ashift: &'a [u8],
    /// Three values per particle in 3D, two in 2D.
    pub pos: &'a [f64],
    /// The image offsets padded to four values (the fourth 0; in 2D the first two read).
    pub table: [[f64; 4]; 27],
    /// W and F of each entry, or (`kq`, the quintic's constants) none: W and F recomputed.
    pub wf: &'a [f64],
    pub kq: Option<[f64; 3]>,
}

impl<'a> Indexed3<'a> {
    /// The lanes' view of the indexed list `x`; `None` for a list without W and F of another
    /// kernel than the quintic (the lanes evaluate the quintic only): the scalar loops.
    pub(super) fn of<D: tsph_sdk::Dim>(x: &'a crate::neighbours::Indexed<'a, D>) -> Option<Self> {
        let kq = x.kernel.and_then(|k| k.quintic_consts());
        (x.kernel.is_none() || kq.is_some()).then(|| Indexed3 {
            astart: x.astart,
            aend: x.aend,
            aj: x.aj,
            ashift: x.ashift,
            pos: bytemuck::cast_slice(x.pos),
            table: crate::neighbours::padded_table::<D>(&x.table),
            wf: x.wf,
            kq,
        })
    }

    /// Rows `i..i + 4`' first entries and the shortest row's length, every entry of the rows
    /// and the four particles' `dim` position values checked in bounds.
    fn rows(&self, i: usize, dim: usize) -> ([usize; 4], usize) {
        let row = |q: usize| self.astart[i + q] as usize..self.aend[i + q] as usize;
        let m = (0..4).map(|q| row(q).len()).min().unwrap();
        let wf = |e: usize| self.kq.is_some() || 2 * e <= self.wf.len();
        let fits = |e: usize| e <= self.aj.len() && e <= self.ashift.len() && wf(e);
        assert!((0..4).all(|q| fits(row(q).end)));
        assert!(dim * (i + 4) <= self.pos.len());
        ([0, 1, 2, 3].map(|q| row(q).start), m)
    }
}

/// The quintic spline's W and F at the lanes' distances, [`crate::kernel::Kernel::eval`]'s
/// operations lane by lane (`kq`: 1/h and the two factors), so the same bits as the geometry
/// pass's.
#[inline(always)]
pub(crate) unsafe fn quintic<V: Lane>(kq: &[f64; 3], r: V) -> (V, V) {
    let q = r.mul(V::splat(kq[0]));
    let zero = V::splat(0.0);
    // `(k − q).max(0.0)`: for a finite q the same as maxpd's.
    let a = V::splat(3.0).sub(q).max(zero);
    let b = V::splat(2.0).sub(q).max(zero);
    let c = V::splat(1.0).sub(q).max(zero);
    let (a2, b2, c2) = (a.mul(a), b.mul(b), c.mul(c));
    let (a4, b4, c4) = (a2.mul(a2), b2.mul(b2), c2.mul(c2));
    let b4s = V::splat(6.0).mul(b4);
    let c4s = V::splat(15.0).mul(c4);
    // f = ((a⁴a − (6b⁴)b) + (15c⁴)c); dfq = (−5 ((a⁴ − 6b⁴) + 15c⁴)) / q.
    let f = a4.mul(a).sub(b4s.mul(b)).add(c4s.mul(c));
    let s = a4.sub(b4s).add(c4s);
    let dfq = V::splat(-5.0).mul(s).div(q);
    (V::splat(kq[1]).mul(f), V::splat(kq[2]).mul(dfq))
}

/// Four rows of an indexed active list, their geometry recomputed entry by entry with
/// `neighbours::update_geometry`'s operations (`x_ij = (x_i − x_j) − t`, `r² = (x² + y²) + z²`,
/// `r = √r²`; W and F as stored), so the same bits as the stored rows.
pub(super) struct IndexedRows<'a> {
    ix: &'a Indexed3<'a>,
    k0: [usize; 4],
    xi: [__m256d; 4],
}

impl<'a> IndexedRows<'a> {
    /// Rows `i..i + 4` of `ix`, with the shortest row's length.
    ///
    /// # Safety
    /// AVX2 must be present; `i + 4` at most the number of particles.
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn new(ix: &'a Indexed3<'a>, i: usize) -> (Self, usize) {
        let (k0, m) = ix.rows(i, 3);
        let mask3 = _mm256_setr_epi64x(-1, -1, -1, 0);
        let xi = [0, 1, 2, 3].map(|q| _mm256_maskload_pd(ix.pos.as_ptr().add(3 * (i + q)), mask3));
        (IndexedRows { ix, k0, xi }, m)
    }
}

impl Geo4 for IndexedRows<'_> {
    #[inline(always)]
    unsafe fn at(&self, k: usize) -> ([usize; 4], [__m256d; 6]) {
        let ix = self.ix;
        let e = self.k0.map(|k0| k0 + k);
        let (j, d, r2) = ix.diffs(&self.xi, e);
        let r = _mm256_sqrt_pd(r2);
        let [dx, dy, dz, _] = transpose(d);
        let (w, f) = match &ix.kq {
            Some(kq) => quintic(kq, r),
            None => ix.wf4(e),
        };
        (j, [dx, dy, dz, r, w, f])
    }
}

impl Indexed3<'_> {
    /// The 3D entries `e` (one per lane, of the rows whose particles are at `xi`): their `j`,
    /// their `[x y z 0]` rows of `x_ij = (x_i − x_j) − t` and their r² (`(x² + y²) + z²`, as
    /// `neighbours::lanes`), as [`IndexedRows`] and `lanes8::IndexedRows8` read them.
    ///
    /// # Safety
    /// AVX2 must be present; every entry of `e` in bounds (`Indexed3::rows`), `xi` four long.
    #[inline(always)]
    pub(super) unsafe fn diffs(
        &self,
        xi: &[__m256d],
        e: [usize; 4],
    ) -> ([usize; 4], [__m256d; 4], __m256d) {
        let mask3 = _mm256_setr_epi64x(-1, -1, -1, 0);
        let mut d = [_mm256_setzero_pd(); 4];
        let mut sq = d;
        let mut j = [0; 4];
        for q in 0..4 {
            j[q] = *self.aj.get_unchecked(e[q]) as usize;
            let s = *self.ashift.get_unchecked(e[q]) as usize;
            let p = _mm256_maskload_pd(self.pos.as_ptr().add(3 * j[q]), mask3);
            let t = _mm256_loadu_pd(self.table.get_unchecked(s).as_ptr());
            d[q] = _mm256_sub_pd(_mm256_sub_pd(xi[q], p), t);
            sq[q] = _mm256_mul_pd(d[q], d[q]);
        }
        (j, d, crate::neighbours::lanes::r2_of(sq))
    }

    /// The stored W and F of the entries `e` in lanes.
    ///
    /// # Safety
    /// AVX2 must be present; the list holds W and F (`kq` none) and `e` is in bounds.
    #[inline(always)]
    pub(super) unsafe fn wf4(&self, e: [usize; 4]) -> (__m256d, __m256d) {
        let mut wf = [_mm_setzero_pd(); 4];
        for q in 0..4 {
            wf[q] = _mm_loadu_pd(self.wf.as_ptr().add(2 * e[q]));
        }
        // [w0 f0 w2 f2] and [w1 f1 w3 f3] unpacked, as the stored rows.
        let t0 = _mm256_set_m128d(wf[2], wf[0]);
        let t1 = _mm256_set_m128d(wf[3], wf[1]);
        (_mm256_unpacklo_pd(t0, t1), _mm256_unpackhi_pd(t0, t1))
    }
}

/// The sums of rows `i..i + 4` over their first `m` entries (`geo`'s), `m` the shortest
/// row's length. `PLAIN`: the plain set (no δ-SPH, no shifting), else the default;
/// `NU_T`: with the eddy viscosity `nu_t` (one value per particle) in ν_i and ν_j; `VISC`:
/// with Morris's viscous operator (without it, the inviscid set of δ-LES); `CONT`: with the
/// continuity term (without it, the SPH-ε and SPH-α closures' set: they write their own).
///
/// # Safety
/// AVX2 must be present; `geo` must be rows `i..i + 4` of the particles `parts`' active list,
/// `i + 4 ≤ n`; `grad` holds 3 values per particle (unless `PLAIN`), `nu_t` one (if `NU_T`).
// Compiled for AVX-512's register file too where the CPU has it (AVX2 operations, 32 vector
// registers instead of 16: the loop's sums, constants and row pointers spilled to the stack
// with 16); the same operations either way.
#[multiversion::multiversion(targets("x86_64+avx+avx2+avx512f+avx512vl", "x86_64+avx+avx2"))]
pub(super) unsafe fn rows4<
    const PLAIN: bool,
    const NU_T: bool,
    const VISC: bool,
    const CONT: bool,
    G: Geo4,
>(
    geo: &G,
    m: usize,
    parts: &[PairData<DVec3>],
    grad: &[f64],
    nu_t: &[f64],
    c: &Coeffs,
    i: usize,
) -> [Sums<D3>; 4] {
    let pd = parts.as_ptr() as *const f64;
    debug_assert_eq!(std::mem::size_of::<PairData<DVec3>>(), 64);
    let own = |q: usize| &parts[i + q];
    let lanes = |f: &dyn Fn(&PairData<DVec3>) -> f64| {
        _mm256_setr_pd(f(own(0)), f(own(1)), f(own(2)), f(own(3)))
    };
    let v = [lanes(&|p| p.v.x), lanes(&|p| p.v.y), lanes(&|p| p.v.z)];
    let gl = |q: usize, d: usize| if PLAIN { 0.0 } else { grad[3 * (i + q) + d] };
    let gi = [0, 1, 2].map(|d| _mm256_setr_pd(gl(0, d), gl(1, d), gl(2, d), gl(3, d)));
    let o = Own::new::<NU_T>((v, lanes(&|p| p.rho), lanes(&|p| p.p_r2), gi), c, nu_t, i);
    let zero = _mm256_set1_pd(0.0);
    let mask3 = _mm256_setr_epi64x(-1, -1, -1, 0);
    let mut s = Acc::zero();
    for k in 0..m {
        let (j, [dx, dy, dz, r, w, f]) = geo.at(k);
        let [vjx, vjy, vjz, rho] = transpose(j.map(|j| _mm256_loadu_pd(pd.add(8 * j))));
        let [m, vol, p_r2, _] = transpose(j.map(|j| _mm256_loadu_pd(pd.add(8 * j + 4))));
        let gj = if PLAIN {
            [zero; 3]
        } else {
            let gp = j.map(|j| grad.as_ptr().add(3 * j));
            let [gjx, gjy, gjz, _] = transpose(gp.map(|p| _mm256_maskload_pd(p, mask3)));
            [gjx, gjy, gjz]
        };
        let (dx, v) = ([dx, dy, dz], [vjx, vjy, vjz]);
        let p = Pair {
            dx,
            r,
            w,
            f,
            v,
            rho,
            m,
            vol,
            p_r2,
        };
        let nut_j = if NU_T {
            gather4(nu_t.as_ptr(), j, 0, 1)
        } else {
            zero
        };
        pair_terms::<_, 3, PLAIN, NU_T, VISC, CONT>(&o, &p, gj, nut_j, &mut s, ());
    }
    sums_of(s.a, s.sh, s.dr)
}

/// The lanes' sums, lane by lane.
#[inline(always)]
unsafe fn sums_of(a: [__m256d; 3], sh: [__m256d; 3], dr: __m256d) -> [Sums<D3>; 4] {
    let (a, sh, dr) = (a.map(|v| out(v)), sh.map(|v| out(v)), out(dr));
    let v = |x: [[f64; 4]; 3], q: usize| DVec3::new(x[0][q], x[1][q], x[2][q]);
    [0, 1, 2, 3].map(|q| (v(a, q), v(sh, q), dr[q]))
}

/// The derived sums of a vector's rows (one per lane): `mm[c][a]` = M_ac (column c), `gv[c][a]`
/// likewise for ∇u, `gr[a]` = ∇ρ's sum.
pub(super) struct Der<V, const D: usize> {
    pub mm: [[V; D]; D],
    pub gv: [[V; D]; D],
    pub gr: [V; D],
}

impl<V: Lane, const D: usize> Der<V, D> {
    #[inline(always)]
    pub unsafe fn zero() -> Self {
        let z = V::splat(0.0);
        Der {
            mm: [[z; D]; D],
            gv: [[z; D]; D],
            gr: [z; D],
        }
    }
}

/// Adds one entry to the derived sums in the lanes of `on`, the scalar row's operations
/// (`physics::derived_row_with`): `s = F V_j`, with `MM` `M += (−x_ij) ⊗ x_ij s` and
/// `∇ρ += x_ij s (ρ_j − ρ_i)` (`t`), with `GRAD_V` `∇u += du ⊗ x_ij s` (`du = u_j − u_i`).
#[inline(always)]
pub(super) unsafe fn derived_pair<V: Lane, const D: usize, const MM: bool, const GRAD_V: bool>(
    d: [V; D],
    (f, volj, t): (V, V, V),
    du: [V; D],
    acc: &mut Der<V, D>,
    on: V::Mask,
) {
    let s = f.mul(volj);
    let (mut vgw, mut nd) = (d, d);
    for a in 0..D {
        vgw[a] = d[a].mul(s);
        nd[a] = d[a].neg();
    }
    for c in 0..D {
        for a in 0..D {
            if MM {
                acc.mm[c][a] = acc.mm[c][a].add_in(nd[a].mul(vgw[c]), on);
            }
            if GRAD_V {
                acc.gv[c][a] = acc.gv[c][a].add_in(du[a].mul(vgw[c]), on);
            }
        }
    }
    if MM {
        for a in 0..D {
            acc.gr[a] = acc.gr[a].add_in(vgw[a].mul(t), on);
        }
    }
}

/// The derived sums of rows `i..i + 4` of a fused geometry pass's chunk (`ks`: their entries
/// in `aj` and `g`) over their first `m` entries, `m` the shortest row's length: the Bonet–Lok
/// matrix `M = Σ (−x_ij) ⊗ x_ij F V_j`, with `GRAD_V` the velocity gradient's
/// `Σ (u_j − u_i) ⊗ x_ij F V_j`, and `Σ x_ij F V_j (ρ_j − ρ_i)`, each lane the scalar row's
/// operations in its order (`physics::derived_row_with`).
///
/// # Safety
/// AVX2 must be present; the entries `ks` lie in `aj` and in `g` (6 values each) and their
/// `j` index `vol`, `rho` and `vel` (3 values per particle); `i + 4 ≤ rho.len()`.
// Compiled for AVX-512's register file too where the CPU has it (AVX2 operations, 32 vector
// registers instead of 16: the sums spilled to the stack
// with 16); the same operations either way.
#[multiversion::multiversion(targets("x86_64+avx+avx2+avx512f+avx512vl", "x86_64+avx+avx2"))]
pub(super) unsafe fn derived4<const GRAD_V: bool>(
    aj: &[u32],
    g: &[f64],
    ks: [std::ops::Range<usize>; 4],
    vol: &[f64],
    rho: &[f64],
    vel: &[f64],
    i: usize,
) -> [(glam::DMat3, glam::DMat3, DVec3); 4] {
    let m = ks.iter().map(|k| k.len()).min().unwrap();
    debug_assert!(ks.iter().all(|k| k.end <= aj.len() && 6 * k.end <= g.len()));
    let rhoi = _mm256_loadu_pd(rho.as_ptr().add(i));
    let (vp, rp, up) = (vol.as_ptr(), rho.as_ptr(), vel.as_ptr());
    let mask3 = _mm256_setr_epi64x(-1, -1, -1, 0);
    let vi = if GRAD_V {
        let [x, y, z, _] =
            transpose([0, 1, 2, 3].map(|q| _mm256_maskload_pd(up.add(3 * (i + q)), mask3)));
        [x, y, z]
    } else {
        [_mm256_setzero_pd(); 3]
    };
    let g0 = ks.clone().map(|k| g.as_ptr().add(6 * k.start));
    let j0 = ks.map(|k| aj.as_ptr().add(k.start));
    let zero = _mm256_set1_pd(0.0);
    let mut acc = Der::<__m256d, _>::zero();
    for k in 0..m {
        let e = g0.map(|p| p.add(6 * k));
        let [dx, dy, dz, _] = transpose(e.map(|p| _mm256_loadu_pd(p)));
        let f = _mm256_setr_pd(*e[0].add(5), *e[1].add(5), *e[2].add(5), *e[3].add(5));
        let j = j0.map(|p| *p.add(k) as usize);
        let (volj, rhoj) = (gather4(vp, j, 0, 1), gather4(rp, j, 0, 1));
        let du = if GRAD_V {
            let [ux, uy, uz, _] = transpose(j.map(|j| _mm256_maskload_pd(up.add(3 * j), mask3)));
            [(ux, vi[0]), (uy, vi[1]), (uz, vi[2])].map(|(a, b)| _mm256_sub_pd(a, b))
        } else {
            [zero; 3]
        };
        let t = _mm256_sub_pd(rhoj, rhoi);
        derived_pair::<_, 3, true, GRAD_V>([dx, dy, dz], (f, volj, t), du, &mut acc, ());
    }
    let Der { mm, gv, gr } = acc;
    let (mm, gv, gr) = (
        mm.map(|c| c.map(|v| out(v))),
        gv.map(|c| c.map(|v| out(v))),
        gr.map(|v| out(v)),
    );
    [0, 1, 2, 3].map(|q| {
        let mat = |x: &[[[f64; 4]; 3]; 3]| {
            let col = |c: usize| DVec3::new(x[c][0][q], x[c][1][q], x[c][2][q]);
            glam::DMat3::from_cols(col(0), col(1), col(2))
        };
        (mat(&mm), mat(&gv), DVec3::new(gr[0][q], gr[1][q], gr[2][q]))
    })
}

/// [`derived4`] in 2D over four rows of a stored 2D active list (`x_ij, y_ij, r, W, F` per
/// entry, from `g`; `ks`: the rows' entries): the same sums without z, each lane the scalar
/// row's operations in its order. Returns per row the columns of M and of ∇u and ∇ρ's sum.
///
/// # Safety
/// AVX2 must be present; the entries `ks` lie in `aj` and in `g` (5 values each) and their
/// `j` index `vol`, `rho` and `vel` (2 values per particle); `i + 4 ≤ rho.len()`.
#[multiversion::multiversion(targets("x86_64+avx+avx2"))]
pub(super) unsafe fn derived4_2d<const GRAD_V: bool>(
    aj: &[u32],
    g: &[f64],
    ks: [std::ops::Range<usize>; 4],
    vol: &[f64],
    rho: &[f64],
    vel: &[f64],
    i: usize,
) -> [([[f64; 2]; 2], [[f64; 2]; 2], [f64; 2]); 4] {
    let m = ks.iter().map(|k| k.len()).min().unwrap();
    debug_assert!(ks.iter().all(|k| k.end <= aj.len() && 5 * k.end <= g.len()));
    let rhoi = _mm256_loadu_pd(rho.as_ptr().add(i));
    let (vp, rp, up) = (vol.as_ptr(), rho.as_ptr(), vel.as_ptr());
    let own = [i, i + 1, i + 2, i + 3];
    let vi = [gather4(up, own, 0, 2), gather4(up, own, 1, 2)];
    let g0 = ks.clone().map(|k| g.as_ptr().add(5 * k.start));
    let j0 = ks.map(|k| aj.as_ptr().add(k.start));
    let zero = _mm256_set1_pd(0.0);
    let mut acc = Der::<__m256d, _>::zero();
    for k in 0..m {
        let e = g0.map(|p| p.add(5 * k));
        let [dx, dy, _, _] = transpose(e.map(|p| _mm256_loadu_pd(p)));
        let f = _mm256_setr_pd(*e[0].add(4), *e[1].add(4), *e[2].add(4), *e[3].add(4));
        let j = j0.map(|p| *p.add(k) as usize);
        let du = if GRAD_V {
            [
                _mm256_sub_pd(gather4(up, j, 0, 2), vi[0]),
                _mm256_sub_pd(gather4(up, j, 1, 2), vi[1]),
            ]
        } else {
            [zero; 2]
        };
        let t = _mm256_sub_pd(gather4(rp, j, 0, 1), rhoi);
        let volj = gather4(vp, j, 0, 1);
        derived_pair::<_, 2, true, GRAD_V>([dx, dy], (f, volj, t), du, &mut acc, ());
    }
    let Der { mm, gv, gr } = acc;
    let (mm, gv, gr) = (
        mm.map(|c| c.map(|v| out(v))),
        gv.map(|c| c.map(|v| out(v))),
        gr.map(|v| out(v)),
    );
    let at = |x: &[[[f64; 4]; 2]; 2], q: usize| [0, 1].map(|c| [x[c][0][q], x[c][1][q]]);
    [0, 1, 2, 3].map(|q| (at(&mm, q), at(&gv, q), [gr[0][q], gr[1][q]]))
}

/// Value `c` of the `n` per particle of the particles `j`, in lanes.
#[inline(always)]
pub(super) unsafe fn gather4(p: *const f64, j: [usize; 4], c: usize, n: usize) -> __m256d {
    _mm256_setr_pd(
        *p.add(n * j[0] + c),
        *p.add(n * j[1] + c),
        *p.add(n * j[2] + c),
        *p.add(n * j[3] + c),
    )
}

/// Where [`rows4_2d`] gets the geometry of entry `k` of its four rows.
pub(super) trait Geo2 {
    /// The four rows' neighbours `j` at entry `k` and their `[x_ij, y_ij, r, W, F]` in lanes.
    ///
    /// # Safety
    /// AVX2 must be present; `k` below the shortest row's length.
    unsafe fn at(&self, k: usize) -> ([usize; 4], [__m256d; 5]);
}

impl Geo2 for StoredRows<5> {
    #[inline(always)]
    unsafe fn at(&self, k: usize) -> ([usize; 4], [__m256d; 5]) {
        let mut rows = [_mm256_setzero_pd(); 4];
        let (mut fs, mut j) = ([0.0; 4], [0usize; 4]);
        for q in 0..4 {
            let e = self.g0[q].add(5 * k);
            rows[q] = _mm256_loadu_pd(e);
            fs[q] = *e.add(4);
            j[q] = *self.j0[q].add(k) as usize;
        }
        let [dx, dy, r, w] = transpose(rows);
        (j, [dx, dy, r, w, _mm256_loadu_pd(fs.as_ptr())])
    }
}

/// Four rows of an indexed 2D active list, their geometry recomputed entry by entry with the
/// geometry pass's operations (`x_ij = (x_i − x_j) − t`, `r² = x² + y²`, `r = √r²`; W and F
/// as stored, or the quintic's recomputed), so the same bits as the stored rows.
pub(super) struct IndexedRows2<'a> {
    ix: &'a Indexed3<'a>,
    k0: [usize; 4],
    xi: [__m128d; 4],
}

impl<'a> IndexedRows2<'a> {
    /// Rows `i..i + 4` of `ix` (two position values per particle), with the shortest row's
    /// length.
    ///
    /// # Safety
    /// AVX2 must be present; `i + 4` at most the number of particles.
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn new(ix: &'a Indexed3<'a>, i: usize) -> (Self, usize) {
        let (k0, m) = ix.rows(i, 2);
        let xi = [0, 1, 2, 3].map(|q| _mm_loadu_pd(ix.pos.as_ptr().add(2 * (i + q))));
        (IndexedRows2 { ix, k0, xi }, m)
    }
}

impl Geo2 for IndexedRows2<'_> {
    #[inline(always)]
    unsafe fn at(&self, k: usize) -> ([usize; 4], [__m256d; 5]) {
        let ix = self.ix;
        let mut d = [_mm_setzero_pd(); 4];
        let mut j = [0; 4];
        for q in 0..4 {
            j[q] = *ix.aj.get_unchecked(self.k0[q] + k) as usize;
            let s = *ix.ashift.get_unchecked(self.k0[q] + k) as usize;
            let p = _mm_loadu_pd(ix.pos.as_ptr().add(2 * j[q]));
            let t = _mm_loadu_pd(ix.table.get_unchecked(s).as_ptr());
            d[q] = _mm_sub_pd(_mm_sub_pd(self.xi[q], p), t);
        }
        // As `neighbours::lanes::block2`: r² = x² + y² by horizontal adds.
        let r01 = _mm_hadd_pd(_mm_mul_pd(d[0], d[0]), _mm_mul_pd(d[1], d[1]));
        let r23 = _mm_hadd_pd(_mm_mul_pd(d[2], d[2]), _mm_mul_pd(d[3], d[3]));
        let r = _mm256_sqrt_pd(_mm256_set_m128d(r23, r01));
        // [x0 y0 x2 y2] and [x1 y1 x3 y3] unpacked into the x and y lanes.
        let t0 = _mm256_set_m128d(d[2], d[0]);
        let t1 = _mm256_set_m128d(d[3], d[1]);
        let (dx, dy) = (_mm256_unpacklo_pd(t0, t1), _mm256_unpackhi_pd(t0, t1));
        if let Some(kq) = &ix.kq {
            let (w, f) = quintic(kq, r);
            return (j, [dx, dy, r, w, f]);
        }
        let mut wf = [_mm_setzero_pd(); 4];
        for q in 0..4 {
            wf[q] = _mm_loadu_pd(ix.wf.as_ptr().add(2 * (self.k0[q] + k)));
        }
        let t0 = _mm256_set_m128d(wf[2], wf[0]);
        let t1 = _mm256_set_m128d(wf[3], wf[1]);
        let (w, f) = (_mm256_unpacklo_pd(t0, t1), _mm256_unpackhi_pd(t0, t1));
        (j, [dx, dy, r, w, f])
    }
}

/// The neighbours' `[v_x, v_y, ρ, m, V, p/ρ²]` in lanes (`pd`: the particles' [`PairData`],
/// `per` values each).
#[inline(always)]
unsafe fn data2d(j: [usize; 4], pd: *const f64, per: usize) -> [__m256d; 6] {
    // `V, p/ρ², pad` and, masked out, the next particle's first value.
    let mask3 = _mm256_setr_epi64x(-1, -1, -1, 0);
    let (mut a, mut b) = ([_mm256_setzero_pd(); 4], [_mm256_setzero_pd(); 4]);
    for q in 0..4 {
        a[q] = _mm256_loadu_pd(pd.add(per * j[q]));
        b[q] = _mm256_maskload_pd(pd.add(per * j[q] + 4), mask3);
    }
    let [vjx, vjy, rhoj, mj] = transpose(a);
    let [vj, pj_r2, _, _] = transpose(b);
    [vjx, vjy, rhoj, mj, vj, pj_r2]
}

/// The 2D force loop of the default and plain term sets (and with `NU_T` the eddy set) in
/// the same lanes, over the first `m` entries of four rows of a 2D active list (`geo`'s, stored
/// or indexed): [`rows4`]'s operations with the z components left out, so the 2D scalar
/// loop's bits (glam's 2D dot is `a₀b₀ + a₁b₁`).
///
/// # Safety
/// AVX2 must be present; `geo` must be rows `i..i + 4` of the particles' active list,
/// `i + 4 ≤ n`, `grad` 2 values per particle (unless `PLAIN`), `nu_t` one (if `NU_T`).
// Compiled for AVX-512's register file too where the CPU has it, as rows4.
#[multiversion::multiversion(targets("x86_64+avx+avx2+avx512f+avx512vl", "x86_64+avx+avx2"))]
pub(super) unsafe fn rows4_2d<
    const PLAIN: bool,
    const NU_T: bool,
    const VISC: bool,
    const CONT: bool,
    G: Geo2,
>(
    geo: &G,
    m: usize,
    parts: &[PairData<glam::DVec2>],
    grad: &[f64],
    nu_t: &[f64],
    c: &Coeffs,
    i: usize,
) -> [Sums<tsph_sdk::D2>; 4] {
    assert!(i + 4 <= parts.len() && (PLAIN || 2 * parts.len() <= grad.len()));
    // f64 values per particle (56 bytes: v, ρ, m | V, p/ρ², pad).
    let per = std::mem::size_of::<PairData<glam::DVec2>>() / 8;
    let pd = parts.as_ptr() as *const f64;
    let own = |q: usize| &parts[i + q];
    let lanes = |f: &dyn Fn(&PairData<glam::DVec2>) -> f64| {
        _mm256_setr_pd(f(own(0)), f(own(1)), f(own(2)), f(own(3)))
    };
    let v = [lanes(&|p| p.v.x), lanes(&|p| p.v.y)];
    let gl = |q: usize, d: usize| if PLAIN { 0.0 } else { grad[2 * (i + q) + d] };
    let gi = [0, 1].map(|d| _mm256_setr_pd(gl(0, d), gl(1, d), gl(2, d), gl(3, d)));
    let o = Own::new::<NU_T>((v, lanes(&|p| p.rho), lanes(&|p| p.p_r2), gi), c, nu_t, i);
    let zero = _mm256_set1_pd(0.0);
    let mut s = Acc::zero();
    for k in 0..m {
        let (j, [dx, dy, r, w, f]) = geo.at(k);
        let [vjx, vjy, rho, m, vol, p_r2] = data2d(j, pd, per);
        let gj = if PLAIN {
            [zero; 2]
        } else {
            let mut gj = [_mm_setzero_pd(); 4];
            for q in 0..4 {
                gj[q] = _mm_loadu_pd(grad.as_ptr().add(2 * j[q]));
            }
            let t0 = _mm256_set_m128d(gj[2], gj[0]);
            let t1 = _mm256_set_m128d(gj[3], gj[1]);
            [_mm256_unpacklo_pd(t0, t1), _mm256_unpackhi_pd(t0, t1)]
        };
        let p = Pair {
            dx: [dx, dy],
            r,
            w,
            f,
            v: [vjx, vjy],
            rho,
            m,
            vol,
            p_r2,
        };
        let nut_j = if NU_T {
            gather4(nu_t.as_ptr(), j, 0, 1)
        } else {
            zero
        };
        pair_terms::<_, 2, PLAIN, NU_T, VISC, CONT>(&o, &p, gj, nut_j, &mut s, ());
    }
    let ([ax, ay], [shx, shy], dr) = (s.a, s.sh, s.dr);
    let (ax, ay, shx, shy, dr) = (out(ax), out(ay), out(shx), out(shy), out(dr));
    let v = |x: [f64; 4], y: [f64; 4], q: usize| glam::DVec2::new(x[q], y[q]);
    [0, 1, 2, 3].map(|q| (v(ax, ay, q), v(shx, shy, q), dr[q]))
}

#[cfg(test)]
mod tests {
    use crate::kernel::{Kernel, KernelKind};
    use core::arch::x86_64::*;

    /// [`super::quintic`] in four lanes gives `Kernel::eval`'s bits at every r of the support (the indices
    /// list's force loop relies on it), in 2D's and 3D's normalisation.
    #[test]
    fn quintic_has_the_kernels_bits() {
        if !super::available() {
            return;
        }
        for (dim, h) in [(3, 0.196), (2, 0.0251)] {
            let k = Kernel::new(KernelKind::Quintic, dim, h);
            let kq = k.quintic_consts().unwrap();
            let n = 4000;
            for b in 0..n / 4 {
                let r: [f64; 4] =
                    std::array::from_fn(|q| k.support * (4 * b + q + 1) as f64 / n as f64);
                // Safety: AVX2 detected (`available`).
                let (w, f) = unsafe {
                    #[target_feature(enable = "avx2")]
                    unsafe fn at(kq: &[f64; 3], r: &[f64; 4]) -> ([f64; 4], [f64; 4]) {
                        let (w, f) =
                            crate::physics::lanes::quintic(kq, _mm256_loadu_pd(r.as_ptr()));
                        (crate::physics::lanes::out(w), crate::physics::lanes::out(f))
                    }
                    at(&kq, &r)
                };
                for q in 0..4 {
                    let (we, fe) = k.eval(r[q]);
                    assert_eq!(
                        (w[q].to_bits(), f[q].to_bits()),
                        (we.to_bits(), fe.to_bits()),
                        "r = {}",
                        r[q]
                    );
                }
            }
        }
    }
}
