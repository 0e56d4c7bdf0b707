//! The 3D force loop in AVX-512's eight f64 lanes: lane `q` walks row `i + q` of the active
//! list (stored or indexed), entry `k` of every row at once, as [`super::lanes::rows4`] does
//! in four. Unlike `rows4` it runs to the end of the longest row: a lane whose row has ended
//! re-reads its last entry and adds nothing (`Lane::add_in` under a mask), so no scalar tail
//! is left (with four lanes the tail held about 8 % of the force loop's samples, `perf`, and
//! with eight the shortest row would stop the lanes earlier still).
//!
//! Same bits as the scalar loop: the entry's terms are [`super::lanes::pair_terms`], the same
//! function `rows4` runs in four lanes, each lane doing the scalar operations on its own row
//! in the row's order. The geometry is loaded and transposed four rows at a time, as in
//! `rows4`, and the two halves joined into eight-lane registers; each neighbour's `PairData`
//! line is loaded whole and the eight transposed at once ([`transpose8`]).
//!
//! Measured in turns against four lanes (`docs/results/bench/lanes8`): the force loop 0.96×
//! (3D default) and 0.91× (plain). The loop issues about 40 instructions per pair (index
//! arithmetic, loads, transposes, spills, the terms), and eight lanes halve only the terms';
//! AVX-512 gathers instead of the loads and transposes made it 1.6× slower on this host.
//!
//! The rows are walked in blocks of [`STAGE`] entries: first the block's geometry into a buffer
//! in L1, then its terms. Computed entry by entry beside the terms, the turn waited on its
//! √ → kernel → division chain (an indexed list recomputes them); the block's chains are
//! independent and overlap, and a stored list's loads are all in flight at once. Against
//! 194c499 in turns (`docs/results/bench/turns-194c499`, eight rounds, with the geometry
//! pass's `row8` of the same session) the force loop took 1.79 against 1.89 s (3D default,
//! an indexed list) and 1.13 against 1.71 s (3D eddy viscosity, a stored list) by the
//! medians. In development runs blocks of 16 and 64 did less than 32, and computing entry
//! k + 1's geometry before entry k's terms instead made the loop slower (more spills). The
//! same blocks in the four-lane loops did not pay (development runs in turns, the force loop's
//! time over the geometry pass's): `rows4` level in the 3D default case and slower with a
//! stored list (3D eddy viscosity 0.59 → 0.68), the 2D loop slower (0.69 → 0.87).

use super::lanes::{
    derived_pair, gather4, pair_terms, quintic, transpose, Acc, Der, Indexed3, Own, Pair,
    StoredRows,
};
use super::{Coeffs, PairData, Sums};
use crate::neighbours::Stored;
use core::arch::x86_64::*;
use glam::DVec3;
use tsph_sdk::D3;

/// Whether this process runs [`rows8`] (and the list build its eight-candidate test,
/// `neighbours::lanes::search8`): AVX-512F and VL on the CPU, the four-lane loops on
/// ([`super::lanes::available`]), and `TSPH_SIMD` not `avx2` (which keeps the four lanes, to
/// time or check them on a machine with AVX-512).
pub(super) fn available() -> bool {
    use std::sync::OnceLock;
    static ON: OnceLock<bool> = OnceLock::new();
    *ON.get_or_init(|| {
        super::lanes::available()
            && std::env::var("TSPH_SIMD").map_or(true, |v| v != "avx2")
            && std::arch::is_x86_feature_detected!("avx512f")
            && std::arch::is_x86_feature_detected!("avx512vl")
    })
}

/// `lo` in lanes 0–3 and `hi` in 4–7.
#[inline(always)]
unsafe fn join(lo: __m256d, hi: __m256d) -> __m512d {
    _mm512_insertf64x4::<1>(_mm512_castpd256_pd512(lo), hi)
}

/// Four-row columns of both halves joined: `N` columns of eight lanes.
#[inline(always)]
unsafe fn join_all<const N: usize>(lo: [__m256d; N], hi: [__m256d; N]) -> [__m512d; N] {
    let mut c = [_mm512_setzero_pd(); N];
    for n in 0..N {
        c[n] = join(lo[n], hi[n]);
    }
    c
}

/// Where [`rows8`] gets the geometry of entry `k` of its eight rows: each row's entry
/// `min(k, len − 1)`, so that a row that has ended repeats its last entry.
pub(super) trait Geo8 {
    /// The rows' neighbours `j` and their `[x_ij (3), r, W, F]` in lanes.
    ///
    /// # Safety
    /// AVX-512F must be present.
    unsafe fn at(&self, k: usize) -> Geo8Entry;
}

