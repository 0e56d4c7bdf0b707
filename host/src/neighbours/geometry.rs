//! The per-step pair geometry of the pairs within the kernel support: `j`, `x_ij`, `r`, `W`, `F`.

use super::grid::{shift_of, Grid};
use super::{Neighbours, PairGeom, CHUNK};
use crate::kernel::Kernel;
use rayon::prelude::*;
use tsph_sdk::{Dim, Vector};

/// The periodic image offsets, indexed by the list's shift codes.
pub(super) fn shift_table<D: Dim>(grid: &Grid) -> [D::V; 27] {
    let mut table = [D::V::ZERO; 27];
    for (c, t) in table.iter_mut().enumerate().take(3usize.pow(D::D as u32)) {
        *t = shift_of::<D>(grid, c as u8);
    }
    table
}

/// Recomputes the geometry of every listed pair from the current positions and keeps those
/// within the support (r < support) as the step's active list: for particle `i` the entries
/// `astart[i]..aend[i]` of `aj` and of the geometry (`x_ij`, the stored periodic image, `r`,
/// `W`, `F`), in the Verlet list's order, inside the Verlet list's own extent (each chunk of
/// particles writes only its part of it, so the pass needs no count first; the skin leaves a
/// gap after each chunk's last particle). The dropped pairs (the skin, a sixth to a quarter of
/// the list) have W = F = 0, so every pass gives the same bits without them: each of their
/// terms is a ±0 added to a sum that starts at +0.
pub fn update_geometry<D: Dim>(grid: &Grid, kernel: &Kernel, pos: &[D::V], nb: &mut Neighbours) {
    update_geometry_with::<D, ()>(grid, kernel, pos, nb, Vec::new(), |_, _, _| {});
}

/// Pairs per block of the geometry pass (two SSE2 or one AVX register of f64 per operation).
const LANES: usize = 4;

/// What the geometry pass reads: the kernel, the image offsets, the positions, the Verlet list.
struct Src<'a, D: Dim> {
    kernel: &'a Kernel,
    table: [D::V; 27],
    pos: &'a [D::V],
    js: &'a [u32],
    shifts: &'a [u8],
}

/// Writes `j`, the shift code and `x_ij` of the `L` listed pairs `k..k + L` of the particle at
/// `xi` at the cursor `o` of `out`, with r² in the slot of r, and returns the
/// cursor moved past those within the support. [`row_kernel`] then fills in r, W and F of the
/// kept pairs only: the skin's pairs (a sixth of the list in 2D, a third in 3D) never reach the
/// square root and the kernel's division.
#[inline(always)]
fn row_block<D: Dim, const L: usize>(
    src: &Src<'_, D>,
    xi: D::V,
    k: usize,
    out: &mut Out<'_>,
    mut o: usize,
) -> usize {
    let stride = D::D + 3;
    let r2max = src.kernel.support * src.kernel.support;
    // One bounds check per block, not per pair.
    let (js, shifts) = (&src.js[k..k + L], &src.shifts[k..k + L]);
    for l in 0..L {
        // The same operations as `Live::pair`, so the same bits.
        let d = xi - src.pos[js[l] as usize] - src.table[shifts[l] as usize];
        let r2 = d.norm2();
        // Every pair is written at the cursor and the cursor moves on only for a pair within
        // the support: no branch to mispredict on the skin's pairs, which lie scattered
        // through the list (the slot is always inside the chunk's extent: o ≤ pairs seen).
        out.aj[o] = js[l];
        out.ash[o] = shifts[l];
        let g = &mut out.g[o * stride..(o + 1) * stride];
        for c in 0..D::D {
            g[c] = d.get(c);
        }
        g[D::D] = r2;
        o += (r2 < r2max) as usize;
    }
    o
}

/// Turns the r² that [`row_block`] left in the `L` kept entries `o..o + L` into r, W and F,
/// `L` at a time so that the square roots and divisions pack into SIMD instructions (the same
/// bits as one pair at a time).
#[inline(always)]
fn row_kernel<D: Dim, const L: usize>(kernel: &Kernel, g: &mut [f64], o: usize) {
    let stride = D::D + 3;
    let rows = &mut g[o * stride..(o + L) * stride];
    let mut r = [0.0; L];
    for l in 0..L {
        r[l] = rows[l * stride + D::D].sqrt();
    }
    let (w, f) = kernel.eval_lanes(r);
    for l in 0..L {
        let out = &mut rows[l * stride + D::D..(l + 1) * stride];
        (out[0], out[1], out[2]) = (r[l], w[l], f[l]);
    }
}

