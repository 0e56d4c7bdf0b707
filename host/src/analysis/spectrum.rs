//! Energy spectra from particles (PHYSICS.md §4.5; Shi, Zhu, Ellero & Adams 2013): interpolate
//! the velocity to a uniform grid (first-order MLS, Shepard or plain SPH), FFT each component
//! (rustfft, along each axis), and shell-sum `E(k) = Σ_{k−½ ≤ |k| < k+½} ½|û(k)|²` with
//! `û = N^{−d} Σ_x u(x) e^{−ik·x}`, so that `Σ_k E(k) = ⟨½|u|²⟩` on the grid (Parseval).
//! Wavenumbers are integers: k = |n| for the mode e^{2πi n·x/L}.

use crate::kernel::Kernel;
use rustfft::{num_complex::Complex, FftPlanner};
use serde::{Deserialize, Serialize};

/// Particle-to-grid interpolation.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Interpolation {
    /// First-order moving least squares (exact for linear fields).
    Mls,
    /// Zeroth order: `Σ W u / Σ W`.
    Shepard,
    /// Plain SPH sum `Σ V_j u_j W`.
    Sph,
}

/// Counting sort of particles by cell: CSR offsets (`ncells + 1`) and the particle order.
fn bin_by_cell(
    pos: &[[f64; 3]],
    ncells: usize,
    cell_of: &dyn Fn(&[f64; 3]) -> usize,
) -> (Vec<usize>, Vec<usize>) {
    let mut start = vec![0usize; ncells + 1];
    let cells: Vec<usize> = pos.iter().map(cell_of).collect();
    for &c in &cells {
        start[c + 1] += 1;
    }
    for c in 0..ncells {
        start[c + 1] += start[c];
    }
    let mut order = vec![0usize; pos.len()];
    let mut next = start.clone();
    for (i, &c) in cells.iter().enumerate() {
        order[next[c]] = i;
        next[c] += 1;
    }
    (start, order)
}

/// A grid point's value from its moments: the SPH sum, the Shepard mean, or first-order MLS
/// (falling back to Shepard where the moment matrix is singular).
fn point_value(
    method: Interpolation,
    dim: usize,
    m: &[[f64; 4]; 4],
    b: &[[f64; 3]; 4],
    sph: &[f64; 3],
    o: &mut [f64],
) {
    match method {
        Interpolation::Sph => o.copy_from_slice(&sph[..dim]),
        Interpolation::Shepard => {
            for c in 0..dim {
                o[c] = if m[0][0] > 0.0 {
                    b[0][c] / m[0][0]
                } else {
                    0.0
                };
            }
        }
        Interpolation::Mls => {
            let sol = solve(m, b, dim + 1);
            for c in 0..dim {
                o[c] = match sol {
                    Some(s) => s[0][c],
                    None if m[0][0] > 0.0 => b[0][c] / m[0][0],
                    None => 0.0,
                };
            }
        }
    }
}