/// One entry of eight rows as [`Geo8::at`] gives it.
type Geo8Entry = ([usize; 8], [__m512d; 6]);

/// The longest of eight rows and each row's length, as [`rows8`] reads them.
pub(super) type Lens = (usize, [i64; 8]);

/// The eight rows' first entries, last entries (`len − 1`) and [`Lens`], every row checked
/// nonempty (`None` if one is empty) and in bounds (`fits` its end).
fn bounds(
    row: impl Fn(usize) -> std::ops::Range<usize>,
    fits: impl Fn(usize) -> bool,
) -> Option<([usize; 8], [usize; 8], Lens)> {
    let rows: [_; 8] = std::array::from_fn(&row);
    if rows.iter().any(|r| r.is_empty()) {
        return None;
    }
    assert!(rows.iter().all(|r| fits(r.end)));
    let m = rows.iter().map(|r| r.len()).max().unwrap();
    let lens = rows.clone().map(|r| r.len() as i64);
    Some((
        rows.clone().map(|r| r.start),
        rows.map(|r| r.len() - 1),
        (m, lens),
    ))
}

/// Eight rows of a stored 3D active list (`x_ij, r, W, F` per entry).
pub(super) struct StoredRows8 {
    g0: [*const f64; 8],
    j0: [*const u32; 8],
    last: [usize; 8],
}

impl StoredRows8 {
    /// Rows `i..i + 8` of `st`, with their [`Lens`] (`None`: a row is empty).
    pub(super) fn new(st: &Stored<'_>, i: usize) -> Option<(Self, Lens)> {
        let row = |q: usize| st.astart[i + q] as usize..st.aend[i + q] as usize;
        let fits = |e: usize| e <= st.aj.len() && 6 * e <= st.geom.len();
        let (k0, last, m) = bounds(row, fits)?;
        let g0 = k0.map(|k| st.geom[6 * k..].as_ptr());
        let j0 = k0.map(|k| st.aj[k..].as_ptr());
        Some((StoredRows8 { g0, j0, last }, m))
    }
}

impl Geo8 for StoredRows8 {
    #[inline(always)]
    unsafe fn at(&self, k: usize) -> ([usize; 8], [__m512d; 6]) {
        let mut j = [0; 8];
        let mut g = [[_mm256_setzero_pd(); 6]; 2];
        for h in 0..2 {
            let q0 = 4 * h;
            // As `StoredRows::<6>::at`, from each row's entry `min(k, last)`.
            let half = StoredRows::<6>::from_parts(
                [0, 1, 2, 3].map(|q| self.g0[q0 + q].add(6 * k.min(self.last[q0 + q]))),
                [0, 1, 2, 3].map(|q| self.j0[q0 + q].add(k.min(self.last[q0 + q]))),
            );
            let (jh, gh) = super::lanes::Geo4::at(&half, 0);
            j[q0..q0 + 4].copy_from_slice(&jh);
            g[h] = gh;
        }
        (j, join_all(g[0], g[1]))
    }
}

/// Eight rows of an indexed 3D active list, their geometry recomputed as
/// [`super::lanes::IndexedRows`] does (`x_ij = (x_i − x_j) − t`, `r² = (x² + y²) + z²`,
/// `r = √r²`; W and F stored, or the quintic's recomputed), so the same bits.
pub(super) struct IndexedRows8<'a> {
    ix: &'a Indexed3<'a>,
    k0: [usize; 8],
    last: [usize; 8],
    xi: [__m256d; 8],
}

impl<'a> IndexedRows8<'a> {
    /// Rows `i..i + 8` of `ix`, with their [`Lens`] (`None`: a row is empty).
    ///
    /// # Safety
    /// AVX2 must be present; `i + 8` at most the number of particles.
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn new(ix: &'a Indexed3<'a>, i: usize) -> Option<(Self, Lens)> {
        let row = |q: usize| ix.astart[i + q] as usize..ix.aend[i + q] as usize;
        let wf = |e: usize| ix.kq.is_some() || 2 * e <= ix.wf.len();
        let fits = |e: usize| e <= ix.aj.len() && e <= ix.ashift.len() && wf(e);
        let (k0, last, m) = bounds(row, fits)?;
        assert!(3 * (i + 8) <= ix.pos.len());
        let mask3 = _mm256_setr_epi64x(-1, -1, -1, 0);
        let mut xi = [_mm256_setzero_pd(); 8];
        for (q, x) in xi.iter_mut().enumerate() {
            *x = _mm256_maskload_pd(ix.pos.as_ptr().add(3 * (i + q)), mask3);
        }
        Some((IndexedRows8 { ix, k0, last, xi }, m))
    }
}