/// One group of rows (up to four particles' in a row) of the active list, as a pass fused
/// into the geometry pass reads them while they are in cache: the chunk's own part of the
/// stored list, or (`sph.pair_geometry = "indexed"`) a per-thread scratch that the list keeps
/// only the indices of.
pub struct Rows<'a> {
    // Row `first + q`: entries bounds[q]..bounds[q + 1] of aj and g.
    first: usize,
    bounds: [usize; 5],
    aj: &'a [u32],
    g: &'a [f64],
}

impl Rows<'_> {
    /// The neighbour indices and geometry (`dim + 3` values per entry) that the entries of
    /// [`PairGeom::range`] index.
    pub fn arrays(&self) -> (&[u32], &[f64]) {
        (self.aj, self.g)
    }
}

impl<D: Dim> PairGeom<D> for Rows<'_> {
    #[inline(always)]
    fn range(&self, i: usize) -> std::ops::Range<usize> {
        let q = i - self.first;
        self.bounds[q]..self.bounds[q + 1]
    }
    #[inline(always)]
    fn pair(&self, _i: usize, k: usize) -> (usize, D::V, f64, f64, f64) {
        super::entry::<D>(self.aj, self.g, k)
    }
}

/// Where one chunk's rows are written: `aj`, `ash` (shift codes) and `g` (`dim + 3` values
/// per entry) from the cursor on.
struct Out<'a> {
    aj: &'a mut [u32],
    ash: &'a mut [u8],
    g: &'a mut [f64],
}

/// Writes the active row of particle `i` (its listed pairs within the support, with their
/// geometry) into `out` at the cursor `o`, and returns the cursor past it.
#[inline(always)]
fn row_into<D: Dim>(
    src: &Src<'_, D>,
    #[cfg(target_arch = "x86_64")] src3: &Option<super::lanes::LaneSrc<'_>>,
    start: &[u32],
    i: usize,
    out: &mut Out<'_>,
    mut o: usize,
) -> usize {
    let xi = src.pos[i];
    let (k0, k1) = (start[i] as usize, start[i + 1] as usize);
    // `m`: the first entry whose r, W and F are still to compute.
    let (mut k, mut m) = (k0, o);
    #[cfg(target_arch = "x86_64")]
    if let Some(s3) = src3 {
        let x = [xi.get(0), xi.get(1), xi.get(D::D - 1)];
        // Safety: AVX2 detected (AVX-512F/VL where `kq8` is set); `out` holds a slot for each
        // of the row's pairs from `o` (the caller sizes it by the Verlet rows), their j index
        // pos, shift codes < 3^dim.
        (k, o, m) = unsafe {
            match (D::D, &s3.kq8) {
                (3, Some(kq)) => {
                    // Every entry's r, W and F done: `row_kernel` starts at the cursor.
                    let (k, o) = super::lanes::row8(s3, kq, x, k, k1, out.aj, out.ash, out.g, o);
                    (k, o, o)
                }
                (3, None) => {
                    let (k, o) = super::lanes::row::<3>(s3, x, k, k1, out.aj, out.ash, out.g, o);
                    (k, o, m)
                }
                _ => {
                    let (k, o) = super::lanes::row::<2>(s3, x, k, k1, out.aj, out.ash, out.g, o);
                    (k, o, m)
                }
            }
        };
    }
    while k + LANES <= k1 {
        o = row_block::<D, LANES>(src, xi, k, out, o);
        k += LANES;
    }
    while k < k1 {
        o = row_block::<D, 1>(src, xi, k, out, o);
        k += 1;
    }
    // The kept pairs' r, W and F from `m` on (`row8` leaves none), while the
    // row is in L1: sixteen, then eight, then four at
    // a time, so that several independent √ → kernel → division chains are in flight (each
    // wider block measured faster than four alone: issue 13's note of 2026-12-24).
    while m + 4 * LANES <= o {
        row_kernel::<D, { 4 * LANES }>(src.kernel, out.g, m);
        m += 4 * LANES;
    }
    while m + 2 * LANES <= o {
        row_kernel::<D, { 2 * LANES }>(src.kernel, out.g, m);
        m += 2 * LANES;
    }
    while m + LANES <= o {
        row_kernel::<D, LANES>(src.kernel, out.g, m);
        m += LANES;
    }
    while m < o {
        row_kernel::<D, 1>(src.kernel, out.g, m);
        m += 1;
    }
    o
}

