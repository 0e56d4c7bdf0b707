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
    /// Each cell's place in the particle order ([`cell_order`]), by linear cell index.
    pub rank: Vec<u32>,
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
            rank: cell_order(dim, cells),
        })
    }

    /// Number of cells.
    pub fn ncells(&self) -> usize {
        self.cells[..self.dim].iter().product()
    }

    /// Linear index of the cell of a (wrapped) position (x fastest); [`Grid::rank`] gives its
    /// place in the particle order.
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

/// The order of the cells in memory: rows of cells along x kept whole, so that a stencil's
/// cells along a row stay one run of particles, and in 3D the rows in the order of a Hilbert
/// curve over (y, z), so that the rows a particle's neighbours lie in are near its own in
/// memory. In (y, z) order the stencil's outer layers are a whole slab of rows away (at 64³,
/// ~38 cells a side, five slabs hold ~34 000 particles); along the curve the rows around a row
/// are mostly among the last few dozen. Measured in turns (docs/results/bench/turns-64ab617):
/// at 64³ 0.94× the wall, the force loop 0.86×; no gain shown at 32³ or 100³. In 2D the rows
/// are in y order, the linear order. Returns each cell's rank, by linear index.
fn cell_order(dim: usize, cells: [usize; 3]) -> Vec<u32> {
    // In 2D `cells[2]` is 1.
    let (nx, ny, nz) = (cells[0], cells[1], cells[2]);
    let side = ny.max(nz).next_power_of_two() as u64;
    let mut rows: Vec<(u64, usize)> = (0..ny * nz)
        .map(|r| match dim {
            3 => (hilbert(side, (r % ny) as u64, (r / ny) as u64), r),
            _ => (r as u64, r),
        })
        .collect();
    rows.sort_unstable();
    let mut rank = vec![0u32; nx * ny * nz];
    for (place, &(_, r)) in rows.iter().enumerate() {
        for x in 0..nx {
            rank[r * nx + x] = (place * nx + x) as u32;
        }
    }
    rank
}

/// Distance of (x, y) along the Hilbert curve that fills a `side`² square (`side` a power of 2).
fn hilbert(side: u64, mut x: u64, mut y: u64) -> u64 {
    let mut d = 0;
    let mut s = side / 2;
    while s > 0 {
        let rx = u64::from(x & s > 0);
        let ry = u64::from(y & s > 0);
        d += s * s * ((3 * rx) ^ ry);
        // Rotate the quadrant so that the curve inside it starts where the last one ended.
        if ry == 0 {
            if rx == 1 {
                x = side - 1 - x;
                y = side - 1 - y;
            }
            std::mem::swap(&mut x, &mut y);
        }
        s /= 2;
    }
    d
}

/// Computes the permutation that sorts particles by cell in [`Grid::rank`]'s order (stable, so
/// deterministic), and the cell offsets of the sorted order, by rank.
pub fn sort_by_cell<D: Dim>(grid: &Grid, pos: &[D::V]) -> (Vec<u32>, Vec<u32>) {
    let nc = grid.ncells();
    let cell: Vec<u32> = pos
        .par_iter()
        .map(|x| grid.rank[grid.cell_of(*x)])
        .collect();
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

/// A run of neighbouring cells consecutive in rank, `[first, last)`, and the periodic image shift
/// of their particles relative to the centre cell.
pub type StencilCell = (u32, u32, [f64; 3], u8);

/// Periodic stencil of every cell (by linear index): the (2 reach + 1)^d cells around it, sorted
/// by rank (so the neighbour order depends only on positions), each with its image shift so no
/// minimum-image test is needed per candidate pair.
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
                        st.push((grid.rank[cc], shift, code));
                    }
                }
            }
            st.sort_unstable_by_key(|c| c.0);
            // Cells adjacent in rank with the same shift hold adjacent particles: merge them.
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

#[cfg(test)]
mod tests {
    use super::*;

    /// The cell order is a permutation that keeps each row along x consecutive; 2D's is the
    /// linear order; in 3D, on a power-of-two grid of rows, each row follows one of its four
    /// neighbours (the Hilbert curve's steps are unit steps), so a row's stencil rows lie near it.
    #[test]
    fn cell_order_keeps_rows_and_steps_between_neighbouring_rows() {
        let rank = cell_order(2, [7, 5, 1]);
        assert!(rank.iter().enumerate().all(|(c, &r)| r as usize == c));
        for (cells, unit_steps) in [([5, 16, 16], true), ([9, 7, 12], false)] {
            let rank = cell_order(3, cells);
            let mut seen = rank.clone();
            seen.sort_unstable();
            assert!(seen.iter().enumerate().all(|(k, &r)| r as usize == k));
            let nx = cells[0];
            let mut row_at = vec![0usize; cells[1] * cells[2]];
            for row in 0..cells[1] * cells[2] {
                let first = rank[row * nx] as usize;
                assert_eq!(first % nx, 0);
                assert!((0..nx).all(|x| rank[row * nx + x] as usize == first + x));
                row_at[first / nx] = row;
            }
            let (ny, mut far) = (cells[1], 0);
            for w in row_at.windows(2) {
                let dy = (w[0] % ny).abs_diff(w[1] % ny);
                let dz = (w[0] / ny).abs_diff(w[1] / ny);
                far += usize::from(dy + dz != 1);
            }
            // Off a power of two the curve skips the rows outside the grid.
            assert!(
                if unit_steps {
                    far == 0
                } else {
                    far * 20 < row_at.len()
                },
                "{far}"
            );
        }
    }
}
