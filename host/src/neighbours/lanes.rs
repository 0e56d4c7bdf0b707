//! The geometry pass's first half in AVX2: four listed pairs at once, each pair's
//! `x_ij = x_i − x_j − shift` in one register (`[x y z 0]` in 3D, `[x y]` in 2D), the four r²
//! from horizontal adds, one store of `[x y z r²]` (2D: `[x y r² r²]`) per pair at the row's
//! cursor (`geometry::row_block` does the same one scalar at a time, each store bounds-checked).
//!
//! Same bits: each pair's operations are the scalar ones, `(x_i − x_j) − t` component by
//! component and `r² = (x² + y²) + z²` (the horizontal add's `z² + 0` is `z²`; in 2D
//! `x² + y²`); pairs are independent, so nothing is summed across lanes.

use core::arch::x86_64::*;

/// What [`row`] reads: positions and image offsets as plain f64, the Verlet list.
pub(super) struct LaneSrc<'a> {
    /// `dim` values per particle.
    pub pos: &'a [f64],
    /// The image offsets padded to four values (the fourth 0).
    pub table: [[f64; 4]; 27],
    pub js: &'a [u32],
    pub shifts: &'a [u8],
    pub r2max: f64,
}

/// Whether this process runs [`row`] (see `physics::simd_lanes`: AVX2, `TSPH_SIMD` not `off`).
pub(super) fn available() -> bool {
    crate::physics::simd_lanes()
}

/// Writes `j`, the shift code and `[x_ij, r²]` of the listed pairs `k0..` of the particle at
/// `xi` (in 2D `xi[2]` unused) at the cursor `o` (moved past those within the support), four
/// at a time while four are left before `k1`; returns the first entry not done and the
/// cursor. Each entry is `[x y z r²]` of six values in 3D, `[x y r² r²]` of five in 2D (the
/// second r² lands in the W slot, which `geometry::row_kernel` overwrites).
///
/// # Safety
/// AVX2 must be present; `k1 ≤ js.len()`, every `j` a particle of `pos` (`DIM` values per
/// particle), every shift code below 27; `aj[o..]`, `ash[o..]` and `g[(DIM + 3) o..]` must
/// hold a slot for each pair of `k0..k1` (the cursor never passes the pairs seen).
#[target_feature(enable = "avx2")]
#[allow(clippy::too_many_arguments)]
pub(super) unsafe fn row<const DIM: usize>(
    src: &LaneSrc<'_>,
    xi: [f64; 3],
    k0: usize,
    k1: usize,
    aj: &mut [u32],
    ash: &mut [u8],
    g: &mut [f64],
    mut o: usize,
) -> (usize, usize) {
    debug_assert!(k1 <= src.js.len() && k1 <= src.shifts.len());
    let xi4 = _mm256_setr_pd(xi[0], xi[1], if DIM == 3 { xi[2] } else { 0.0 }, 0.0);
    let lim = _mm256_set1_pd(src.r2max);
    let (ajp, shp, gp) = (aj.as_mut_ptr(), ash.as_mut_ptr(), g.as_mut_ptr());
    let mut k = k0;
    // Two blocks per turn: their load-to-compare chains are independent, so the second's
    // loads issue while the first waits (only the cursor links them).
    while k + 8 <= k1 {
        let a = block::<DIM>(src, xi4, lim, k);
        let b = block::<DIM>(src, xi4, lim, k + 4);
        o = store::<DIM>(a, ajp, shp, gp, o);
        o = store::<DIM>(b, ajp, shp, gp, o);
        k += 8;
    }
    while k + 4 <= k1 {
        o = store::<DIM>(block::<DIM>(src, xi4, lim, k), ajp, shp, gp, o);
        k += 4;
    }
    (k, o)
}

/// [`block3`] or [`block2`].
#[inline(always)]
unsafe fn block<const DIM: usize>(
    src: &LaneSrc<'_>,
    xi4: __m256d,
    lim: __m256d,
    k: usize,
) -> Block {
    if DIM == 3 {
        block3(src, xi4, lim, k)
    } else {
        block2(src, _mm256_castpd256_pd128(xi4), lim, k)
    }
}

