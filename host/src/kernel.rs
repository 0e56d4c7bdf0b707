//! SPH kernels: the only place a kernel is evaluated.
//!
//! `W(r, h) = σ_d / h^d · f(q)`, `q = r/h`. The host stores, per pair, `W` and
//! `F = (1/r) dW/dr = σ_d / h^(d+2) · f'(q)/q`, so `∇_i W_ij = F x_ij`.

use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// The kernel families shipped.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum KernelKind {
    /// Cubic B-spline (Monaghan & Lattanzio 1985), support 2h.
    Cubic,
    /// Quintic spline (Morris 1997), support 3h.
    Quintic,
    /// Wendland C2 (Wendland 1995; Dehnen & Aly 2012), support 2h.
    #[serde(rename = "wendland_c2")]
    WendlandC2,
    /// Wendland C4, support 2h.
    #[serde(rename = "wendland_c4")]
    WendlandC4,
}

impl KernelKind {
    /// Support radius in units of h.
    pub fn q_max(self) -> f64 {
        match self {
            KernelKind::Quintic => 3.0,
            _ => 2.0,
        }
    }
}

/// A kernel bound to a dimension and a smoothing length.
#[derive(Clone, Copy, Debug)]
pub struct Kernel {
    /// Family.
    pub kind: KernelKind,
    /// Smoothing length (m).
    pub h: f64,
    /// Support radius (m).
    pub support: f64,
    inv_h: f64,
    w_fac: f64,
    f_fac: f64,
}

impl Kernel {
    /// Kernel of family `kind` in `dim` dimensions with smoothing length `h`.
    pub fn new(kind: KernelKind, dim: usize, h: f64) -> Kernel {
        let sigma = match (kind, dim) {
            (KernelKind::Cubic, 2) => 10.0 / (7.0 * PI),
            (KernelKind::Cubic, _) => 1.0 / PI,
            (KernelKind::Quintic, 2) => 7.0 / (478.0 * PI),
            (KernelKind::Quintic, _) => 1.0 / (120.0 * PI),
            (KernelKind::WendlandC2, 2) => 7.0 / (4.0 * PI),
            (KernelKind::WendlandC2, _) => 21.0 / (16.0 * PI),
            (KernelKind::WendlandC4, 2) => 9.0 / (4.0 * PI),
            (KernelKind::WendlandC4, _) => 495.0 / (256.0 * PI),
        };
        let hd = h.powi(dim as i32);
        Kernel {
            kind,
            h,
            support: kind.q_max() * h,
            inv_h: 1.0 / h,
            w_fac: sigma / hd,
            f_fac: sigma / (hd * h * h),
        }
    }

    /// `[1/h, W's factor, F's factor]` of the quintic spline (`None` for another family): what
    /// a pass needs to evaluate [`Kernel::eval`]'s quintic operations in its own SIMD code.
    pub fn quintic_consts(&self) -> Option<[f64; 3]> {
        (self.kind == KernelKind::Quintic).then_some([self.inv_h, self.w_fac, self.f_fac])
    }

    /// `(W, F)` at distance `r` (`F = (1/r) dW/dr`; defined for r > 0).
    #[inline(always)]
    pub fn eval(&self, r: f64) -> (f64, f64) {
        let (w, f) = self.eval_lanes([r]);
        (w[0], f[0])
    }

