//! Cell-linked neighbour search in a periodic box.
//!
//! Each step the particles are counting-sorted by cell (so neighbours are close in memory), then a
//! CSR list is built with the pair geometry the kernels need: `x_ij` (minimum image), `r`, `W`,
//! `F`. Every pass of the step (density, derived fields, forces, closure phases) reuses it, so the
//! kernel is evaluated once per pair per step.

use crate::kernel::Kernel;
use rayon::prelude::*;
use tsph_sdk::{Dim, Vector};

/// Particles per parallel work item.
pub const CHUNK: usize = 256;

/// The periodic cell grid.
#[derive(Clone, Debug)]
pub struct Grid {
    /// Box edge lengths.
    pub size: [f64; 3],
    /// Cells per dimension.
    pub cells: [usize; 3],
    /// Cell edge lengths.
    pub cell_size: [f64; 3],
    /// Dimension.
    pub dim: usize,
    /// Stencil reach in cells: cells are at least support/reach wide.
    pub reach: i64,
}

impl Grid {
    /// A grid of cells at least `support/2` wide (a 5^d stencil visits ~30 % fewer candidates
    /// than 3^d cells of width `support`), falling back to `support`-wide cells in small boxes;
    /// errors if fewer than three supports fit along an edge.
    pub fn new(dim: usize, size: [f64; 3], support: f64) -> Result<Grid, String> {
        let mut cells = [1; 3];
        let mut cell_size = [0.0; 3];
        let fits = |k: f64| (0..dim).all(|d| (size[d] * k / support).floor() >= 2.0 * k + 1.0);
        if !fits(1.0) {
            let edge = (0..dim).map(|d| size[d]).fold(f64::INFINITY, f64::min);
            return Err(format!(
                "box edge {edge} is smaller than three kernel supports ({support}): raise the resolution or lower h"
            ));
        }
        let reach = if fits(2.0) { 2 } else { 1 };
        for d in 0..dim {
            let n = (size[d] * reach as f64 / support).floor();
            cells[d] = n as usize;
            cell_size[d] = size[d] / n;
        }
        Ok(Grid {
            size,
            cells,
            cell_size,
            dim,
            reach,
        })
    }

    /// Number of cells.
    pub fn ncells(&self) -> usize {
        self.cells[..self.dim].iter().product()
    }

    /// Cell of a (wrapped) position.
    #[inline]
    pub fn cell_of<V: Vector>(&self, x: V) -> usize {
        let mut c = 0;
        for d in (0..self.dim).rev() {
            let k = ((x.get(d) / self.cell_size[d]) as usize).min(self.cells[d] - 1);
            c = c * self.cells[d] + k;
        }
        c
    }

    /// Wraps a position into [0, L).
    #[inline]
    pub fn wrap<V: Vector>(&self, mut x: V) -> V {
        for d in 0..self.dim {
            let l = self.size[d];
            let mut v = x.get(d);
            if v >= l || v < 0.0 {
                v -= l * (v / l).floor();
                if v >= l {
                    v -= l;
                }
            }
            x.set(d, v);
        }
        x
    }

    /// Minimum-image difference `a − b`.
    #[inline(always)]
    pub fn min_image<V: Vector>(&self, mut dx: V) -> V {
        for d in 0..self.dim {
            let l = self.size[d];
            let v = dx.get(d);
            if v > 0.5 * l {
                dx.set(d, v - l);
            } else if v < -0.5 * l {
                dx.set(d, v + l);
            }
        }
        dx
    }
}

/// The CSR neighbour list of one step, with per-pair geometry.
#[derive(Clone, Debug, Default)]
pub struct Neighbours {
    /// Offsets, `n + 1`.
    pub start: Vec<u32>,
    /// Neighbour indices (self excluded), in cell order.
    pub j: Vec<u32>,
    /// Per pair `dim + 3` values: `x_ij`, `r`, `W`, `F`.
    pub geom: Vec<f64>,
    /// First particle of each cell, `ncells + 1` (after sorting).
    pub cell_start: Vec<u32>,
    /// Per-chunk build buffers, kept between steps.
    pub bufs: Vec<ChunkBuf>,
    /// Scratch: lower-entry counts.
    lower: Vec<u32>,
    /// Scratch: fill cursors.
    cursor: Vec<u32>,
}

/// One chunk's part of the list while it is being built.
#[derive(Clone, Debug, Default)]
pub struct ChunkBuf {
    counts: Vec<u32>,
    j: Vec<u32>,
    geom: Vec<f64>,
}

impl Neighbours {
    /// Number of pairs (each unordered pair counted twice).
    pub fn pairs(&self) -> usize {
        self.j.len()
    }
}

