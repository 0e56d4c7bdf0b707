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

/// Writes `j` and `x_ij` of the `L` listed pairs `k..k + L` of the particle at `xi` at the
/// cursor `o` of its chunk's part of the active list, with r² in the slot of r, and returns the
/// cursor moved past those within the support. [`row_kernel`] then fills in r, W and F of the
/// kept pairs only: the skin's pairs (a sixth of the list in 2D, a third in 3D) never reach the
/// square root and the kernel's division.
#[inline(always)]
fn row_block<D: Dim, const L: usize>(
    src: &Src<'_, D>,
    xi: D::V,
    k: usize,
    aj: &mut [u32],
    g: &mut [f64],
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
        aj[o] = js[l];
        let out = &mut g[o * stride..(o + 1) * stride];
        for c in 0..D::D {
            out[c] = d.get(c);
        }
        out[D::D] = r2;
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

/// One chunk's freshly written rows of the active list, as a pass reads them.
pub struct Rows<'a> {
    // Row i: entries astart[i − first] − base .. aend[i − first] − base of aj and g.
    first: usize,
    base: usize,
    astart: &'a [u32],
    aend: &'a [u32],
    aj: &'a [u32],
    g: &'a [f64],
}

impl Rows<'_> {
    /// The chunk's neighbour indices and geometry (`dim + 3` values per entry), which the
    /// entries of [`PairGeom::range`] index.
    pub fn arrays(&self) -> (&[u32], &[f64]) {
        (self.aj, self.g)
    }
}

impl<D: Dim> PairGeom<D> for Rows<'_> {
    #[inline(always)]
    fn range(&self, i: usize) -> std::ops::Range<usize> {
        let l = i - self.first;
        self.astart[l] as usize - self.base..self.aend[l] as usize - self.base
    }
    #[inline(always)]
    fn pair(&self, _i: usize, k: usize) -> (usize, D::V, f64, f64, f64) {
        super::entry::<D>(self.aj, self.g, k)
    }
}

/// [`update_geometry`], and after each group of four particles' rows (fewer at a chunk's end),
/// while they are in cache, `after(rows, payload, particles)` with its chunk's item of
/// `payloads` (one per chunk of [`CHUNK`] particles, or none): a pass fused into this one reads
/// the geometry from cache instead of memory.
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
    nb.astart.resize(n, 0);
    nb.aend.resize(n, 0);
    nb.aj.resize(nb.j.len(), 0);
    nb.geom.resize(nb.j.len() * stride, 0.0);
    let (start, js, shifts) = (&nb.start, &nb.j, &nb.shift);
    let src = Src {
        kernel,
        table,
        pos,
        js,
        shifts,
    };
    #[cfg(target_arch = "x86_64")]
    let src3 = (D::D == 3 && super::lanes::available()).then(|| super::lanes::Src3 {
        pos: bytemuck::cast_slice(pos),
        table: table.map(|t| [t.get(0), t.get(1), t.get(D::D - 1), 0.0]),
        js,
        shifts,
        r2max: kernel.support * kernel.support,
    });
    let mut work = Vec::with_capacity(n.div_ceil(CHUNK));
    let (mut j_rest, mut g_rest) = (&mut nb.aj[..], &mut nb.geom[..]);
    let ranges = nb.astart.chunks_mut(CHUNK).zip(nb.aend.chunks_mut(CHUNK));
    for (c, (s0, e0)) in ranges.enumerate() {
        let (a, b) = (c * CHUNK, ((c + 1) * CHUNK).min(n));
        let len = (start[b] - start[a]) as usize;
        let (j0, j1) = std::mem::take(&mut j_rest).split_at_mut(len);
        let (g0, g1) = std::mem::take(&mut g_rest).split_at_mut(len * stride);
        (j_rest, g_rest) = (j1, g1);
        work.push((a, s0, e0, j0, g0, None));
    }
    for (w, p) in work.iter_mut().zip(payloads) {
        w.5 = Some(p);
    }
    work.into_par_iter()
        .for_each(|(a, s0, e0, aj, g, mut payload)| {
            let base = start[a] as usize;
            let mut o = 0;
            for l in 0..s0.len() {
                let i = a + l;
                let xi = pos[i];
                s0[l] = (base + o) as u32;
                let (k0, k1) = (start[i] as usize, start[i + 1] as usize);
                let (mut k, o0) = (k0, o);
                #[cfg(target_arch = "x86_64")]
                if let Some(s3) = &src3 {
                    let x = [xi.get(0), xi.get(1), xi.get(D::D - 1)];
                    // Safety: AVX2 detected; the row's pairs lie in this chunk's part of the
                    // list (aj, g), their j in pos and shift codes below 3³.
                    (k, o) = unsafe { super::lanes::row3(s3, x, k, k1, aj, g, o) };
                }
                while k + LANES <= k1 {
                    o = row_block::<D, LANES>(&src, xi, k, aj, g, o);
                    k += LANES;
                }
                while k < k1 {
                    o = row_block::<D, 1>(&src, xi, k, aj, g, o);
                    k += 1;
                }
                // The kept pairs' r, W and F, while the row is in L1.
                let mut m = o0;
                while m + LANES <= o {
                    row_kernel::<D, LANES>(kernel, g, m);
                    m += LANES;
                }
                while m < o {
                    row_kernel::<D, 1>(kernel, g, m);
                    m += 1;
                }
                e0[l] = (base + o) as u32;
                // Groups of four rows, so that a fused pass can run four at once in lanes.
                let group = l + 1 == s0.len() || (l + 1) % 4 == 0;
                if let (Some(p), true) = (payload.as_mut(), group) {
                    let rows = Rows {
                        first: a,
                        base,
                        astart: s0,
                        aend: e0,
                        aj,
                        g,
                    };
                    after(&rows, p, a + (l & !3)..i + 1);
                }
            }
        });
    nb.stored = true;
}
