//! Cell-linked neighbour search in a periodic box.
//!
//! When some particle has moved half the Verlet skin the particles are counting-sorted by cell
//! (so neighbours are close in memory) and a CSR Verlet list (radius support + skin) is built.
//! Each step the pairs within the support are then kept with the geometry the kernels need:
//! `x_ij` (minimum image), `r`, `W`, `F`. Every pass of the step (density, derived fields,
//! forces, closure phases) reuses that active list, so the kernel is evaluated once per pair per
//! step and no pass visits the skin; or, where the array would cost more than it saves, each
//! pass computes the geometry of the Verlet list's pairs itself ([`Live`]).

//!
//! `grid.rs`: the periodic cell grid, the counting sort by cell and the stencils; `verlet.rs`:
//! the list build (each row searched by its own particle); `geometry.rs`: the per-step pair geometry.

mod geometry;
mod grid;
#[cfg(target_arch = "x86_64")]
pub(crate) mod lanes;
mod verlet;

pub use geometry::{update_geometry, update_geometry_with, Rows};
pub use grid::{sort_by_cell, stencils, Grid, StencilCell};

use crate::kernel::Kernel;
use tsph_sdk::{Dim, Vector};
pub use verlet::build;

/// Under `sph.pair_geometry = "auto"`, the largest stored pair-geometry array when the force
/// loop is its only reader (bytes); beyond it that pass computes the geometry. Measured in
/// docs/results/geometry: plain WCSPH gains there from 51 MiB (2D 200²) and in 3D at 32³; with
/// two readers (the default scheme's ∇ρ pass) storing wins or ties at every size. Not applied
/// in 2D with the AVX2 lanes (`Sim::stores_geometry`), whose force loop reads a stored list.
pub const STORE_LIMIT_BYTES: usize = 32 << 20;

/// Under `auto`, the largest stored pair-geometry array whatever the passes (bytes): 48 B per
/// listed pair in 3D (~155 pairs per particle with the default skin) is 7.4 kB per particle;
/// `tsph bench` measures the state at 8.9 kB per particle stored and 1.0–1.5 kB computed
/// (docs/results/bench), so a 10⁷-particle 3D case would need about 89 GB stored; computed it
/// measured 15.1 GB of peak RSS (docs/results/tgv3d-215, 215³), and the indices-only list would
/// add 7.8 GB to that (5 B per listed pair and the row bounds), too close to this machine's 24 GiB.
pub const STORE_MAX_BYTES: usize = 4 << 30;

/// Bytes per listed pair of an indexed active list ([`Indexed`]: W, F, index, shift code; sized
/// by the Verlet list, as the stored one's `8 (dim + 3) + 4`).
pub const INDEXED_PAIR_BYTES: usize = 2 * 8 + 4 + 1;

/// Bytes per listed pair of an indexed active list without W and F (`recompute_kernel`).
pub const BARE_PAIR_BYTES: usize = 4 + 1;

/// Particles per parallel work item.
pub const CHUNK: usize = 256;

/// The CSR Verlet list, and this step's active list (the pairs within the support) with their
/// geometry.
#[derive(Clone, Debug, Default)]
pub struct Neighbours {
    /// Verlet list offsets, `n + 1`.
    pub start: Vec<u32>,
    /// Verlet list neighbour indices (self excluded, r < support + skin), in cell order.
    pub j: Vec<u32>,
    /// Verlet list: periodic image code of j as seen from i.
    pub shift: Vec<u8>,
    /// Active list: first entry of each particle, `n` (when the geometry is stored).
    pub astart: Vec<u32>,
    /// Active list: one past the last entry of each particle, `n`.
    pub aend: Vec<u32>,
    /// Active list neighbour indices (r < support), in the Verlet list's order.
    pub aj: Vec<u32>,
    /// Active list: periodic image code of each entry's j.
    pub ashift: Vec<u8>,
    /// Per active pair `dim + 3` values: `x_ij`, `r`, `W`, `F` (`W`, `F` when `indexed`).
    pub geom: Vec<f64>,
    /// Whether [`update_geometry`] has filled the active list and its geometry for this step.
    pub stored: bool,
    /// Whether [`update_geometry`] has filled the active list's indices only for this step
    /// (the passes recompute the geometry of those pairs: [`Indexed`]).
    pub indexed: bool,
    /// Set by the caller: [`update_geometry`] keeps the indices only (`sph.pair_geometry =
    /// "indexed"`).
    pub index_only: bool,
    /// Set by the caller with `index_only`: the indexed list keeps no W and F either, and the
    /// passes recompute them from r ([`Indexed`]), the same operations, so the same bits.
    pub recompute_kernel: bool,
    /// Whether this step's indexed list holds no W and F ([`update_geometry`] under
    /// `index_only` and `recompute_kernel`).
    pub bare: bool,
    /// First particle of each cell, `ncells + 1` (after sorting).
    pub cell_start: Vec<u32>,
    /// Per-chunk build buffers, kept between steps.
    pub bufs: Vec<ChunkBuf>,
}