/// Computes the permutation that sorts particles by cell (stable, so deterministic), and the
/// cell offsets of the sorted order.
pub fn sort_by_cell<D: Dim>(grid: &Grid, pos: &[D::V]) -> (Vec<u32>, Vec<u32>) {
    let nc = grid.ncells();
    let cell: Vec<u32> = pos.par_iter().map(|x| grid.cell_of(*x) as u32).collect();
    let mut count = vec![0u32; nc + 1];
    for &c in &cell {
        count[c as usize + 1] += 1;
    }
    for k in 0..nc {
        count[k + 1] += count[k];
    }
    let cell_start = count.clone();
    let mut perm = vec![0u32; pos.len()];
    let mut next = count;
    for (i, &c) in cell.iter().enumerate() {
        perm[next[c as usize] as usize] = i as u32;
        next[c as usize] += 1;
    }
    (perm, cell_start)
}

/// A run of consecutive neighbouring cells `[first, last)` and the periodic image shift of their
/// particles relative to the centre cell.
pub type StencilCell = (u32, u32, [f64; 3]);

/// Periodic stencil of every cell: the 3^d cells around it, sorted by index (so the neighbour
/// order depends only on positions), each with its image shift so no minimum-image test is
/// needed per candidate pair.
pub fn stencils(grid: &Grid) -> Vec<Vec<StencilCell>> {
    let dim = grid.dim;
    let cells = grid.cells;
    (0..grid.ncells())
        .map(|ci| {
            let mut coord = [0usize; 3];
            let mut rest = ci;
            for d in 0..dim {
                coord[d] = rest % cells[d];
                rest /= cells[d];
            }
            let reach = grid.reach;
            let range = |d: usize| if d < dim { -reach..=reach } else { 0..=0 };
            let mut st: Vec<(u32, [f64; 3])> = Vec::with_capacity(125);
            for dz in range(2) {
                for dy in range(1) {
                    for dx in range(0) {
                        let off = [dx, dy, dz];
                        let mut cc = 0usize;
                        let mut shift = [0.0; 3];
                        for d in (0..dim).rev() {
                            let raw = coord[d] as i64 + off[d];
                            let k = raw.rem_euclid(cells[d] as i64) as usize;
                            // A wrapped cell's particles are seen one box length away.
                            shift[d] = (raw - k as i64).signum() as f64 * grid.size[d];
                            cc = cc * cells[d] + k;
                        }
                        st.push((cc as u32, shift));
                    }
                }
            }
            st.sort_unstable_by_key(|c| c.0);
            // Cells adjacent in index with the same shift hold adjacent particles: merge them.
            let mut runs: Vec<StencilCell> = Vec::new();
            for (c, sh) in st {
                match runs.last_mut() {
                    Some(r) if r.1 == c && r.2 == sh => r.1 = c + 1,
                    _ => runs.push((c, c + 1, sh)),
                }
            }
            runs
        })
        .collect()
}

/// Visits the neighbours of particle `i` (sorted particles, `cell_start` from [`sort_by_cell`]).
#[inline(always)]
fn for_each_neighbour<D: Dim>(
    grid: &Grid,
    stencil: &[Vec<StencilCell>],
    cell_start: &[u32],
    pos: &[D::V],
    r2max: f64,
    i: usize,
    mut f: impl FnMut(usize, D::V, f64),
) {
    let xi = pos[i];
    for (c0, c1, shift) in &stencil[grid.cell_of(xi)] {
        let xs = xi - D::V::from_slice_(shift);
        // Half stencil: only j > i (the pair's lower index finds it).
        let lo = (cell_start[*c0 as usize] as usize).max(i + 1);
        for j in lo..cell_start[*c1 as usize] as usize {
            let d = xs - pos[j];
            let r2 = d.norm2();
            if r2 < r2max {
                f(j, d, r2);
            }
        }
    }
}