impl Geo8 for IndexedRows8<'_> {
    #[inline(always)]
    unsafe fn at(&self, k: usize) -> ([usize; 8], [__m512d; 6]) {
        let ix = self.ix;
        let mut e = [0; 8];
        for q in 0..8 {
            e[q] = self.k0[q] + k.min(self.last[q]);
        }
        let (ea, eb) = ([e[0], e[1], e[2], e[3]], [e[4], e[5], e[6], e[7]]);
        // `IndexedRows`' x_ij and r², four rows at a time.
        let (ja, da, r2a) = ix.diffs(&self.xi[..4], ea);
        let (jb, db, r2b) = ix.diffs(&self.xi[4..], eb);
        let r = _mm512_sqrt_pd(join(r2a, r2b));
        let [dx, dy, dz, _] = join_all(transpose(da), transpose(db));
        let (w, f) = match &ix.kq {
            Some(kq) => quintic(kq, r),
            None => {
                let ((wa, fa), (wb, fb)) = (ix.wf4(ea), ix.wf4(eb));
                (join(wa, wb), join(fa, fb))
            }
        };
        let mut j = [0; 8];
        j[..4].copy_from_slice(&ja);
        j[4..].copy_from_slice(&jb);
        (j, [dx, dy, dz, r, w, f])
    }
}

/// Entries per block of [`rows8`]'s geometry buffer (32 entries of eight rows: 12 KiB of
/// geometry and 2 KiB of indices, in L1).
const STAGE: usize = 32;

/// Writes `geo`'s entries `k0..` of a block (at most [`STAGE`], none past `m`) into `buf`;
/// returns how many. The block's geometry comes first, its terms after (see [`rows8`]).
#[inline(always)]
unsafe fn stage<G: Geo8>(
    geo: &G,
    buf: &mut [std::mem::MaybeUninit<Geo8Entry>; STAGE],
    k0: usize,
    m: usize,
) -> usize {
    let n = (m - k0).min(STAGE);
    for (t, b) in buf[..n].iter_mut().enumerate() {
        b.write(geo.at(k0 + t));
    }
    n
}

/// Transposes eight rows of eight values into the eight columns (unpacks, then 128-bit
/// blocks from pairs of registers, twice).
#[inline(always)]
unsafe fn transpose8(r: [__m512d; 8]) -> [__m512d; 8] {
    let mut t = r;
    for p in 0..4 {
        // Rows 2p, 2p + 1: their even columns, then their odd ones, in 128-bit blocks.
        t[2 * p] = _mm512_unpacklo_pd(r[2 * p], r[2 * p + 1]);
        t[2 * p + 1] = _mm512_unpackhi_pd(r[2 * p], r[2 * p + 1]);
    }
    let mut c = r;
    for odd in 0..2 {
        let (t0, t2, t4, t6) = (t[odd], t[2 + odd], t[4 + odd], t[6 + odd]);
        // Blocks 0, 1 (columns 0, 2 or 1, 3) and 2, 3 (columns 4, 6 or 5, 7) of four row pairs.
        let (a, b) = (
            _mm512_shuffle_f64x2::<0x44>(t0, t2),
            _mm512_shuffle_f64x2::<0x44>(t4, t6),
        );
        let (e, f) = (
            _mm512_shuffle_f64x2::<0xee>(t0, t2),
            _mm512_shuffle_f64x2::<0xee>(t4, t6),
        );
        c[odd] = _mm512_shuffle_f64x2::<0x88>(a, b);
        c[2 + odd] = _mm512_shuffle_f64x2::<0xdd>(a, b);
        c[4 + odd] = _mm512_shuffle_f64x2::<0x88>(e, f);
        c[6 + odd] = _mm512_shuffle_f64x2::<0xdd>(e, f);
    }
    c
}

/// The neighbours' `[v (3), ρ, m, V, p/ρ²]` (one 64-byte `PairData` line each, loaded whole
/// and transposed) and, unless `PLAIN`, their ∇ρ (`grad`, 3 values per particle), in lanes.
#[inline(always)]
unsafe fn neighbour_data<const PLAIN: bool>(
    j: [usize; 8],
    pd: *const f64,
    grad: *const f64,
) -> ([__m512d; 7], [__m512d; 3]) {
    let mut rows = [_mm512_setzero_pd(); 8];
    for q in 0..8 {
        rows[q] = _mm512_loadu_pd(pd.add(8 * j[q]));
    }
    let [vx, vy, vz, rho, m, vol, p_r2, _] = transpose8(rows);
    let g = if PLAIN {
        [_mm512_setzero_pd(); 3]
    } else {
        three8(grad, j)
    };
    ([vx, vy, vz, rho, m, vol, p_r2], g)
}