/// One chunk's part of the list while it is being built.
#[derive(Clone, Debug, Default)]
pub struct ChunkBuf {
    pub(super) counts: Vec<u32>,
    pub(super) j: Vec<u32>,
    pub(super) shift: Vec<u8>,
}

impl Neighbours {
    /// Bytes held by the list build's per-chunk buffers and scratch (kept between builds).
    pub fn buffer_bytes(&self) -> usize {
        let bufs: usize = self
            .bufs
            .iter()
            .map(|b| b.counts.len() * 4 + b.j.len() * 4 + b.shift.len())
            .sum();
        bufs
    }

    /// Whether [`update_geometry`] has stored this step's geometry (else passes compute it).
    pub fn has_geometry(&self) -> bool {
        self.stored || self.j.is_empty()
    }

    /// Number of listed pairs (each unordered pair counted twice; includes the skin).
    pub fn pairs(&self) -> usize {
        self.j.len()
    }

    /// Drops the stored geometry (the passes compute it from the positions).
    pub fn forget_geometry(&mut self) {
        self.stored = false;
        self.indexed = false;
        // Freed, not only emptied: a list that outgrew its stored layout gives its memory back.
        self.geom = Vec::new();
        self.aj = Vec::new();
        self.ashift = Vec::new();
        self.astart = Vec::new();
        self.aend = Vec::new();
    }
}

/// Where a pass gets the geometry `(j, x_ij, r, W, F)` of entry `k` of particle `i`'s list:
/// stored by [`update_geometry`] ([`Neighbours`] itself), or computed from the positions as
/// the pass goes ([`Live`]). Both give the same bits; `Live` trades a kernel evaluation per pass
/// for the memory traffic of the stored array (`dim + 3` f64 per pair, written once and read by
/// every pass: in 3D this traffic, not arithmetic, bounds the step).
pub trait PairGeom<D: Dim>: Sync {
    /// The entries `k` of particle `i`'s list: its active pairs (stored), or its Verlet list
    /// (computed; the skin's pairs give W = F = 0).
    fn range(&self, i: usize) -> std::ops::Range<usize>;
    /// Entry `k` of particle `i`'s list.
    fn pair(&self, i: usize, k: usize) -> (usize, D::V, f64, f64, f64);
    /// The stored active list itself, for a pass that reads several rows at once in SIMD
    /// lanes (`physics::lanes`); `None` when the geometry is computed.
    fn stored(&self) -> Option<Stored<'_>> {
        None
    }
    /// The indexed active list, for a pass that reads several rows at once in SIMD lanes and
    /// recomputes their geometry; `None` unless the list is [`Indexed`].
    fn indexed(&self) -> Option<&Indexed<'_, D>> {
        None
    }
}

/// A stored active list's arrays (see [`Neighbours`]): row `i` is the entries
/// `astart[i]..aend[i]` of `aj` and, `dim + 3` values each, of `geom`.
#[derive(Clone, Copy)]
pub struct Stored<'a> {
    /// First entry of each row.
    pub astart: &'a [u32],
    /// One past the last entry of each row.
    pub aend: &'a [u32],
    /// Neighbour indices.
    pub aj: &'a [u32],
    /// `x_ij`, `r`, `W`, `F` of each entry.
    pub geom: &'a [f64],
}