/// Interpolates particle vectors (`dim` components each) to an `ng^dim` grid with cell-centred
/// points `(k + ½) L/ng`. `pos` must lie in the box (wrapped). Grid values are row-major with x
/// fastest, `dim` components per point.
pub fn to_grid(
    dim: usize,
    box_len: f64,
    ng: usize,
    pos: &[[f64; 3]],
    vals: &[[f64; 3]],
    vol: &[f64],
    kernel: &Kernel,
    method: Interpolation,
) -> Vec<f64> {
    let npts = ng.pow(dim as u32);
    let support = kernel.support;
    // Bin particles into cells of at least `support` width.
    let nc = ((box_len / support).floor() as usize).max(1);
    let csize = box_len / nc as f64;
    let cell_of = |x: &[f64; 3]| -> usize {
        let mut c = 0;
        for d in (0..dim).rev() {
            c = c * nc + ((x[d] / csize) as usize).min(nc - 1);
        }
        c
    };
    let (start, order) = bin_by_cell(pos, nc.pow(dim as u32), &cell_of);
    let reach: i64 = if nc >= 3 { 1 } else { 0 };
    let h = box_len / ng as f64;
    use rayon::prelude::*;
    let mut out = vec![0.0; npts * dim];
    out.par_chunks_mut(dim).enumerate().for_each(|(g, o)| {
        let mut xg = [0.0; 3];
        let mut rest = g;
        for x in xg.iter_mut().take(dim) {
            *x = ((rest % ng) as f64 + 0.5) * h;
            rest /= ng;
        }
        let cg = cell_of(&xg);
        let mut cc = [0i64; 3];
        let mut r = cg;
        for c in cc.iter_mut().take(dim) {
            *c = (r % nc) as i64;
            r /= nc;
        }
        // Moments: M = Σ W p pᵀ, b = Σ W p u (p = [1, x_j − x_g]); Shepard uses M[0][0], b[0].
        let mut m = [[0.0f64; 4]; 4];
        let mut b = [[0.0f64; 3]; 4];
        let mut sph = [0.0f64; 3];
        let range = |d: usize| if d < dim { -reach..=reach } else { 0..=0 };
        let mut seen = Vec::with_capacity(27);
        for dz in range(2) {
            for dy in range(1) {
                for dx in range(0) {
                    let off = [dx, dy, dz];
                    let mut c = 0usize;
                    for d in (0..dim).rev() {
                        c = c * nc + (cc[d] + off[d]).rem_euclid(nc as i64) as usize;
                    }
                    if seen.contains(&c) {
                        continue;
                    }
                    seen.push(c);
                    for &j in &order[start[c]..start[c + 1]] {
                        let mut p = [1.0, 0.0, 0.0, 0.0];
                        let mut r2 = 0.0;
                        for d in 0..dim {
                            let mut v = pos[j][d] - xg[d];
                            v -= box_len * (v / box_len).round();
                            p[d + 1] = v;
                            r2 += v * v;
                        }
                        if r2 >= support * support {
                            continue;
                        }
                        let w = kernel.eval(r2.sqrt()).0;
                        for a in 0..=dim {
                            for bb in 0..=dim {
                                m[a][bb] += w * p[a] * p[bb];
                            }
                            for c in 0..dim {
                                b[a][c] += w * p[a] * vals[j][c];
                            }
                        }
                        for c in 0..dim {
                            sph[c] += vol[j] * w * vals[j][c];
                        }
                    }
                }
            }
        }
        point_value(method, dim, &m, &b, &sph, o);
    });
    out
}

/// Solves `M x = B` (n ≤ 4, three right-hand sides) by Gaussian elimination with partial
/// pivoting; None if singular.
fn solve(m: &[[f64; 4]; 4], b: &[[f64; 3]; 4], n: usize) -> Option<[[f64; 3]; 4]> {
    let mut a = *m;
    let mut x = *b;
    let scale = (0..n).map(|i| a[i][i].abs()).fold(0.0, f64::max);
    for col in 0..n {
        let piv = (col..n).max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs()))?;
        if a[piv][col].abs() <= 1e-12 * scale {
            return None;
        }
        a.swap(col, piv);
        x.swap(col, piv);
        for r in 0..n {
            if r != col {
                let f = a[r][col] / a[col][col];
                for c in col..n {
                    a[r][c] -= f * a[col][c];
                }
                for c in 0..3 {
                    x[r][c] -= f * x[col][c];
                }
            }
        }
    }
    for r in 0..n {
        for c in 0..3 {
            x[r][c] /= a[r][r];
        }
    }
    Some(x)
}

