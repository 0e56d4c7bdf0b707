//! The Verlet list build: pairs closer than support + skin, found once from the lower index
//! and mirrored, in an order that depends only on positions.

use super::grid::{Grid, StencilCell};
use super::{Neighbours, CHUNK};
use rayon::prelude::*;
use tsph_sdk::{Dim, Vector};

/// Visits the neighbours of particle `i` (sorted particles, `cell_start` from [`sort_by_cell`]).
#[inline(always)]
fn for_each_neighbour<D: Dim>(
    grid: &Grid,
    stencil: &[Vec<StencilCell>],
    cell_start: &[u32],
    pos: &[D::V],
    r2max: f64,
    i: usize,
    mut f: impl FnMut(usize, u8),
) {
    let xi = pos[i];
    for (c0, c1, shift, code) in &stencil[grid.cell_of(xi)] {
        let xs = xi - D::V::from_slice_(shift);
        // Half stencil: only j > i (the pair's lower index finds it).
        let lo = (cell_start[*c0 as usize] as usize).max(i + 1);
        for j in lo..cell_start[*c1 as usize] as usize {
            if (xs - pos[j]).norm2() < r2max {
                f(j, *code);
            }
        }
    }
}

/// Builds the neighbour list (indices and periodic image codes, no geometry) of particles
/// already sorted by cell, for pairs closer than `radius` (support + Verlet skin).
///
/// Each unordered pair is found once, from its lower index (half stencil): chunks fill
/// persistent buffers with their "upper" entries (j > i) in parallel, the upper parts are copied
/// into the CSR in parallel, then one sequential pass writes the mirrored "lower" entries. Each
/// list holds its lower entries (ascending i) then its upper entries (cell order), so the order
/// depends only on positions.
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
    let flip = 3u8.pow(D::D as u32) - 1;
    nb.bufs.resize_with(nchunks, Default::default);
    nb.bufs.par_iter_mut().enumerate().for_each(|(c, buf)| {
        let (a, b) = (c * CHUNK, ((c + 1) * CHUNK).min(n));
        buf.counts.clear();
        buf.j.clear();
        buf.shift.clear();
        for i in a..b {
            let before = buf.j.len();
            for_each_neighbour::<D>(grid, stencil, &cell_start, pos, r2max, i, |j, code| {
                buf.j.push(j as u32);
                buf.shift.push(code);
            });
            buf.counts.push((buf.j.len() - before) as u32);
        }
    });
    nb.lower.clear();
    nb.lower.resize(n, 0);
    for buf in &nb.bufs {
        for &j in &buf.j {
            nb.lower[j as usize] += 1;
        }
    }
    nb.start.clear();
    nb.start.push(0);
    let mut i = 0;
    for buf in &nb.bufs {
        for &c in &buf.counts {
            let last = *nb.start.last().unwrap();
            nb.start.push(last + c + nb.lower[i]);
            i += 1;
        }
    }
    let total = nb.start[n] as usize;
    nb.j.resize(total, 0);
    nb.shift.resize(total, 0);
    {
        let mut work = Vec::with_capacity(nchunks);
        let (mut js, mut ss) = (&mut nb.j[..], &mut nb.shift[..]);
        for (c, buf) in nb.bufs.iter().enumerate() {
            let (a, b) = (c * CHUNK, ((c + 1) * CHUNK).min(n));
            let len = (nb.start[b] - nb.start[a]) as usize;
            let (j0, j1) = std::mem::take(&mut js).split_at_mut(len);
            let (s0, s1) = std::mem::take(&mut ss).split_at_mut(len);
            js = j1;
            ss = s1;
            work.push((a, buf, j0, s0));
        }
        let (start, lower) = (&nb.start, &nb.lower);
        work.into_par_iter().for_each(|(a, buf, j, sh)| {
            let base = start[a] as usize;
            let mut src = 0;
            for (l, &cnt) in buf.counts.iter().enumerate() {
                let i = a + l;
                let dst = start[i] as usize + lower[i] as usize - base;
                let cnt = cnt as usize;
                j[dst..dst + cnt].copy_from_slice(&buf.j[src..src + cnt]);
                sh[dst..dst + cnt].copy_from_slice(&buf.shift[src..src + cnt]);
                src += cnt;
            }
        });
    }
    nb.cursor.clear();
    nb.cursor.extend_from_slice(&nb.start[..n]);
    let mut i = 0u32;
    for buf in &nb.bufs {
        let mut src = 0;
        for &cnt in &buf.counts {
            for e in src..src + cnt as usize {
                let j = buf.j[e] as usize;
                let dst = nb.cursor[j] as usize;
                nb.cursor[j] += 1;
                nb.j[dst] = i;
                // The mirrored pair sees the opposite image.
                nb.shift[dst] = flip - buf.shift[e];
            }
            src += cnt as usize;
            i += 1;
        }
    }
    nb.cell_start = cell_start;
}