impl<D: Dim> PairGeom<D> for Neighbours {
    #[inline(always)]
    fn range(&self, i: usize) -> std::ops::Range<usize> {
        self.astart[i] as usize..self.aend[i] as usize
    }
    #[inline(always)]
    fn pair(&self, _i: usize, k: usize) -> (usize, D::V, f64, f64, f64) {
        debug_assert!(!self.indexed, "an indexed list is read through `Indexed`");
        entry::<D>(&self.aj, &self.geom, k)
    }
    #[inline(always)]
    fn stored(&self) -> Option<Stored<'_>> {
        self.stored.then_some(Stored {
            astart: &self.astart,
            aend: &self.aend,
            aj: &self.aj,
            geom: &self.geom,
        })
    }
}

/// The image offsets of `table` as `[x, y, z, 0]`, one 256-bit load each in the 3D lanes.
pub(crate) fn padded_table<D: Dim>(table: &[D::V; 27]) -> [[f64; 4]; 27] {
    table.map(|t| [t.get(0), t.get(1), t.get(D::D - 1), 0.0])
}

/// Entry `k` of an active list: its neighbour index and stored geometry.
#[inline(always)]
pub(crate) fn entry<D: Dim>(aj: &[u32], geom: &[f64], k: usize) -> (usize, D::V, f64, f64, f64) {
    let s = D::D + 3;
    let g = &geom[k * s..k * s + s];
    (
        aj[k] as usize,
        D::V::from_slice_(g),
        g[D::D],
        g[D::D + 1],
        g[D::D + 2],
    )
}

/// The active list's indices and kernel values (`sph.pair_geometry = "indexed"`), each pass
/// recomputing `x_ij` and `r` of its pairs from the positions: the pairs within the support
/// only, as stored, at 21 bytes per pair (index, shift code, W, F) instead of `8 (dim + 3) + 4`;
/// the same operations as [`update_geometry`], so the same bits as the stored list. Or
/// ([`Indexed::verlet`]) the Verlet list itself, the kernel recomputed: where the geometry is
/// computed (no active list), so that the passes' SIMD lanes read it too; the skin's pairs
/// get W = F = 0 from the kernel, whose terms are ±0 (the same bits as [`Live`]). One caveat:
/// a pair whose r² rounds to the support² or above while r/h rounds just below q_max would get
/// a W of order 10⁻⁷⁸ W(0) here, where `Live` and the active lists give 0; such a term lies
/// below the last bit of any sum it joins unless the whole row sums to less.
pub struct Indexed<'a, D: Dim> {
    /// First entry of each row.
    pub astart: &'a [u32],
    /// One past the last entry of each row.
    pub aend: &'a [u32],
    /// Neighbour indices.
    pub aj: &'a [u32],
    /// Periodic image codes.
    pub ashift: &'a [u8],
    /// W and F of each entry (two values); empty when `kernel` recomputes them.
    pub wf: &'a [f64],
    /// The positions.
    pub pos: &'a [D::V],
    /// The periodic image offsets by shift code.
    pub table: [D::V; 27],
    /// The kernel, where the list holds no W and F (`nb.bare`): each pair's recomputed.
    pub kernel: Option<Kernel>,
}

impl<'a, D: Dim> Indexed<'a, D> {
    /// The view of `nb`'s indexed active list at positions `pos` (`kernel` the list's).
    pub fn new(nb: &'a Neighbours, grid: &Grid, kernel: &Kernel, pos: &'a [D::V]) -> Self {
        debug_assert!(nb.indexed);
        Indexed {
            astart: &nb.astart,
            aend: &nb.aend,
            aj: &nb.aj,
            ashift: &nb.ashift,
            wf: if nb.bare { &[] } else { &nb.geom },
            pos,
            table: geometry::shift_table::<D>(grid),
            kernel: nb.bare.then_some(*kernel),
        }
    }