/// Shell-summed spectrum of a gridded vector field (`dim` components per point, x fastest).
/// Returns `E[k]` for integer k = 0 … ⌈√d ng/2⌉.
pub fn spectrum(dim: usize, ng: usize, field: &[f64]) -> Vec<f64> {
    let npts = ng.pow(dim as u32);
    let mut planner = FftPlanner::<f64>::new();
    let fft = planner.plan_fft_forward(ng);
    let kmax = ((dim as f64).sqrt() * ng as f64 / 2.0).ceil() as usize + 1;
    let mut e = vec![0.0; kmax + 1];
    let norm = 1.0 / npts as f64;
    for comp in 0..dim {
        let mut data: Vec<Complex<f64>> = (0..npts)
            .map(|g| Complex::new(field[g * dim + comp], 0.0))
            .collect();
        // FFT along each axis in turn: stride ng^axis.
        for axis in 0..dim {
            let stride = ng.pow(axis as u32);
            let mut line = vec![Complex::new(0.0, 0.0); ng];
            for base in 0..npts {
                // `base` is the first point of a line along `axis` if its coordinate there is 0.
                if (base / stride) % ng != 0 {
                    continue;
                }
                for k in 0..ng {
                    line[k] = data[base + k * stride];
                }
                fft.process(&mut line);
                for k in 0..ng {
                    data[base + k * stride] = line[k];
                }
            }
        }
        for (g, c) in data.iter().enumerate() {
            let mut k2 = 0.0;
            let mut rest = g;
            for _ in 0..dim {
                let n = rest % ng;
                rest /= ng;
                let kn = if n <= ng / 2 {
                    n as f64
                } else {
                    n as f64 - ng as f64
                };
                k2 += kn * kn;
            }
            let shell = (k2.sqrt() + 0.5).floor() as usize;
            e[shell.min(kmax)] += 0.5 * c.norm_sqr() * norm * norm;
        }
    }
    e
}

