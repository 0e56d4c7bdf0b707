//! The periodic cell grid: cells, wrapping and minimum images, the counting sort by cell,
//! and each cell's stencil with its periodic image codes.

use rayon::prelude::*;
use tsph_sdk::{Dim, Vector};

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

/// The image shift of shift code `code` (base-3 digits, least significant for x; 1 = no shift),
/// as built by [`stencils`].
#[inline(always)]
pub(super) fn shift_of<D: Dim>(grid: &Grid, mut code: u8) -> D::V {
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
