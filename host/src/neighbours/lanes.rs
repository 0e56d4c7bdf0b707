//! The geometry pass's first half in AVX2: four listed pairs at once, each pair's
//! `x_ij = x_i − x_j − shift` in one register (`[x y z 0]` in 3D, `[x y]` in 2D), the four r²
//! from horizontal adds, one store of `[x y z r²]` (2D: `[x y r² r²]`) per pair at the row's
//! cursor (`geometry::row_block` does the same one scalar at a time, each store bounds-checked).
//!
//! Same bits: each pair's operations are the scalar ones, `(x_i − x_j) − t` component by
//! component and `r² = (x² + y²) + z²` (the horizontal add's `z² + 0` is `z²`; in 2D
//! `x² + y²`); pairs are independent, so nothing is summed across lanes.
//!
//! In 3D with the quintic spline and AVX-512 ([`row8`]) the pass also evaluates `r`, W and F
//! in eight lanes from the r² it has in registers, for every listed pair (the skin's too), and
//! writes each entry whole, the row's last pairs included; `geometry::row_kernel` has nothing
//! left there. Against the four-lane `row` and `row_kernel` (194c499, eight rounds in turns,
//! `docs/results/bench/turns-194c499`) the 3D default case's geometry pass took 1.97 s against
//! 2.15 by the medians.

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
    /// The quintic spline's constants where [`row8`] evaluates it in AVX-512 lanes (3D, the
    /// eight lanes on, the quintic kernel), else `None`.
    pub kq8: Option<[f64; 3]>,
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

/// [`row`] in 3D with the kernel, the whole row `k0..k1`: eight listed pairs per turn (two
/// turns at once), their r² joined into one AVX-512 register, `r = √r²` and the quintic's W and
/// F ([`crate::physics::quintic`]) for all eight, and each entry written whole,
/// `[x y z r W F]`, so that `geometry::row_kernel` and the scalar blocks have nothing left. The
/// row's last turn of eight may reach past its end: those lanes repeat its last pair and are
/// neither kept nor written. The skin's pairs get a kernel value too, in lanes that would
/// otherwise idle, and are dropped as in `row`: this replaces `row_kernel`'s shuffles of the
/// entries' r² in and out of lanes at stride 6. Returns `k1` and the cursor. Same bits: `r² < r2max` as `row`, `√` is exact at
/// any width, and the quintic's operations are `Kernel::eval`'s lane by lane.
///
/// # Safety
/// As [`row`] (with `DIM` = 3), and AVX-512F/VL present.
#[target_feature(enable = "avx512f,avx512vl,avx2")]
#[allow(clippy::too_many_arguments)]
pub(super) unsafe fn row8(
    src: &LaneSrc<'_>,
    kq: &[f64; 3],
    xi: [f64; 3],
    k0: usize,
    k1: usize,
    aj: &mut [u32],
    ash: &mut [u8],
    g: &mut [f64],
    mut o: usize,
) -> (usize, usize) {
    debug_assert!(k1 <= src.js.len() && k1 <= src.shifts.len());
    let xi4 = _mm256_setr_pd(xi[0], xi[1], xi[2], 0.0);
    let lim = _mm256_set1_pd(src.r2max);
    let out = (aj.as_mut_ptr(), ash.as_mut_ptr(), g.as_mut_ptr());
    let mut k = k0;
    // Sixteen pairs per turn, two √ → kernel → division chains in flight: with one, the
    // turn waits on its chain's latency (perf put a fifth of the samples behind the √ and
    // the division). Loops and arrays, not `map` closures: a closure has no target features.
    while k + 16 <= k1 {
        let p = [
            parts3(src, xi4, lim, k),
            parts3(src, xi4, lim, k + 4),
            parts3(src, xi4, lim, k + 8),
            parts3(src, xi4, lim, k + 12),
        ];
        let kl = [kernel8(kq, p[0].3, p[1].3), kernel8(kq, p[2].3, p[3].3)];
        for h in 0..2 {
            for s in 0..2 {
                let q = &p[2 * h + s];
                o = store_first((q.0, q.1, q.2, q.4), half(kl[h], s), out, o, 4);
            }
        }
        k += 16;
    }
    // The rest of the row (1–15 pairs) in turns of eight, the last turn's lanes past the row
    // reading its last pair again, kept by none and written to no slot (those may lie past
    // the chunk).
    while k < k1 {
        let left = (k1 - k).min(8);
        let (a, b) = (
            parts3_to(src, xi4, lim, k, k1 - 1),
            parts3_to(src, xi4, lim, k + 4, k1 - 1),
        );
        let kl = kernel8(kq, a.3, b.3);
        let lanes = |n: usize| (1usize << n) - 1;
        let n = left.min(4);
        o = store_first((a.0, a.1, a.2, a.4 & lanes(n)), half(kl, 0), out, o, n);
        if left > 4 {
            let n = left - 4;
            o = store_first((b.0, b.1, b.2, b.4 & lanes(n)), half(kl, 1), out, o, n);
        }
        k += left;
    }
    (k1, o)
}