/// A chunk's work item of the geometry pass: its first particle, its rows' `astart` and `aend`,
/// its part of the list, its payload.
type Work<'a, T> = (usize, &'a mut [u32], &'a mut [u32], Out<'a>, Option<T>);

/// Splits the list's arrays into the chunks' parts (each chunk of [`CHUNK`] particles writes in
/// its Verlet rows' extent: `per` geometry values per entry).
fn split_chunks<'a, T>(
    start: &[u32],
    astart: &'a mut [u32],
    aend: &'a mut [u32],
    aj: &'a mut [u32],
    ashift: &'a mut [u8],
    geom: &'a mut [f64],
    per: usize,
) -> Vec<Work<'a, T>> {
    let n = astart.len();
    let mut work = Vec::with_capacity(n.div_ceil(CHUNK));
    let (mut j_rest, mut s_rest, mut g_rest) = (aj, ashift, geom);
    let ranges = astart.chunks_mut(CHUNK).zip(aend.chunks_mut(CHUNK));
    for (c, (s0, e0)) in ranges.enumerate() {
        let (a, b) = (c * CHUNK, ((c + 1) * CHUNK).min(n));
        let len = (start[b] - start[a]) as usize;
        let (j0, j1) = std::mem::take(&mut j_rest).split_at_mut(len);
        let (h0, h1) = std::mem::take(&mut s_rest).split_at_mut(len);
        let (g0, g1) = std::mem::take(&mut g_rest).split_at_mut(len * per);
        (j_rest, s_rest, g_rest) = (j1, h1, g1);
        let out = Out {
            aj: j0,
            ash: h0,
            g: g0,
        };
        work.push((a, s0, e0, out, None));
    }
    work
}

/// Copies W and F (the last two of each `stride` values of `src`) into `dst`, two per entry.
/// Where it can (x86_64, `dst` 16-byte aligned) with non-temporal stores: the indexed list
/// is next read by the force pass, after this whole pass, and at 32³ in 3D it is larger than
/// the L3, so writing it around the cache saves a read for ownership of every line it fills.
#[inline(always)]
fn copy_wf(dst: &mut [f64], src: &[f64], stride: usize) {
    #[cfg(target_arch = "x86_64")]
    if (dst.as_ptr() as usize).is_multiple_of(16) {
        use core::arch::x86_64::{_mm_loadu_pd, _mm_sfence, _mm_stream_pd};
        let n = dst.len() / 2;
        debug_assert!(src.len() >= n * stride);
        // Safety: SSE2 is baseline on x86_64; `dst` holds 2n values, 16-byte aligned, and
        // `src` n · stride; the fence orders the stores before the chunk's work is joined.
        unsafe {
            for e in 0..n {
                let v = _mm_loadu_pd(src.as_ptr().add(e * stride + stride - 2));
                _mm_stream_pd(dst.as_mut_ptr().add(2 * e), v);
            }
            _mm_sfence();
        }
        return;
    }
    for (wf, g) in dst.chunks_exact_mut(2).zip(src.chunks_exact(stride)) {
        wf.copy_from_slice(&g[stride - 2..]);
    }
}

/// The list's geometry values per entry: `stride` stored; indexed, W and F (the passes
/// recompute x_ij and r, not the kernel); bare, none (the passes recompute the kernel too).
fn values_per_entry(stride: usize, index_only: bool, bare: bool) -> usize {
    match (index_only, bare) {
        (false, _) => stride,
        (true, false) => 2,
        (true, true) => 0,
    }
}

thread_local! {
    /// The indexed mode's scratch for one group of rows' geometry.
    static SCRATCH: std::cell::RefCell<Vec<f64>> = Default::default();
}