/// The sums of rows `i..i + 8` over all their entries (`geo`'s), `m` the longest row's
/// length; the term sets as [`super::lanes::rows4`]'s (`PLAIN`, `NU_T`, `VISC`, `CONT`).
///
/// # Safety
/// AVX-512F and AVX2 must be present; `geo` must be rows `i..i + 8` of the particles
/// `parts`' active list, `i + 8 ≤ n`, `lens` the rows' lengths; `grad` holds 3 values per
/// particle (unless `PLAIN`), `nu_t` one (if `NU_T`).
#[target_feature(enable = "avx512f,avx2,avx")]
#[allow(clippy::too_many_arguments)]
pub(super) unsafe fn rows8<
    const PLAIN: bool,
    const NU_T: bool,
    const VISC: bool,
    const CONT: bool,
    G: Geo8,
>(
    geo: &G,
    (m, lens): Lens,
    parts: &[PairData<DVec3>],
    grad: &[f64],
    nu_t: &[f64],
    c: &Coeffs,
    i: usize,
) -> [Sums<D3>; 8] {
    assert!(i + 8 <= parts.len() && (PLAIN || 3 * parts.len() <= grad.len()));
    assert!(!NU_T || parts.len() <= nu_t.len());
    let pd = parts.as_ptr() as *const f64;
    let own: [&PairData<DVec3>; 8] = std::array::from_fn(|q| &parts[i + q]);
    let mut cols = [[0.0; 8]; 8];
    for q in 0..8 {
        let p = own[q];
        let g = |d: usize| if PLAIN { 0.0 } else { grad[3 * (i + q) + d] };
        let vals = [p.v.x, p.v.y, p.v.z, p.rho, p.p_r2, g(0), g(1), g(2)];
        for (col, v) in cols.iter_mut().zip(vals) {
            col[q] = v;
        }
    }
    let l = cols.map(|c| _mm512_loadu_pd(c.as_ptr()));
    let own = ([l[0], l[1], l[2]], l[3], l[4], [l[5], l[6], l[7]]);
    let o = Own::<__m512d, 3>::new::<NU_T>(own, c, nu_t, i);
    let zero = _mm512_setzero_pd();
    let lens = _mm512_loadu_si512(lens.as_ptr() as *const _);
    let mut s = Acc::zero();
    // The rows' entries in blocks: first the block's geometry (for an indexed list the
    // √ → kernel → division chains, independent from entry to entry, so they overlap), into
    // a buffer in L1; then its terms, which no longer wait on those chains (computed in the
    // same turn as the terms, perf put a fifth of the loop's samples just after the √ and
    // the division).
    // Uninitialised: zeroing 14 KiB per eight rows was a memset of 0.8 % of a 3D run's samples.
    let mut buf = [const { std::mem::MaybeUninit::<Geo8Entry>::uninit() }; STAGE];
    let mut k0 = 0;
    while k0 < m {
        let n = stage(geo, &mut buf, k0, m);
        for t in 0..n {
            let k = k0 + t;
            // The lanes whose rows have an entry k.
            let on = _mm512_cmpgt_epi64_mask(lens, _mm512_set1_epi64(k as i64));
            // Safety: entries 0..n were written above.
            let (j, [dx, dy, dz, r, w, f]) = buf[t].assume_init_read();
            let ([vx, vy, vz, rho, mj, vol, p_r2], gj) =
                neighbour_data::<PLAIN>(j, pd, grad.as_ptr());
            let p = Pair {
                dx: [dx, dy, dz],
                r,
                w,
                f,
                v: [vx, vy, vz],
                rho,
                m: mj,
                vol,
                p_r2,
            };
            let nut_j = if NU_T {
                gather8(nu_t.as_ptr(), j)
            } else {
                zero
            };
            let gj = if PLAIN { [zero; 3] } else { gj };
            pair_terms::<_, 3, PLAIN, NU_T, VISC, CONT>(&o, &p, gj, nut_j, &mut s, on);
        }
        k0 += n;
    }
    // Loops, not closures: a closure has no target features, so the stores would not inline.
    let (mut a, mut sh, mut dr) = ([[0.0; 8]; 3], [[0.0; 8]; 3], [0.0; 8]);
    for c in 0..3 {
        _mm512_storeu_pd(a[c].as_mut_ptr(), s.a[c]);
        _mm512_storeu_pd(sh[c].as_mut_ptr(), s.sh[c]);
    }
    _mm512_storeu_pd(dr.as_mut_ptr(), s.dr);
    let v = |x: [[f64; 8]; 3], q: usize| DVec3::new(x[0][q], x[1][q], x[2][q]);
    std::array::from_fn(|q| (v(a, q), v(sh, q), dr[q]))
}

