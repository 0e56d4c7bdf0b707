//! The per-step pair geometry of the listed pairs: `x_ij`, `r`, `W`, `F`.

use super::grid::{shift_of, Grid};
use super::{Neighbours, CHUNK};
use crate::kernel::Kernel;
use rayon::prelude::*;
use tsph_sdk::{Dim, Vector};

/// Recomputes the pair geometry of every listed pair from the current positions: `x_ij` (the
/// stored periodic image), `r`, and `W`, `F` (zero for pairs in the skin, r ≥ support).
pub fn update_geometry<D: Dim>(grid: &Grid, kernel: &Kernel, pos: &[D::V], nb: &mut Neighbours) {
    let n = pos.len();
    let stride = D::D + 3;
    let r2max = kernel.support * kernel.support;
    let nchunks = n.div_ceil(CHUNK);
    nb.geom.resize(nb.j.len() * stride, 0.0);
    let table: Vec<D::V> = (0..(3u8.pow(D::D as u32)))
        .map(|c| shift_of::<D>(grid, c))
        .collect();
    let mut work = Vec::with_capacity(nchunks);
    let mut gs = &mut nb.geom[..];
    for c in 0..nchunks {
        let (a, b) = (c * CHUNK, ((c + 1) * CHUNK).min(n));
        let len = (nb.start[b] - nb.start[a]) as usize;
        let (g0, g1) = std::mem::take(&mut gs).split_at_mut(len * stride);
        gs = g1;
        work.push((a, b, g0));
    }
    let (start, js, shifts) = (&nb.start, &nb.j, &nb.shift);
    work.into_par_iter().for_each(|(a, b, g)| {
        let base = start[a] as usize;
        for i in a..b {
            let xi = pos[i];
            for k in start[i] as usize..start[i + 1] as usize {
                let d = xi - pos[js[k] as usize] - table[shifts[k] as usize];
                let r2 = d.norm2();
                let o = &mut g[(k - base) * stride..(k - base + 1) * stride];
                for c in 0..D::D {
                    o[c] = d.get(c);
                }
                let r = r2.sqrt();
                o[D::D] = r;
                let (w, f) = if r2 < r2max {
                    kernel.eval(r)
                } else {
                    (0.0, 0.0)
                };
                o[D::D + 1] = w;
                o[D::D + 2] = f;
            }
        }
    });
}