/// The four r² of four squared `[x² y² z² 0]`: `[x0²+y0², x1²+y1², z0², z1²]` and the same
/// for 2, 3 by horizontal adds, then `r² = (x² + y²) + z²`, the scalar order (`z² + 0` is z²).
#[inline(always)]
pub(crate) unsafe fn r2_of(sq: [__m256d; 4]) -> __m256d {
    let h01 = _mm256_hadd_pd(sq[0], sq[1]);
    let h23 = _mm256_hadd_pd(sq[2], sq[3]);
    _mm256_add_pd(
        _mm256_permute2f128_pd(h01, h23, 0x20),
        _mm256_permute2f128_pd(h01, h23, 0x31),
    )
}

/// Four listed pairs' `j`, shift codes, 32-byte rows and the mask of those within the support.
type Block = ([u32; 4], [u8; 4], [__m256d; 4], usize);

/// One 3D block of [`row`]: the listed pairs `k..k + 4`' `j`, shift codes, `[x y z r²]` rows and
/// the mask of those within the support.
#[inline(always)]
unsafe fn block3(src: &LaneSrc<'_>, xi4: __m256d, lim: __m256d, k: usize) -> Block {
    // Loops, not `map` closures: a closure has no target features of its own, so the
    // intrinsics in it would not inline wherever this function is not inlined itself.
    let (mut js, mut sc) = ([0u32; 4], [0u8; 4]);
    let (mut d, mut sq) = ([_mm256_setzero_pd(); 4], [_mm256_setzero_pd(); 4]);
    let pos = src.pos.as_ptr();
    let mask3 = _mm256_setr_epi64x(-1, -1, -1, 0);
    for q in 0..4 {
        js[q] = *src.js.get_unchecked(k + q);
        sc[q] = *src.shifts.get_unchecked(k + q);
        let p = _mm256_maskload_pd(pos.add(3 * js[q] as usize), mask3);
        let t = _mm256_loadu_pd(src.table.get_unchecked(sc[q] as usize).as_ptr());
        d[q] = _mm256_sub_pd(_mm256_sub_pd(xi4, p), t);
        sq[q] = _mm256_mul_pd(d[q], d[q]);
    }
    let r2 = r2_of(sq);
    let keep = _mm256_movemask_pd(_mm256_cmp_pd(r2, lim, _CMP_LT_OQ)) as usize;
    let rows = [
        _mm256_blend_pd(d[0], _mm256_permute4x64_pd(r2, 0x00), 0b1000),
        _mm256_blend_pd(d[1], _mm256_permute4x64_pd(r2, 0x55), 0b1000),
        _mm256_blend_pd(d[2], _mm256_permute4x64_pd(r2, 0xaa), 0b1000),
        _mm256_blend_pd(d[3], _mm256_permute4x64_pd(r2, 0xff), 0b1000),
    ];
    (js, sc, rows, keep)
}

/// Writes a [`block`] at the cursor `o` (`DIM + 3` values per entry) and
/// returns the cursor moved past its pairs within the support: as the scalar block, every
/// pair is written at the cursor and kept by moving it on.
#[inline(always)]
unsafe fn store<const DIM: usize>(
    (js, sc, rows, keep): Block,
    ajp: *mut u32,
    shp: *mut u8,
    gp: *mut f64,
    mut o: usize,
) -> usize {
    for q in 0..4 {
        _mm256_storeu_pd(gp.add((DIM + 3) * o), rows[q]);
        *ajp.add(o) = js[q];
        *shp.add(o) = sc[q];
        o += (keep >> q) & 1;
    }
    o
}