/// Builds the neighbour list of particles already sorted by cell.
///
/// Each unordered pair is found and its kernel evaluated once, from its lower index (half
/// stencil): chunks fill persistent buffers with their "upper" entries (j > i) in parallel, the
/// upper parts are copied into the CSR in parallel, then one sequential pass writes the mirrored
/// "lower" entries (x_ji = −x_ij, same r, W, F). Each list holds its lower entries (ascending i)
/// then its upper entries (cell order), so the order depends only on positions.
pub fn build<D: Dim>(
    grid: &Grid,
    stencil: &[Vec<StencilCell>],
    kernel: &Kernel,
    pos: &[D::V],
    cell_start: Vec<u32>,
    nb: &mut Neighbours,
) {
    let n = pos.len();
    let stride = D::D + 3;
    let r2max = kernel.support * kernel.support;
    let nchunks = n.div_ceil(CHUNK);
    nb.bufs.resize_with(nchunks, Default::default);
    nb.bufs.par_iter_mut().enumerate().for_each(|(c, buf)| {
        let (a, b) = (c * CHUNK, ((c + 1) * CHUNK).min(n));
        buf.counts.clear();
        buf.j.clear();
        buf.geom.clear();
        for i in a..b {
            let before = buf.j.len();
            for_each_neighbour::<D>(grid, stencil, &cell_start, pos, r2max, i, |j, d, r2| {
                let r = r2.sqrt();
                let (w, f) = kernel.eval(r);
                buf.j.push(j as u32);
                for k in 0..D::D {
                    buf.geom.push(d.get(k));
                }
                buf.geom.push(r);
                buf.geom.push(w);
                buf.geom.push(f);
            });
            buf.counts.push((buf.j.len() - before) as u32);
        }
    });
    // Lower counts, offsets.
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
    nb.geom.resize(total * stride, 0.0);
    // Upper entries: chunk c owns the contiguous CSR range of its particles.
    {
        let mut work = Vec::with_capacity(nchunks);
        let (mut js, mut gs) = (&mut nb.j[..], &mut nb.geom[..]);
        for (c, buf) in nb.bufs.iter().enumerate() {
            let (a, b) = (c * CHUNK, ((c + 1) * CHUNK).min(n));
            let len = (nb.start[b] - nb.start[a]) as usize;
            let (j0, j1) = std::mem::take(&mut js).split_at_mut(len);
            let (g0, g1) = std::mem::take(&mut gs).split_at_mut(len * stride);
            js = j1;
            gs = g1;
            work.push((a, buf, j0, g0));
        }
        let (start, lower) = (&nb.start, &nb.lower);
        work.into_par_iter().for_each(|(a, buf, j, g)| {
            let base = start[a] as usize;
            let mut src = 0;
            for (l, &cnt) in buf.counts.iter().enumerate() {
                let i = a + l;
                let dst = start[i] as usize + lower[i] as usize - base;
                let cnt = cnt as usize;
                j[dst..dst + cnt].copy_from_slice(&buf.j[src..src + cnt]);
                g[dst * stride..(dst + cnt) * stride]
                    .copy_from_slice(&buf.geom[src * stride..(src + cnt) * stride]);
                src += cnt;
            }
        });
    }
    // Lower entries, mirrored, in ascending source order.
    nb.cursor.clear();
    nb.cursor.extend_from_slice(&nb.start[..n]);
    let mut i = 0usize;
    for buf in &nb.bufs {
        let mut src = 0;
        for &cnt in &buf.counts {
            for e in src..src + cnt as usize {
                let j = buf.j[e] as usize;
                let dst = nb.cursor[j] as usize;
                nb.cursor[j] += 1;
                nb.j[dst] = i as u32;
                let g = &buf.geom[e * stride..(e + 1) * stride];
                let o = &mut nb.geom[dst * stride..(dst + 1) * stride];
                for k in 0..D::D {
                    o[k] = -g[k];
                }
                o[D::D..].copy_from_slice(&g[D::D..]);
            }
            src += cnt as usize;
            i += 1;
        }
    }
    nb.cell_start = cell_start;
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernel::KernelKind;
    use glam::{DVec2, DVec3};
    use rand::{Rng, SeedableRng};
    use tsph_sdk::{D2, D3};

    fn brute<V: Vector>(grid: &Grid, pos: &[V], support: f64) -> Vec<Vec<u32>> {
        pos.iter()
            .enumerate()
            .map(|(i, &xi)| {
                let mut v: Vec<u32> = (0..pos.len())
                    .filter(|&j| j != i && grid.min_image(xi - pos[j]).norm() < support)
                    .map(|j| j as u32)
                    .collect();
                v.sort();
                v
            })
            .collect()
    }

    fn check<D: Dim>(dim: usize, n: usize, size: [f64; 3]) {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let grid = Grid::new(dim, size, 0.3).unwrap();
        let kernel = Kernel::new(KernelKind::WendlandC2, dim, 0.15);
        let pos: Vec<D::V> = (0..n)
            .map(|_| {
                let mut v = D::V::ZERO;
                for d in 0..dim {
                    v.set(d, rng.random::<f64>() * size[d]);
                }
                v
            })
            .collect();
        let (perm, cell_start) = sort_by_cell::<D>(&grid, &pos);
        let sorted: Vec<D::V> = perm.iter().map(|&p| pos[p as usize]).collect();
        let mut nb = Neighbours::default();
        build::<D>(
            &grid,
            &stencils(&grid),
            &kernel,
            &sorted,
            cell_start,
            &mut nb,
        );
        let bf = brute(&grid, &sorted, kernel.support);
        let mut wraps = 0;
        for i in 0..n {
            let mut got: Vec<u32> = nb.j[nb.start[i] as usize..nb.start[i + 1] as usize].to_vec();
            got.sort();
            assert_eq!(got, bf[i], "particle {i}");
            for k in nb.start[i] as usize..nb.start[i + 1] as usize {
                let g = &nb.geom[k * (D::D + 3)..];
                let j = nb.j[k] as usize;
                let raw = (sorted[i] - sorted[j]).norm();
                if (raw - g[D::D]).abs() > 1e-12 {
                    wraps += 1;
                }
                assert!((kernel.eval(g[D::D]).0 - g[D::D + 1]).abs() < 1e-14);
            }
        }
        assert!(wraps > 0, "test must exercise the periodic wrap");
    }

    #[test]
    fn neighbour_list_equals_brute_force_with_periodic_wrap() {
        check::<D2>(2, 1500, [1.0, 1.3, 0.0]);
        check::<D3>(3, 1500, [1.0, 1.0, 1.2]);
        let _ = (DVec2::ZERO, DVec3::ZERO);
    }
}
