//! The Verlet list build: pairs closer than support + skin, each row searched by its own
//! particle with the pair's lower-index test, in an order that depends only on positions.

use super::grid::{Grid, StencilCell};
use super::{ChunkBuf, Neighbours, CHUNK};
use rayon::prelude::*;
use tsph_sdk::{Dim, Vector};

/// Appends the neighbours of particle `i` (sorted particles, `cell_start` from
/// [`sort_by_cell`]) to `buf` in ascending index, with the periodic image code of each as seen
/// from `i`; returns how many.
///
/// Each pair's test is the one its lower index makes, operation for operation, so both rows
/// agree on every pair at the edge of the radius (the list is symmetric): the lower particle `a`
/// of the pair (a, b), whose stencil gives b the image shift `s`, tests `((x_a − s) − x_b)²`; from
/// the upper one, whose stencil gives a the shift `−s`, the same value is `((x_a + (−s)) − x_b)²`,
/// since negating a shift is exact.
#[inline(always)]
fn search_row<D: Dim>(
    grid: &Grid,
    stencil: &[Vec<StencilCell>],
    cell_start: &[u32],
    pos: &[D::V],
    r2max: f64,
    i: usize,
    buf: &mut ChunkBuf,
) -> u32 {
    let before = buf.j.len();
    let xi = pos[i];
    #[cfg(target_arch = "x86_64")]
    let lanes = D::D == 3 && super::lanes::available();
    for (c0, c1, shift, code) in &stencil[grid.cell_of(xi)] {
        let sh = D::V::from_slice_(shift);
        let xs = xi - sh;
        let (lo, hi) = (
            cell_start[*c0 as usize] as usize,
            cell_start[*c1 as usize] as usize,
        );
        let (below, above) = ((lo, hi.min(i).max(lo)), (lo.max(i + 1), hi.max(i + 1)));
        // j < i: the lower particle j's own test; then j > i.
        let mut j = below.0;
        #[cfg(target_arch = "x86_64")]
        if lanes {
            // Safety: AVX2 detected; `p` holds three values per particle, `hi ≤ n`.
            j = unsafe { search3::<D, true>(pos, xi, shift, below, r2max, *code, buf) };
        }
        for j in j..below.1 {
            if ((pos[j] + sh) - xi).norm2() < r2max {
                (buf.j.push(j as u32), buf.shift.push(*code));
            }
        }
        let mut j = above.0;
        #[cfg(target_arch = "x86_64")]
        if lanes {
            // Safety: as above.
            j = unsafe { search3::<D, false>(pos, xi, shift, above, r2max, *code, buf) };
        }
        for j in j..above.1 {
            if (xs - pos[j]).norm2() < r2max {
                (buf.j.push(j as u32), buf.shift.push(*code));
            }
        }
    }
    (buf.j.len() - before) as u32
}

/// [`super::lanes::search3`] on `D::V` positions.
///
/// # Safety
/// AVX2 must be present, `D::D` 3, `range.1` at most the number of particles.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
unsafe fn search3<D: Dim, const LOWER: bool>(
    pos: &[D::V],
    xi: D::V,
    shift: &[f64; 3],
    range: (usize, usize),
    r2max: f64,
    code: u8,
    buf: &mut ChunkBuf,
) -> usize {
    use core::arch::x86_64::_mm256_setr_pd;
    let p: &[f64] = bytemuck::cast_slice(pos);
    let (bj, bs) = (&mut buf.j, &mut buf.shift);
    let mut range = range;
    if crate::physics::simd_lanes8() {
        // Safety: AVX-512F and AVX2 detected (`simd_lanes8`); as below.
        let x = [xi.get(0), xi.get(1), xi.get(D::D - 1)];
        range.0 = super::lanes::search8::<LOWER>(p, x, *shift, range, r2max, code, bj, bs);
    }
    let x4 = _mm256_setr_pd(xi.get(0), xi.get(1), xi.get(D::D - 1), 0.0);
    let s4 = _mm256_setr_pd(shift[0], shift[1], shift[2], 0.0);
    super::lanes::search3::<LOWER>(p, x4, s4, range, r2max, code, bj, bs)
}

/// Chunks searched at once (in parallel) before their rows are appended to the list: the build
/// buffers hold this many chunks' rows, not the whole list.
const WAVE: usize = 32;

/// Builds the neighbour list (indices and periodic image codes, no geometry) of particles
/// already sorted by cell, for pairs closer than `radius` (support + Verlet skin).
///
/// Each row is searched in full (both halves of the stencil) by its own particle, in waves of
/// [`WAVE`] chunks searched in parallel into persistent buffers whose rows are then appended to
/// the CSR in order (a copy; no pass over the pairs is serial otherwise). Each row lists its
/// neighbours in ascending index (the stencil's runs are in cell order and particles are sorted
/// by cell), so the order depends only on positions.
#[multiversion::multiversion(targets("x86_64+avx+avx2"))]
pub fn build<D: Dim>(
    grid: &Grid,
    stencil: &[Vec<StencilCell>],
    radius: f64,
    pos: &[D::V],
    cell_start: Vec<u32>,
    nb: &mut Neighbours,
) {
    let n = pos.len();
    let r2max = radius * radius;
    let nchunks = n.div_ceil(CHUNK);
    nb.bufs.resize_with(WAVE.min(nchunks), Default::default);
    nb.start.clear();
    nb.start.push(0);
    nb.j.clear();
    nb.shift.clear();
    for w0 in (0..nchunks).step_by(WAVE) {
        let bufs = &mut nb.bufs[..WAVE.min(nchunks - w0)];
        bufs.par_iter_mut().enumerate().for_each(|(c, buf)| {
            let (a, b) = ((w0 + c) * CHUNK, ((w0 + c + 1) * CHUNK).min(n));
            buf.counts.clear();
            buf.j.clear();
            buf.shift.clear();
            for i in a..b {
                let c = search_row::<D>(grid, stencil, &cell_start, pos, r2max, i, buf);
                buf.counts.push(c);
            }
        });
        for buf in bufs.iter() {
            for &c in &buf.counts {
                let last = *nb.start.last().unwrap();
                nb.start.push(last + c);
            }
            nb.j.extend_from_slice(&buf.j);
            nb.shift.extend_from_slice(&buf.shift);
        }
    }
    nb.cell_start = cell_start;
}