/// One 2D block of [`row`]: as [`block3`], the rows `[x y r² r²]`.
#[inline(always)]
unsafe fn block2(src: &LaneSrc<'_>, xi2: __m128d, lim: __m256d, k: usize) -> Block {
    let (mut js, mut sc) = ([0u32; 4], [0u8; 4]);
    let mut d = [_mm_setzero_pd(); 4];
    let pos = src.pos.as_ptr();
    for q in 0..4 {
        js[q] = *src.js.get_unchecked(k + q);
        sc[q] = *src.shifts.get_unchecked(k + q);
        let p = _mm_loadu_pd(pos.add(2 * js[q] as usize));
        let t = _mm_loadu_pd(src.table.get_unchecked(sc[q] as usize).as_ptr());
        d[q] = _mm_sub_pd(_mm_sub_pd(xi2, p), t);
    }
    // [x0² + y0², x1² + y1²] and the same for pairs 2, 3.
    let r01 = _mm_hadd_pd(_mm_mul_pd(d[0], d[0]), _mm_mul_pd(d[1], d[1]));
    let r23 = _mm_hadd_pd(_mm_mul_pd(d[2], d[2]), _mm_mul_pd(d[3], d[3]));
    let r2 = _mm256_set_m128d(r23, r01);
    let keep = _mm256_movemask_pd(_mm256_cmp_pd(r2, lim, _CMP_LT_OQ)) as usize;
    let r2s = [
        _mm_unpacklo_pd(r01, r01),
        _mm_unpackhi_pd(r01, r01),
        _mm_unpacklo_pd(r23, r23),
        _mm_unpackhi_pd(r23, r23),
    ];
    let mut rows = [_mm256_setzero_pd(); 4];
    for q in 0..4 {
        rows[q] = _mm256_set_m128d(r2s[q], d[q]);
    }
    (js, sc, rows, keep)
}

/// The Verlet list build's candidate test, four candidates at a time: appends to `js` and
/// `codes` the particles `j` of `lo..hi` (the part of one stencil run wholly below or wholly
/// above `i`) within `r2max` of the particle at `xi`, the run's image shift being `sh` (fourth
/// lanes 0) and its code `code`, while four are left; returns the first `j` not done.
/// `LOWER` (j < i) tests `((x_j + s) − x_i)²`, else `((x_i − s) − x_j)²`: `verlet`'s scalar
/// operations, so the same pairs.
///
/// # Safety
/// AVX2 must be present; `pos` holds three values per particle and `hi` at most its particles.
#[target_feature(enable = "avx2")]
#[allow(clippy::too_many_arguments)]
pub(super) unsafe fn search3<const LOWER: bool>(
    pos: &[f64],
    xi: __m256d,
    sh: __m256d,
    (lo, hi): (usize, usize),
    r2max: f64,
    code: u8,
    js: &mut Vec<u32>,
    codes: &mut Vec<u8>,
) -> usize {
    debug_assert!(3 * hi <= pos.len());
    let lim = _mm256_set1_pd(r2max);
    let mask3 = _mm256_setr_epi64x(-1, -1, -1, 0);
    let xs = _mm256_sub_pd(xi, sh);
    let mut j = lo;
    while j + 4 <= hi {
        js.reserve(4);
        codes.reserve(4);
        let mut sq = [_mm256_setzero_pd(); 4];
        for q in 0..4 {
            let p = _mm256_maskload_pd(pos.as_ptr().add(3 * (j + q)), mask3);
            let d = if LOWER {
                _mm256_sub_pd(_mm256_add_pd(p, sh), xi)
            } else {
                _mm256_sub_pd(xs, p)
            };
            sq[q] = _mm256_mul_pd(d, d);
        }
        let r2 = r2_of(sq);
        let keep = _mm256_movemask_pd(_mm256_cmp_pd(r2, lim, _CMP_LT_OQ)) as usize;
        // Every candidate written past the end, the length moved on only for those kept.
        let (n, jp, cp) = (js.len(), js.as_mut_ptr(), codes.as_mut_ptr());
        let mut o = n;
        for q in 0..4 {
            *jp.add(o) = (j + q) as u32;
            *cp.add(o) = code;
            o += (keep >> q) & 1;
        }
        js.set_len(o);
        codes.set_len(o);
        j += 4;
    }
    j
}