    /// The view of `nb`'s Verlet list at positions `pos`, W and F recomputed (zero beyond the
    /// support).
    pub fn verlet(nb: &'a Neighbours, grid: &Grid, kernel: &Kernel, pos: &'a [D::V]) -> Self {
        let n = nb.start.len().saturating_sub(1);
        Indexed {
            astart: &nb.start[..n],
            aend: &nb.start[n.min(1)..],
            aj: &nb.j,
            ashift: &nb.shift,
            wf: &[],
            pos,
            table: geometry::shift_table::<D>(grid),
            kernel: Some(*kernel),
        }
    }
}

impl<D: Dim> Indexed<'_, D> {
    /// Writes the geometry of rows `rows` into `out` as a stored list holds it, `dim + 3`
    /// values per entry (`x_ij`, r, W, F), entry `k` at `(k - first) · (dim + 3)`: a closure's
    /// pair-phase window (`closures::phases`). [`PairGeom::pair`]'s operations, the kernel
    /// evaluated eight entries of a row at a time ([`Kernel::eval_lanes`], lane by lane the
    /// scalar operations), so the same bits.
    pub fn write_rows(&self, rows: std::ops::Range<usize>, first: usize, out: &mut [f64]) {
        const L: usize = 8;
        let s = D::D + 3;
        for i in rows {
            let (xi, end) = (self.pos[i], self.aend[i] as usize);
            let mut k = self.astart[i] as usize;
            while k < end {
                let m = (end - k).min(L);
                // Unused lanes at half the support: a finite W and F nobody reads.
                let mut r = [self.kernel.map_or(0.0, |kn| 0.5 * kn.support); L];
                for l in 0..m {
                    let e = k + l;
                    let j = self.aj[e] as usize;
                    let d = xi - self.pos[j] - self.table[self.ashift[e] as usize];
                    r[l] = d.norm2().sqrt();
                    let g = &mut out[(e - first) * s..(e - first) * s + D::D + 1];
                    for c in 0..D::D {
                        g[c] = d.get(c);
                    }
                    g[D::D] = r[l];
                }
                let (w, f) = match &self.kernel {
                    Some(kn) => kn.eval_lanes(r),
                    None => {
                        // W and F kept in the list, two values per entry.
                        let (mut w, mut f) = ([0.0; L], [0.0; L]);
                        for l in 0..m {
                            (w[l], f[l]) = (self.wf[2 * (k + l)], self.wf[2 * (k + l) + 1]);
                        }
                        (w, f)
                    }
                };
                for l in 0..m {
                    let o = (k + l - first) * s + D::D + 1;
                    (out[o], out[o + 1]) = (w[l], f[l]);
                }
                k += m;
            }
        }
    }
}

impl<D: Dim> PairGeom<D> for Indexed<'_, D> {
    #[inline(always)]
    fn range(&self, i: usize) -> std::ops::Range<usize> {
        self.astart[i] as usize..self.aend[i] as usize
    }
    #[inline(always)]
    fn pair(&self, i: usize, k: usize) -> (usize, D::V, f64, f64, f64) {
        // `update_geometry`'s operations: r = √r²; W and F as it stored them.
        let j = self.aj[k] as usize;
        let d = self.pos[i] - self.pos[j] - self.table[self.ashift[k] as usize];
        let r = d.norm2().sqrt();
        if let Some(kernel) = &self.kernel {
            // `update_geometry`'s W and F of this r (over the Verlet list, zero beyond the
            // support: `Live`'s zeros but for their signs, which no sum keeps).
            let (w, f) = kernel.eval(r);
            return (j, d, r, w, f);
        }
        let wf = &self.wf[2 * k..2 * k + 2];
        (j, d, r, wf[0], wf[1])
    }
    #[inline(always)]
    fn indexed(&self) -> Option<&Indexed<'_, D>> {
        Some(self)
    }
}

/// The geometry computed from the current positions, pass by pass.
pub struct Live<'a, D: Dim> {
    nb: &'a Neighbours,
    pos: &'a [D::V],
    kernel: &'a Kernel,
    table: [D::V; 27],
    r2max: f64,
}