/// The particles `j`'s three values per particle of `up` (∇ρ, u), one column per component.
#[inline(always)]
unsafe fn three8(up: *const f64, j: [usize; 8]) -> [__m512d; 3] {
    let mask3 = _mm256_setr_epi64x(-1, -1, -1, 0);
    let mut g = [[_mm256_setzero_pd(); 4]; 2];
    for h in 0..2 {
        let mut rg = [_mm256_setzero_pd(); 4];
        for q in 0..4 {
            rg[q] = _mm256_maskload_pd(up.add(3 * j[4 * h + q]), mask3);
        }
        g[h] = transpose(rg);
    }
    let [x, y, z, _] = join_all(g[0], g[1]);
    [x, y, z]
}

/// The plain velocity gradient's sums `Σ (u_j − u_i) ⊗ x_ij F V_j` of rows `i..i + 8` over
/// all their entries (`geo`'s, `m` the longest row's length): the diagnostics' ∇u (enstrophy,
/// model dissipation), each lane the scalar row's operations in its order
/// (`physics::derived_row_with`, [`derived_pair`]), so the same bits. `[c][a][q]` is column
/// `c`, row `a` of row `q`'s sum. The rows are walked in blocks of [`STAGE`] entries, as
/// [`rows8`]'s, and to the longest row under a mask: no scalar rest.
///
/// The fused geometry pass's derived sums (M, ∇ρ) stay in [`super::lanes::derived4`]'s four
/// lanes: this loop over groups of eight rows of its geometry made the pass slower (a
/// development run, `perf` of the 3D default case: 11.9 % of samples in the derived rows
/// against 10.0 %).
///
/// # Safety
/// AVX-512F and AVX2 must be present; `geo` must be rows `i..i + 8` of a list over the
/// particles of `vol` and `vel` (3 values per particle), `lens` the rows' lengths.
#[target_feature(enable = "avx512f,avx2,avx")]
pub(super) unsafe fn grad_v8<G: Geo8>(
    geo: &G,
    (m, lens): Lens,
    vol: &[f64],
    vel: &[f64],
    i: usize,
) -> [[[f64; 8]; 3]; 3] {
    assert!(i + 8 <= vol.len() && 3 * vol.len() <= vel.len());
    let (vp, up) = (vol.as_ptr(), vel.as_ptr());
    let zero = _mm512_setzero_pd();
    let vi = three8(up, std::array::from_fn(|q| i + q));
    let lens = _mm512_loadu_si512(lens.as_ptr() as *const _);
    let mut acc = Der::<__m512d, 3>::zero();
    let mut buf = [const { std::mem::MaybeUninit::<Geo8Entry>::uninit() }; STAGE];
    let mut k0 = 0;
    while k0 < m {
        let n = stage(geo, &mut buf, k0, m);
        for t in 0..n {
            let on = _mm512_cmpgt_epi64_mask(lens, _mm512_set1_epi64((k0 + t) as i64));
            // Safety: entries 0..n were written above.
            let (j, [dx, dy, dz, _, _, f]) = buf[t].assume_init_read();
            let (volj, uj) = (gather8(vp, j), three8(up, j));
            let mut du = [zero; 3];
            for a in 0..3 {
                du[a] = _mm512_sub_pd(uj[a], vi[a]);
            }
            let d = [dx, dy, dz];
            derived_pair::<_, 3, false, true>(d, (f, volj, zero), du, &mut acc, on);
        }
        k0 += n;
    }
    let mut out = [[[0.0; 8]; 3]; 3];
    for c in 0..3 {
        for a in 0..3 {
            _mm512_storeu_pd(out[c][a].as_mut_ptr(), acc.gv[c][a]);
        }
    }
    out
}

/// One value per particle of the particles `j`, in lanes.
#[inline(always)]
unsafe fn gather8(p: *const f64, j: [usize; 8]) -> __m512d {
    let (a, b) = ([j[0], j[1], j[2], j[3]], [j[4], j[5], j[6], j[7]]);
    join(gather4(p, a, 0, 1), gather4(p, b, 0, 1))
}
