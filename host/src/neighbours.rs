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
}

impl Grid {
    /// A grid of cells at least `support` wide; errors if fewer than 3 cells fit along an edge.
    pub fn new(dim: usize, size: [f64; 3], support: f64) -> Result<Grid, String> {
        let mut cells = [1; 3];
        let mut cell_size = [0.0; 3];
        for d in 0..dim {
            let n = (size[d] / support).floor();
            if !(n >= 3.0) {
                return Err(format!(
                    "box edge {} is smaller than three kernel supports ({support}): raise the resolution or lower h",
                    size[d]
                ));
            }
            cells[d] = n as usize;
            cell_size[d] = size[d] / n;
        }
        Ok(Grid {
            size,
            cells,
            cell_size,
            dim,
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

/// A neighbouring cell and the periodic image shift of its particles relative to the centre cell.
pub type StencilCell = (u32, [f64; 3]);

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
            let range = |d: usize| if d < dim { -1i64..=1 } else { 0..=0 };
            let mut st = Vec::with_capacity(27);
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
            st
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
    for (cc, shift) in &stencil[grid.cell_of(xi)] {
        let xs = xi - D::V::from_slice_(shift);
        for j in cell_start[*cc as usize] as usize..cell_start[*cc as usize + 1] as usize {
            let d = xs - pos[j];
            let r2 = d.norm2();
            if r2 < r2max && j != i {
                f(j, d, r2);
            }
        }
    }
}

/// Builds the neighbour list of particles already sorted by cell, reusing `nb`'s storage: a
/// counting pass, a prefix sum, then a filling pass into disjoint slices (no locks, no
/// per-step allocation once the list has reached its size).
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
    nb.start.resize(n + 1, 0);
    nb.start[0] = 0;
    nb.start[1..]
        .par_chunks_mut(CHUNK)
        .enumerate()
        .for_each(|(c, out)| {
            for (l, o) in out.iter_mut().enumerate() {
                let mut k = 0u32;
                for_each_neighbour::<D>(
                    grid,
                    stencil,
                    &cell_start,
                    pos,
                    r2max,
                    c * CHUNK + l,
                    |_, _, _| k += 1,
                );
                *o = k;
            }
        });
    for i in 0..n {
        nb.start[i + 1] += nb.start[i];
    }
    let total = nb.start[n] as usize;
    nb.j.resize(total, 0);
    nb.geom.resize(total * stride, 0.0);
    // Split the outputs at chunk boundaries.
    let mut work = Vec::with_capacity(n.div_ceil(CHUNK));
    let (mut js, mut gs) = (&mut nb.j[..], &mut nb.geom[..]);
    for c in 0..n.div_ceil(CHUNK) {
        let (a, b) = (c * CHUNK, ((c + 1) * CHUNK).min(n));
        let len = (nb.start[b] - nb.start[a]) as usize;
        let (j0, j1) = std::mem::take(&mut js).split_at_mut(len);
        let (g0, g1) = std::mem::take(&mut gs).split_at_mut(len * stride);
        js = j1;
        gs = g1;
        work.push((a, b, j0, g0));
    }
    work.into_par_iter().for_each(|(a, b, js, gs)| {
        let mut k = 0;
        for i in a..b {
            for_each_neighbour::<D>(grid, stencil, &cell_start, pos, r2max, i, |j, d, r2| {
                let r = r2.sqrt();
                let (w, f) = kernel.eval(r);
                js[k] = j as u32;
                let g = &mut gs[k * stride..(k + 1) * stride];
                for c in 0..D::D {
                    g[c] = d.get(c);
                }
                g[D::D] = r;
                g[D::D + 1] = w;
                g[D::D + 2] = f;
                k += 1;
            });
        }
    });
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