    /// [`Kernel::eval`] at `L` distances at once, the same operations lane by lane (so the same
    /// bits as `L` scalar calls): written branch-free so that the compiler packs the lanes into
    /// SIMD registers, where one `sqrtpd`/`divpd` does the work of two or four scalar ones (the
    /// divider, not the multipliers, bounds the geometry pass: `perf annotate` on the 2D default
    /// case puts a quarter of that pass's samples behind its one division).
    #[inline(always)]
    pub fn eval_lanes<const L: usize>(&self, r: [f64; L]) -> ([f64; L], [f64; L]) {
        let q = r.map(|r| r * self.inv_h);
        let (mut f, mut dfq) = ([0.0; L], [0.0; L]);
        match self.kind {
            KernelKind::Cubic => {
                for l in 0..L {
                    (f[l], dfq[l]) = cubic(q[l]);
                }
            }
            KernelKind::Quintic => {
                for l in 0..L {
                    // f = (3-q)^5 - 6(2-q)^5 + 15(1-q)^5, each term only where positive.
                    let q = q[l];
                    let a = (3.0 - q).max(0.0);
                    let b = (2.0 - q).max(0.0);
                    let c = (1.0 - q).max(0.0);
                    let (a2, b2, c2) = (a * a, b * b, c * c);
                    let (a4, b4, c4) = (a2 * a2, b2 * b2, c2 * c2);
                    f[l] = a4 * a - 6.0 * b4 * b + 15.0 * c4 * c;
                    dfq[l] = -5.0 * (a4 - 6.0 * b4 + 15.0 * c4) / q;
                }
            }
            KernelKind::WendlandC2 => {
                for l in 0..L {
                    let q = q[l];
                    let a = 1.0 - 0.5 * q;
                    let a3 = a * a * a;
                    // d/dq[(1-q/2)^4 (2q+1)] = -5 q (1-q/2)^3.
                    let inside = q < 2.0;
                    f[l] = if inside {
                        a3 * a * (2.0 * q + 1.0)
                    } else {
                        0.0
                    };
                    dfq[l] = if inside { -5.0 * a3 } else { 0.0 };
                }
            }
            KernelKind::WendlandC4 => {
                for l in 0..L {
                    let q = q[l];
                    let a = 1.0 - 0.5 * q;
                    let a2 = a * a;
                    let a5 = a2 * a2 * a;
                    // d/dq[(1-q/2)^6 (35/12 q² + 3q + 1)] = -(14/3) q (1-q/2)^5 (1 + 2.5 q).
                    let inside = q < 2.0;
                    let w = a5 * a * (35.0 / 12.0 * q * q + 3.0 * q + 1.0);
                    let d = -(14.0 / 3.0) * a5 * (1.0 + 2.5 * q);
                    f[l] = if inside { w } else { 0.0 };
                    dfq[l] = if inside { d } else { 0.0 };
                }
            }
        }
        (f.map(|f| self.w_fac * f), dfq.map(|d| self.f_fac * d))
    }

    /// `W(0)`, the self contribution.
    pub fn w0(&self) -> f64 {
        match self.kind {
            KernelKind::Cubic => self.w_fac,
            KernelKind::Quintic => self.w_fac * (243.0 - 6.0 * 32.0 + 15.0),
            _ => self.w_fac,
        }
    }
}

/// The cubic spline's `(f, f'/q)` (branches: its lanes are evaluated one by one).
#[inline(always)]
fn cubic(q: f64) -> (f64, f64) {
    if q < 1.0 {
        (1.0 - 1.5 * q * q + 0.75 * q * q * q, -3.0 + 2.25 * q)
    } else if q < 2.0 {
        let a = 2.0 - q;
        (0.25 * a * a * a, -0.75 * a * a / q)
    } else {
        (0.0, 0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const KINDS: [KernelKind; 4] = [
        KernelKind::Cubic,
        KernelKind::Quintic,
        KernelKind::WendlandC2,
        KernelKind::WendlandC4,
    ];

    /// ∫W dV by the midpoint rule in r (radially symmetric), and the first moment of F
    /// (∫ r F · r dV = −d ∫ W dV by parts, a consistency check of the gradient).
    fn moments(k: &Kernel, dim: usize) -> (f64, f64) {
        let n = 20000;
        let dr = k.support / n as f64;
        let (mut s0, mut s1) = (0.0, 0.0);
        for i in 0..n {
            let r = (i as f64 + 0.5) * dr;
            let shell = if dim == 2 {
                2.0 * PI * r
            } else {
                4.0 * PI * r * r
            };
            let (w, f) = k.eval(r);
            s0 += w * shell * dr;
            s1 += f * r * r * shell * dr;
        }
        (s0, s1)
    }

    #[test]
    fn kernels_integrate_to_one_and_gradients_are_consistent() {
        for kind in KINDS {
            for dim in [2, 3] {
                let k = Kernel::new(kind, dim, 0.37);
                let (s0, s1) = moments(&k, dim);
                assert!(
                    (s0 - 1.0).abs() < 1e-6,
                    "{kind:?} {dim}D integrates to {s0}"
                );
                // ∫ x·∇W dV = −d ∫ W dV = −d.
                assert!(
                    (s1 + dim as f64).abs() < 1e-5,
                    "{kind:?} {dim}D: ∫x·∇W = {s1}"
                );
            }
        }
    }

    #[test]
    fn derivative_matches_finite_difference_and_self_value() {
        for kind in KINDS {
            let k = Kernel::new(kind, 3, 1.0);
            for i in 1..60 {
                let r = i as f64 * k.support / 60.0;
                let e = 1e-6;
                let dw = (k.eval(r + e).0 - k.eval(r - e).0) / (2.0 * e);
                let f = k.eval(r).1;
                assert!(
                    (f * r - dw).abs() < 1e-6 * (1.0 + dw.abs()),
                    "{kind:?} r={r}: {} vs {dw}",
                    f * r
                );
            }
            assert!((k.w0() - k.eval(1e-12).0).abs() < 1e-9 * k.w0());
            assert_eq!(k.eval(k.support * 1.0001), (0.0, 0.0));
        }
    }
}