/// `r = √r²`, W and F of eight pairs whose r² are `lo` (pairs 0–3) and `hi` (4–7).
#[inline(always)]
unsafe fn kernel8(kq: &[f64; 3], lo: __m256d, hi: __m256d) -> [__m512d; 3] {
    let r = _mm512_sqrt_pd(_mm512_insertf64x4::<1>(_mm512_castpd256_pd512(lo), hi));
    let (w, f) = crate::physics::quintic::<__m512d>(kq, r);
    [r, w, f]
}

/// Half `s` (0: lanes 0–3, 1: lanes 4–7) of each of `v`.
#[inline(always)]
unsafe fn half(v: [__m512d; 3], s: usize) -> [__m256d; 3] {
    let mut h = [_mm256_setzero_pd(); 3];
    for c in 0..3 {
        h[c] = if s == 0 {
            _mm512_castpd512_pd256(v[c])
        } else {
            _mm512_extractf64x4_pd::<1>(v[c])
        };
    }
    h
}

/// Writes the first `count` of four pairs' entries `[x y z r W F]` (`d`: `[x y z ·]`, `r`,
/// `w`, `f` in lanes) at the cursor `o`, a slot each, and returns the cursor moved past those
/// within the support (`keep`), as [`store`].
#[inline(always)]
unsafe fn store_first(
    (js, sc, d, keep): ([u32; 4], [u8; 4], [__m256d; 4], usize),
    [r, w, f]: [__m256d; 3],
    (ajp, shp, gp): (*mut u32, *mut u8, *mut f64),
    mut o: usize,
    count: usize,
) -> usize {
    let rows = last_lane(d, r);
    // [w0 f0 w2 f2] and [w1 f1 w3 f3].
    let (lo, hi) = (_mm256_unpacklo_pd(w, f), _mm256_unpackhi_pd(w, f));
    let wf = [
        _mm256_castpd256_pd128(lo),
        _mm256_castpd256_pd128(hi),
        _mm256_extractf128_pd::<1>(lo),
        _mm256_extractf128_pd::<1>(hi),
    ];
    for q in 0..count {
        _mm256_storeu_pd(gp.add(6 * o), rows[q]);
        _mm_storeu_pd(gp.add(6 * o + 4), wf[q]);
        *ajp.add(o) = js[q];
        *shp.add(o) = sc[q];
        o += (keep >> q) & 1;
    }
    o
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
    let (js, sc, d, r2, keep) = parts3(src, xi4, lim, k);
    (js, sc, last_lane(d, r2), keep)
}

/// Each `d[q]` with lane 3 replaced by lane `q` of `v`.
#[inline(always)]
unsafe fn last_lane(d: [__m256d; 4], v: __m256d) -> [__m256d; 4] {
    [
        _mm256_blend_pd(d[0], _mm256_permute4x64_pd(v, 0x00), 0b1000),
        _mm256_blend_pd(d[1], _mm256_permute4x64_pd(v, 0x55), 0b1000),
        _mm256_blend_pd(d[2], _mm256_permute4x64_pd(v, 0xaa), 0b1000),
        _mm256_blend_pd(d[3], _mm256_permute4x64_pd(v, 0xff), 0b1000),
    ]
}

/// [`block3`]'s parts: the pairs' `j`, shift codes, `[x y z 0]` rows, r² in lanes and the
/// mask of those within the support.
type Parts3 = ([u32; 4], [u8; 4], [__m256d; 4], __m256d, usize);

/// The listed pairs `k..k + 4`' [`Parts3`].
#[inline(always)]
unsafe fn parts3(src: &LaneSrc<'_>, xi4: __m256d, lim: __m256d, k: usize) -> Parts3 {
    parts3_to(src, xi4, lim, k, usize::MAX)
}

/// [`parts3`] of the pairs `k..k + 4` that are at most `last` (each pair past it reads pair
/// `last` again; `last = usize::MAX`, which the compiler folds away, reads all four).
#[inline(always)]
unsafe fn parts3_to(
    src: &LaneSrc<'_>,
    xi4: __m256d,
    lim: __m256d,
    k: usize,
    last: usize,
) -> Parts3 {
    // Loops, not `map` closures: a closure has no target features of its own, so the
    // intrinsics in it would not inline wherever this function is not inlined itself.
    let (mut js, mut sc) = ([0u32; 4], [0u8; 4]);
    let (mut d, mut sq) = ([_mm256_setzero_pd(); 4], [_mm256_setzero_pd(); 4]);
    let pos = src.pos.as_ptr();
    let mask3 = _mm256_setr_epi64x(-1, -1, -1, 0);
    for q in 0..4 {
        let e = (k + q).min(last);
        js[q] = *src.js.get_unchecked(e);
        sc[q] = *src.shifts.get_unchecked(e);
        let p = _mm256_maskload_pd(pos.add(3 * js[q] as usize), mask3);
        let t = _mm256_loadu_pd(src.table.get_unchecked(sc[q] as usize).as_ptr());
        d[q] = _mm256_sub_pd(_mm256_sub_pd(xi4, p), t);
        sq[q] = _mm256_mul_pd(d[q], d[q]);
    }
    let r2 = r2_of(sq);
    let keep = _mm256_movemask_pd(_mm256_cmp_pd(r2, lim, _CMP_LT_OQ)) as usize;
    (js, sc, d, r2, keep)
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