/// [`update_geometry`], and after each group of four particles' rows (fewer at a chunk's end),
/// while they are in cache, `after(rows, payload, particles)` with its chunk's item of
/// `payloads` (one per chunk of [`CHUNK`] particles, or none): a pass fused into this one reads
/// the geometry from cache instead of memory. With `nb.index_only` the list keeps the kept
/// pairs' indices and shift codes only (each group's geometry lives in a scratch that `after`
/// reads), and later passes recompute it ([`super::Indexed`]).
#[multiversion::multiversion(targets("x86_64+avx+avx2"))]
pub fn update_geometry_with<D: Dim, T: Send>(
    grid: &Grid,
    kernel: &Kernel,
    pos: &[D::V],
    nb: &mut Neighbours,
    payloads: Vec<T>,
    after: impl Fn(&Rows<'_>, &mut T, std::ops::Range<usize>) + Sync,
) {
    let n = pos.len();
    let stride = D::D + 3;
    let table = shift_table::<D>(grid);
    let index_only = nb.index_only;
    nb.astart.resize(n, 0);
    nb.aend.resize(n, 0);
    nb.aj.resize(nb.j.len(), 0);
    nb.ashift.resize(nb.j.len(), 0);
    let bare = index_only && nb.recompute_kernel;
    let per = values_per_entry(stride, index_only, bare);
    nb.geom.resize(nb.j.len() * per, 0.0);
    let (start, js, shifts) = (&nb.start, &nb.j, &nb.shift);
    let src = Src {
        kernel,
        table,
        pos,
        js,
        shifts,
    };
    #[cfg(target_arch = "x86_64")]
    let src3 = super::lanes::available().then(|| super::lanes::LaneSrc {
        pos: bytemuck::cast_slice(pos),
        table: super::padded_table::<D>(&table),
        js,
        shifts,
        r2max: kernel.support * kernel.support,
        kq8: kernel
            .quintic_consts()
            .filter(|_| D::D == 3 && crate::physics::simd_lanes8()),
    });
    let mut work = split_chunks(
        start,
        &mut nb.astart,
        &mut nb.aend,
        &mut nb.aj,
        &mut nb.ashift,
        &mut nb.geom,
        per,
    );
    for (w, p) in work.iter_mut().zip(payloads) {
        w.4 = Some(p);
    }
    work.into_par_iter()
        .for_each(|(a, s0, e0, out, mut payload)| {
            let base = start[a] as usize;
            // `o`: the chunk's cursor; `o` and `bounds` of a group are relative to `out`
            // (stored) or to the scratch (indexed).
            let mut o = 0;
            for l0 in (0..s0.len()).step_by(4) {
                let group = l0..(l0 + 4).min(s0.len());
                let mut scratch = index_only.then(|| SCRATCH.with(|s| s.take()));
                let mut w = match scratch.as_mut() {
                    // The indices go straight to the list at the chunk's cursor (the group's
                    // cursor counts from 0 there too), the geometry to the scratch.
                    Some(sg) => {
                        let i0 = a + l0;
                        let need = (start[a + group.end] - start[i0]) as usize;
                        if sg.len() < need * stride {
                            sg.resize(need * stride, 0.0);
                        }
                        Out {
                            aj: &mut out.aj[o..],
                            ash: &mut out.ash[o..],
                            g: sg,
                        }
                    }
                    None => Out {
                        aj: &mut *out.aj,
                        ash: &mut *out.ash,
                        g: &mut *out.g,
                    },
                };
                let mut c = if index_only { 0 } else { o };
                let mut bounds = [c; 5];
                for (q, l) in group.clone().enumerate() {
                    #[cfg(target_arch = "x86_64")]
                    let next = row_into::<D>(&src, &src3, start, a + l, &mut w, c);
                    #[cfg(not(target_arch = "x86_64"))]
                    let next = row_into::<D>(&src, start, a + l, &mut w, c);
                    bounds[q + 1..].fill(next);
                    c = next;
                }
                if let Some(p) = payload.as_mut() {
                    let rows = Rows {
                        first: a + l0,
                        bounds,
                        aj: w.aj,
                        g: w.g,
                    };
                    after(&rows, p, a + group.start..a + group.end);
                }
                // The rows' extents in the list, and in the indexed mode their indices.
                let shift = if index_only { o } else { 0 };
                if let Some(sg) = scratch.as_ref().filter(|_| !bare) {
                    copy_wf(&mut out.g[2 * o..2 * (o + c)], &sg[..c * stride], stride);
                }
                for (q, l) in group.enumerate() {
                    s0[l] = (base + shift + bounds[q]) as u32;
                    e0[l] = (base + shift + bounds[q + 1]) as u32;
                }
                o = shift + c;
                if let Some(s) = scratch {
                    SCRATCH.with(|t| t.replace(s));
                }
            }
        });
    nb.stored = !index_only;
    nb.indexed = index_only;
    nb.bare = bare;
}