/// [`search3`] eight candidates at a time in AVX-512 (`crate::physics::simd_lanes8`): the
/// eight candidates' positions are 24 consecutive values, loaded as three registers and
/// deinterleaved into x, y and z by two-source permutes; the kept indices are compressed in a
/// register and stored whole (a compressing store to memory is slow on this kind of core), the
/// length moved on by their count; the run's last block is loaded under a mask, so the whole
/// run is done here (returns `hi`). The same operations per candidate as `search3`, so the
/// same pairs.
///
/// # Safety
/// AVX-512F/VL and AVX2 must be present; `pos` holds three values per particle and `hi` at
/// most its particles.
#[target_feature(enable = "avx512f,avx512vl,avx2")]
#[allow(clippy::too_many_arguments)]
pub(super) unsafe fn search8<const LOWER: bool>(
    pos: &[f64],
    xi: [f64; 3],
    sh: [f64; 3],
    (lo, hi): (usize, usize),
    r2max: f64,
    code: u8,
    js: &mut Vec<u32>,
    codes: &mut Vec<u8>,
) -> usize {
    debug_assert!(3 * hi <= pos.len());
    let lim = _mm512_set1_pd(r2max);
    // Loops, not `map` closures: a closure has no target features, so the intrinsics in it
    // would not inline.
    let (mut x, mut s, mut xs) = (
        [_mm512_setzero_pd(); 3],
        [_mm512_setzero_pd(); 3],
        [_mm512_setzero_pd(); 3],
    );
    for c in 0..3 {
        (x[c], s[c]) = (_mm512_set1_pd(xi[c]), _mm512_set1_pd(sh[c]));
        // As search3: x_i − s per component, once.
        xs[c] = _mm512_sub_pd(x[c], s[c]);
    }
    // Lanes of [a b] (0–15) then of [t c] for x, y, z: a = x0 y0 z0 x1 y1 z1 x2 y2,
    // b = z2 x3 y3 z3 x4 y4 z4 x5, c = y5 z5 x6 y6 z6 x7 y7 z7.
    let first = [
        _mm512_setr_epi64(0, 3, 6, 9, 12, 15, 0, 0),
        _mm512_setr_epi64(1, 4, 7, 10, 13, 0, 0, 0),
        _mm512_setr_epi64(2, 5, 8, 11, 14, 0, 0, 0),
    ];
    let second = [
        _mm512_setr_epi64(0, 1, 2, 3, 4, 5, 10, 13),
        _mm512_setr_epi64(0, 1, 2, 3, 4, 8, 11, 14),
        _mm512_setr_epi64(0, 1, 2, 3, 4, 9, 12, 15),
    ];
    let step = _mm256_set1_epi32(8);
    let mut jv = _mm256_add_epi32(
        _mm256_set1_epi32(lo as i32),
        _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7),
    );
    let mut j = lo;
    while j < hi {
        js.reserve(8);
        codes.reserve(8);
        // The last block's candidates past `hi` masked out: no load reaches past them, and
        // none is kept.
        let left = (hi - j).min(8);
        let vals = |from: usize| ((1u32 << (3 * left).saturating_sub(from).min(8)) - 1) as u8;
        // `wrapping_add`: near the end of `pos` the second and third addresses may lie past
        // it, where nothing is read.
        let p = pos.as_ptr().wrapping_add(3 * j);
        let a = _mm512_maskz_loadu_pd(vals(0), p);
        let b = _mm512_maskz_loadu_pd(vals(8), p.wrapping_add(8));
        let c = _mm512_maskz_loadu_pd(vals(16), p.wrapping_add(16));
        let mut r2 = _mm512_setzero_pd();
        for k in 0..3 {
            let t = _mm512_permutex2var_pd(a, first[k], b);
            let pk = _mm512_permutex2var_pd(t, second[k], c);
            let d = if LOWER {
                _mm512_sub_pd(_mm512_add_pd(pk, s[k]), x[k])
            } else {
                _mm512_sub_pd(xs[k], pk)
            };
            // (x² + y²) + z², glam's order.
            let sq = _mm512_mul_pd(d, d);
            r2 = if k == 0 { sq } else { _mm512_add_pd(r2, sq) };
        }
        let keep = _mm512_cmp_pd_mask::<_CMP_LT_OQ>(r2, lim) & ((1u32 << left) - 1) as u8;
        let n = js.len();
        _mm256_storeu_si256(
            js.as_mut_ptr().add(n) as *mut __m256i,
            _mm256_maskz_compress_epi32(keep, jv),
        );
        // Every kept pair's code is the run's.
        std::ptr::write_bytes(codes.as_mut_ptr().add(n), code, 8);
        let o = n + keep.count_ones() as usize;
        js.set_len(o);
        codes.set_len(o);
        jv = _mm256_add_epi32(jv, step);
        j += left;
    }
    hi
}
