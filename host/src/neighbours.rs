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
    /// Per pair `dim + 3` values: `x_ij`, `r`, `W`, `F` (W = F = 0 for pairs in the skin).
    pub geom: Vec<f64>,
    /// Per pair: periodic image code of j as seen from i.
    pub shift: Vec<u8>,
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
    shift: Vec<u8>,
}

impl Neighbours {
    /// Number of listed pairs (each unordered pair counted twice; includes the skin).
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
pub type StencilCell = (u32, u32, [f64; 3], u8);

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
            let mut st: Vec<(u32, [f64; 3], u8)> = Vec::with_capacity(125);
            for dz in range(2) {
                for dy in range(1) {
                    for dx in range(0) {
                        let off = [dx, dy, dz];
                        let mut cc = 0usize;
                        let mut shift = [0.0; 3];
                        let mut code = 0u8;
                        for d in (0..dim).rev() {
                            let raw = coord[d] as i64 + off[d];
                            let k = raw.rem_euclid(cells[d] as i64) as usize;
                            // A wrapped cell's particles are seen one box length away.
                            let sgn = (raw - k as i64).signum();
                            shift[d] = sgn as f64 * grid.size[d];
                            code = code * 3 + (sgn + 1) as u8;
                            cc = cc * cells[d] + k;
                        }
                        st.push((cc as u32, shift, code));
                    }
                }
            }
            st.sort_unstable_by_key(|c| c.0);
            // Cells adjacent in index with the same shift hold adjacent particles: merge them.
            let mut runs: Vec<StencilCell> = Vec::new();
            for (c, sh, code) in st {
                match runs.last_mut() {
                    Some(r) if r.1 == c && r.3 == code => r.1 = c + 1,
                    _ => runs.push((c, c + 1, sh, code)),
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

/// The image shift of shift code `code` (base-3 digits, least significant for x; 1 = no shift),
/// as built by [`stencils`].
#[inline(always)]
fn shift_of<D: Dim>(grid: &Grid, mut code: u8) -> D::V {
    let mut v = D::V::ZERO;
    for d in 0..D::D {
        v.set(d, (code % 3) as f64 - 1.0);
        code /= 3;
    }
    for d in 0..D::D {
        v.set(d, v.get(d) * grid.size[d]);
    }
    v
}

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

/// Builds the neighbour list (indices and periodic image codes, no geometry) of particles
/// already sorted by cell, for pairs closer than `radius` (support + Verlet skin).
///
/// Each unordered pair is found once, from its lower index (half stencil): chunks fill
/// persistent buffers with their "upper" entries (j > i) in parallel, the upper parts are copied
/// into the CSR in parallel, then one sequential pass writes the mirrored "lower" entries. Each
/// list holds its lower entries (ascending i) then its upper entries (cell order), so the order
/// depends only on positions.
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
        let grid = Grid::new(dim, size, 0.33).unwrap();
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
            kernel.support * 1.1,
            &sorted,
            cell_start,
            &mut nb,
        );
        update_geometry::<D>(&grid, &kernel, &sorted, &mut nb);
        let bf = brute(&grid, &sorted, kernel.support);
        let mut wraps = 0;
        for i in 0..n {
            // Pairs in the skin carry W = 0; the others must be exactly the brute-force set.
            let mut got: Vec<u32> = (nb.start[i] as usize..nb.start[i + 1] as usize)
                .filter(|&k| nb.geom[k * (D::D + 3) + D::D] < kernel.support)
                .map(|k| nb.j[k])
                .collect();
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