impl<'a, D: Dim> Live<'a, D> {
    /// The view of `nb` at positions `pos`.
    pub fn new(nb: &'a Neighbours, grid: &Grid, kernel: &'a Kernel, pos: &'a [D::V]) -> Self {
        Live {
            nb,
            pos,
            kernel,
            table: geometry::shift_table::<D>(grid),
            r2max: kernel.support * kernel.support,
        }
    }
}

impl<D: Dim> PairGeom<D> for Live<'_, D> {
    #[inline(always)]
    fn range(&self, i: usize) -> std::ops::Range<usize> {
        self.nb.start[i] as usize..self.nb.start[i + 1] as usize
    }
    #[inline(always)]
    fn pair(&self, i: usize, k: usize) -> (usize, D::V, f64, f64, f64) {
        // The same operations as `update_geometry`, so the same bits.
        let j = self.nb.j[k] as usize;
        let d = self.pos[i] - self.pos[j] - self.table[self.nb.shift[k] as usize];
        let r2 = d.norm2();
        let r = r2.sqrt();
        let (w, f) = if r2 < self.r2max {
            self.kernel.eval(r)
        } else {
            (0.0, 0.0)
        };
        (j, d, r, w, f)
    }
}

/// Runs `$body` with `$g` bound to the pass geometry: the stored array when `$nb` holds it,
/// an [`Indexed`] view at `$pos` when it holds the indices only, else (computed) with the SIMD
/// lanes an [`Indexed::verlet`] view of the Verlet list, without them a [`Live`] view at `$pos`
/// (each arm is compiled for its own type).
#[macro_export]
macro_rules! with_geom {
    ($nb:expr, $grid:expr, $kernel:expr, $pos:expr, |$g:ident| $body:expr) => {
        if $nb.has_geometry() {
            let $g = $nb;
            $body
        } else if $nb.indexed {
            let ix = $crate::neighbours::Indexed::new($nb, $grid, $kernel, $pos);
            let $g = &ix;
            $body
        } else if $crate::physics::simd_lanes() {
            // Computed over the Verlet list, but in the passes' lanes (`Indexed::verlet`).
            let ix = $crate::neighbours::Indexed::verlet($nb, $grid, $kernel, $pos);
            let $g = &ix;
            $body
        } else {
            let live = $crate::neighbours::Live::new($nb, $grid, $kernel, $pos);
            let $g = &live;
            $body
        }
    };
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernel::{Kernel, KernelKind};
    use glam::{DVec2, DVec3};
    use rand::{Rng, SeedableRng};
    use tsph_sdk::{Dim, Vector};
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
        // The Verlet list: the brute-force set within support + skin, each row ascending, and
        // symmetric (j in row i with image code c exactly when i is in row j with the
        // opposite code): the rows are searched separately, the 3D ones four candidates at a
        // time where AVX2 is present.
        let skinned = brute(&grid, &sorted, kernel.support * 1.1);
        let flip = 3u8.pow(dim as u32) - 1;
        for i in 0..n {
            let row = nb.start[i] as usize..nb.start[i + 1] as usize;
            assert_eq!(nb.j[row.clone()], skinned[i][..], "Verlet row {i}");
            for k in row {
                let j = nb.j[k] as usize;
                let back = nb.start[j] as usize
                    + nb.j[nb.start[j] as usize..nb.start[j + 1] as usize]
                        .binary_search(&(i as u32))
                        .unwrap();
                assert_eq!(nb.shift[back], flip - nb.shift[k], "pair {i} {j}");
            }
        }
        update_geometry::<D>(&grid, &kernel, &sorted, &mut nb);
        let bf = brute(&grid, &sorted, kernel.support);
        let mut wraps = 0;
        let (mut listed, mut active) = (0, 0);
        for i in 0..n {
            // The active list must be exactly the brute-force set, in the Verlet list's order.
            let mut got: Vec<u32> = nb.aj[PairGeom::<D>::range(&nb, i)].to_vec();
            let verlet: Vec<u32> = nb.j[nb.start[i] as usize..nb.start[i + 1] as usize].to_vec();
            assert!(got.iter().all(|j| verlet.contains(j)));
            listed += verlet.len();
            active += got.len();
            got.sort();
            assert_eq!(got, bf[i], "particle {i}");
            for k in PairGeom::<D>::range(&nb, i) {
                let (j, dx, r, w, _) = PairGeom::<D>::pair(&nb, i, k);
                let raw = (sorted[i] - sorted[j]).norm();
                if (raw - r).abs() > 1e-12 {
                    wraps += 1;
                }
                assert!((dx.norm() - r).abs() < 1e-14);
                assert!((kernel.eval(r).0 - w).abs() < 1e-14);
            }
        }
        assert!(
            listed > active,
            "the skin must hold pairs the active list drops"
        );
        assert!(wraps > 0, "test must exercise the periodic wrap");
        // The indexed list, with W and F and without (bare: recomputed): the same rows, and
        // the same bits for every pair's geometry.
        for bare in [false, true] {
            let mut ix = nb.clone();
            (ix.index_only, ix.recompute_kernel) = (true, bare);
            update_geometry::<D>(&grid, &kernel, &sorted, &mut ix);
            let per = if bare { 0 } else { 2 };
            assert!(ix.indexed && !ix.stored && ix.bare == bare);
            assert_eq!(ix.geom.len(), per * ix.j.len());
            same_bits::<D>(&nb, &ix, &grid, &kernel, &sorted);
            // A closure's window of rows 100..300, written eight entries at a time: the
            // stored list's geometry, bit for bit.
            let view = Indexed::<D>::new(&ix, &grid, &kernel, &sorted);
            let (first, last) = (ix.astart[100] as usize, ix.aend[299] as usize);
            let s = dim + 3;
            let mut w = vec![f64::NAN; (last - first) * s];
            view.write_rows(100..300, first, &mut w);
            for i in 100..300 {
                let (a, b) = (nb.astart[i] as usize, ix.astart[i] as usize);
                for m in 0..(nb.aend[i] - nb.astart[i]) as usize {
                    let got = &w[(b + m - first) * s..(b + m - first + 1) * s];
                    let want = &nb.geom[(a + m) * s..(a + m + 1) * s];
                    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                    assert_eq!(bits(got), bits(want), "bare {bare}: row {i} entry {m}");
                }
            }
        }
    }

    /// Every pair of the indexed list `ix` (read through [`Indexed`]) has the stored list
    /// `nb`'s bits.
    fn same_bits<D: Dim>(
        nb: &Neighbours,
        ix: &Neighbours,
        grid: &Grid,
        kernel: &Kernel,
        sorted: &[D::V],
    ) {
        let (n, dim) = (sorted.len(), D::D);
        let view = Indexed::<D>::new(ix, grid, kernel, sorted);
        for i in 0..n {
            let (a, b) = (PairGeom::<D>::range(nb, i), PairGeom::<D>::range(&view, i));
            assert_eq!(nb.aj[a.clone()], ix.aj[b.clone()], "particle {i}");
            for (k, m) in a.zip(b) {
                let (s, x) = (
                    PairGeom::<D>::pair(nb, i, k),
                    PairGeom::<D>::pair(&view, i, m),
                );
                let bits = |p: (usize, D::V, f64, f64, f64)| {
                    let v: Vec<u64> = (0..dim).map(|c| p.1.get(c).to_bits()).collect();
                    (p.0, v, p.2.to_bits(), p.3.to_bits(), p.4.to_bits())
                };
                assert_eq!(bits(s), bits(x), "particle {i} entry {k}");
            }
        }
    }

    #[test]
    fn neighbour_list_equals_brute_force_with_periodic_wrap() {
        check::<D2>(2, 1500, [1.0, 1.3, 0.0]);
        check::<D3>(3, 1500, [1.0, 1.0, 1.2]);
        let _ = (DVec2::ZERO, DVec3::ZERO);
    }
}