/// Least-squares slope of log E against log k over integer k in [k_min, k_max] (E > 0 only).
pub fn slope(e: &[f64], k_min: usize, k_max: usize) -> Option<f64> {
    let pts: Vec<(f64, f64)> = (k_min.max(1)..=k_max.min(e.len() - 1))
        .filter(|&k| e[k] > 0.0)
        .map(|k| ((k as f64).ln(), e[k].ln()))
        .collect();
    if pts.len() < 2 {
        return None;
    }
    let x: Vec<f64> = pts.iter().map(|p| p.0).collect();
    let y: Vec<f64> = pts.iter().map(|p| p.1).collect();
    Some(crate::analysis::slope(&x, &y))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use std::f64::consts::TAU;

    /// Grid field of PHYSICS §4.5's validation family: u_x = −Σ_i i^{−γ} cos(2πix) sin(2πiy) (2D),
    /// which puts energy ∝ i^{−2γ} at |k| = i√2; in 3D the analogous TGV-like sum.
    fn synthetic(dim: usize, ng: usize, gamma: f64, modes: usize) -> Vec<f64> {
        let npts = ng.pow(dim as u32);
        let mut f = vec![0.0; npts * dim];
        for g in 0..npts {
            let mut x = [0.0; 3];
            let mut r = g;
            for xx in x.iter_mut().take(dim) {
                *xx = (r % ng) as f64 / ng as f64;
                r /= ng;
            }
            for i in 1..=modes {
                let a = (i as f64).powf(-gamma);
                let k = TAU * i as f64;
                if dim == 2 {
                    f[g * 2] += -a * (k * x[0]).cos() * (k * x[1]).sin();
                    f[g * 2 + 1] += a * (k * x[0]).sin() * (k * x[1]).cos();
                } else {
                    f[g * 3] += a * (k * x[0]).sin() * (k * x[1]).cos() * (k * x[2]).cos();
                    f[g * 3 + 1] += -a * (k * x[0]).cos() * (k * x[1]).sin() * (k * x[2]).cos();
                }
            }
        }
        f
    }

    fn mean_energy(dim: usize, f: &[f64]) -> f64 {
        f.iter().map(|v| 0.5 * v * v).sum::<f64>() / (f.len() / dim) as f64
    }

    #[test]
    fn parseval_holds_to_round_off() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for (dim, ng) in [(2usize, 32usize), (3, 12)] {
            let f: Vec<f64> = (0..ng.pow(dim as u32) * dim)
                .map(|_| rng.random::<f64>() - 0.5)
                .collect();
            let e = spectrum(dim, ng, &f);
            let total: f64 = e.iter().sum();
            let direct = mean_energy(dim, &f);
            assert!(
                (total / direct - 1.0).abs() < 1e-12,
                "{dim}D: Σ E = {total} vs ⟨½|u|²⟩ = {direct}"
            );
        }
    }

    /// Energy ∝ i^{−2γ} at k = i√d: the fitted slope over k is −2γ within 0.15 (shell rounding).
    #[test]
    fn synthetic_field_gives_its_slope_in_2d_and_3d() {
        for (dim, ng, modes) in [(2usize, 128usize, 20usize), (3, 64, 12)] {
            let gamma = 1.5;
            let f = synthetic(dim, ng, gamma, modes);
            let e = spectrum(dim, ng, &f);
            // Sample at the shells that hold the modes.
            let (mut x, mut y) = (Vec::new(), Vec::new());
            for i in 3..=modes {
                let k = ((i as f64) * (dim as f64).sqrt() + 0.5).floor() as usize;
                x.push((k as f64).ln());
                y.push(e[k].ln());
            }
            let s = crate::analysis::slope(&x, &y);
            assert!(
                (s + 2.0 * gamma).abs() < 0.15,
                "{dim}D slope {s}, expected {}",
                -2.0 * gamma
            );
        }
    }

    /// White noise has equal energy per mode, and modes per shell ∝ k in 2D: slope +1 (±0.1).
    #[test]
    fn white_noise_gives_plus_one_in_2d() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let ng = 256;
        let f: Vec<f64> = (0..ng * ng * 2)
            .map(|_| rng.random::<f64>() - 0.5)
            .collect();
        let e = spectrum(2, ng, &f);
        let s = slope(&e, 8, ng / 2 - 1).unwrap();
        assert!((s - 1.0).abs() < 0.1, "slope {s}");
    }

    /// MLS reproduces a linear field exactly on a disordered particle set; Shepard does not.
    #[test]
    fn mls_interpolation_is_exact_for_linear_fields() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let n1 = 24;
        let l = 1.0;
        let dx = l / n1 as f64;
        let kernel = Kernel::new(crate::kernel::KernelKind::Quintic, 2, dx);
        let mut pos = Vec::new();
        for k in 0..n1 * n1 {
            let x = ((k % n1) as f64 + 0.5 + 0.3 * (rng.random::<f64>() - 0.5)) * dx;
            let y = ((k / n1) as f64 + 0.5 + 0.3 * (rng.random::<f64>() - 0.5)) * dx;
            pos.push([x, y, 0.0]);
        }
        // A linear field away from the periodic seam: u = (0.3 + 0.2 x, -0.1 y) evaluated with the
        // minimum-image offset is linear around every grid point in the interior.
        let vals: Vec<[f64; 3]> = pos
            .iter()
            .map(|p| [0.3 + 0.2 * p[0], -0.1 * p[1], 0.0])
            .collect();
        let vol = vec![dx * dx; pos.len()];
        let g = to_grid(2, l, 16, &pos, &vals, &vol, &kernel, Interpolation::Mls);
        let h = l / 16.0;
        let mut worst: f64 = 0.0;
        for iy in 3..13 {
            for ix in 3..13 {
                let (x, y) = ((ix as f64 + 0.5) * h, (iy as f64 + 0.5) * h);
                let k = (iy * 16 + ix) * 2;
                worst = worst
                    .max((g[k] - (0.3 + 0.2 * x)).abs())
                    .max((g[k + 1] + 0.1 * y).abs());
            }
        }
        assert!(worst < 1e-12, "MLS error {worst}");
    }
}
