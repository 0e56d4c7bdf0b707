//! Dimension-generic vector and matrix operations.
//!
//! Closures are written once, generic over [`Dim`], and the export macro monomorphises them for
//! 2D ([`D2`]) and 3D ([`D3`]). A 2D scene therefore runs 2D code: it never pays for a third
//! component. The vector and matrix types are glam's `DVec2`/`DVec3` and `DMat2`/`DMat3`
//! (f64, column-major matrices), so closure code reads like the equations.

use bytemuck::Pod;
use glam::{DMat2, DMat3, DVec2, DVec3};
use std::fmt::Debug;
use std::ops::{Add, AddAssign, Mul, Neg, Sub, SubAssign};

/// A spatial dimension: 2 or 3.
pub trait Dim: Copy + Send + Sync + Debug + 'static {
    /// Number of components of a vector.
    const D: usize;
    /// The vector type (`DVec2` or `DVec3`).
    type V: Vector<M = Self::M>;
    /// The matrix type (`DMat2` or `DMat3`), column-major, `M[(a, b)] = col(b)[a]`.
    type M: Matrix<V = Self::V>;
}

/// Two dimensions.
#[derive(Clone, Copy, Debug)]
pub struct D2;
/// Three dimensions.
#[derive(Clone, Copy, Debug)]
pub struct D3;

impl Dim for D2 {
    const D: usize = 2;
    type V = DVec2;
    type M = DMat2;
}
impl Dim for D3 {
    const D: usize = 3;
    type V = DVec3;
    type M = DMat3;
}

/// Operations a closure needs on a vector, implemented for `DVec2` and `DVec3`.
pub trait Vector:
    Copy
    + Default
    + Debug
    + PartialEq
    + Pod
    + Send
    + Sync
    + Add<Output = Self>
    + Sub<Output = Self>
    + Neg<Output = Self>
    + Mul<f64, Output = Self>
    + AddAssign
    + SubAssign
{
    /// The matching square matrix type.
    type M: Matrix<V = Self>;
    /// The zero vector.
    const ZERO: Self;
    /// Number of components.
    const N: usize;
    /// Scalar product.
    fn dot_(self, o: Self) -> f64;
    /// Squared Euclidean length.
    fn norm2(self) -> f64 {
        self.dot_(self)
    }
    /// Euclidean length.
    fn norm(self) -> f64 {
        self.norm2().sqrt()
    }
    /// Component `k`.
    fn get(self, k: usize) -> f64;
    /// Sets component `k`.
    fn set(&mut self, k: usize, x: f64);
    /// Outer product `(a ⊗ b)_{αβ} = a_α b_β`.
    fn outer(self, b: Self) -> Self::M;
    /// Reads the first `N` values of a slice.
    fn from_slice_(s: &[f64]) -> Self;
    /// True if every component is finite.
    fn finite(self) -> bool;
}

/// Operations a closure needs on a square matrix, implemented for `DMat2` and `DMat3`.
pub trait Matrix:
    Copy
    + Default
    + Debug
    + Pod
    + Send
    + Sync
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<f64, Output = Self>
    + AddAssign
{
    /// The matching vector type.
    type V: Vector<M = Self>;
    /// The zero matrix.
    const ZERO_M: Self;
    /// The identity.
    const EYE: Self;
    /// `M · v`, i.e. `Σ_β M_αβ v_β`.
    fn apply(&self, v: Self::V) -> Self::V;
    /// Entry `M_ab` (row a, column b).
    fn at(&self, a: usize, b: usize) -> f64;
    /// Transpose.
    fn tr(&self) -> Self;
    /// Double contraction `A:B = Σ A_ab B_ab`.
    fn ddot(&self, o: &Self) -> f64;
    /// Trace.
    fn trace_(&self) -> f64;
    /// Determinant.
    fn det(&self) -> f64;
    /// Inverse (caller checks the determinant).
    fn inv(&self) -> Self;
    /// Matrix product `self · o`.
    fn matmul(&self, o: &Self) -> Self;
    /// The matrix with entries `M_ab = f(a, b)`.
    fn from_fn<F: Fn(usize, usize) -> f64>(f: F) -> Self;
    /// Symmetric part `½(M + Mᵀ)`.
    fn sym(&self) -> Self {
        (*self + self.tr()) * 0.5
    }
}

impl Vector for DVec2 {
    type M = DMat2;
    const ZERO: Self = DVec2::ZERO;
    const N: usize = 2;
    #[inline(always)]
    fn dot_(self, o: Self) -> f64 {
        self.dot(o)
    }
    #[inline(always)]
    fn get(self, k: usize) -> f64 {
        self[k]
    }
    #[inline(always)]
    fn set(&mut self, k: usize, x: f64) {
        self[k] = x
    }
    #[inline(always)]
    fn outer(self, b: Self) -> DMat2 {
        DMat2::from_cols(self * b.x, self * b.y)
    }
    #[inline(always)]
    fn from_slice_(s: &[f64]) -> Self {
        DVec2::new(s[0], s[1])
    }
    #[inline(always)]
    fn finite(self) -> bool {
        self.is_finite()
    }
}

impl Vector for DVec3 {
    type M = DMat3;
    const ZERO: Self = DVec3::ZERO;
    const N: usize = 3;
    #[inline(always)]
    fn dot_(self, o: Self) -> f64 {
        self.dot(o)
    }
    #[inline(always)]
    fn get(self, k: usize) -> f64 {
        self[k]
    }
    #[inline(always)]
    fn set(&mut self, k: usize, x: f64) {
        self[k] = x
    }
    #[inline(always)]
    fn outer(self, b: Self) -> DMat3 {
        DMat3::from_cols(self * b.x, self * b.y, self * b.z)
    }
    #[inline(always)]
    fn from_slice_(s: &[f64]) -> Self {
        DVec3::new(s[0], s[1], s[2])
    }
    #[inline(always)]
    fn finite(self) -> bool {
        self.is_finite()
    }
}

macro_rules! impl_matrix {
    ($m:ty, $v:ty, $n:expr) => {
        impl Matrix for $m {
            type V = $v;
            const ZERO_M: Self = <$m>::ZERO;
            const EYE: Self = <$m>::IDENTITY;
            #[inline(always)]
            fn apply(&self, v: $v) -> $v {
                *self * v
            }
            #[inline(always)]
            fn at(&self, a: usize, b: usize) -> f64 {
                self.col(b)[a]
            }
            #[inline(always)]
            fn tr(&self) -> Self {
                self.transpose()
            }
            #[inline(always)]
            fn ddot(&self, o: &Self) -> f64 {
                let mut s = 0.0;
                for b in 0..$n {
                    s += self.col(b).dot(o.col(b));
                }
                s
            }
            #[inline(always)]
            fn trace_(&self) -> f64 {
                let mut s = 0.0;
                for a in 0..$n {
                    s += self.col(a)[a];
                }
                s
            }
            #[inline(always)]
            fn det(&self) -> f64 {
                self.determinant()
            }
            #[inline(always)]
            fn inv(&self) -> Self {
                self.inverse()
            }
            #[inline(always)]
            fn matmul(&self, o: &Self) -> Self {
                *self * *o
            }
            #[inline(always)]
            fn from_fn<F: Fn(usize, usize) -> f64>(f: F) -> Self {
                let mut m = <$m>::ZERO;
                for b in 0..$n {
                    for a in 0..$n {
                        m.col_mut(b)[a] = f(a, b);
                    }
                }
                m
            }
        }
    };
}
impl_matrix!(DMat2, DVec2, 2);
impl_matrix!(DMat3, DVec3, 3);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn outer_and_apply_follow_index_convention() {
        let a = DVec3::new(1.0, 2.0, 3.0);
        let b = DVec3::new(-1.0, 0.5, 4.0);
        let m = a.outer(b);
        for i in 0..3 {
            for j in 0..3 {
                assert_eq!(m.at(i, j), a[i] * b[j]);
            }
        }
        // (a ⊗ b) · c = a (b · c).
        let c = DVec3::new(0.3, -0.7, 1.1);
        let lhs = m.apply(c);
        let rhs = a * b.dot(c);
        assert!((lhs - rhs).length() < 1e-14);
        assert!((m.ddot(&DMat3::IDENTITY) - a.dot(b)).abs() < 1e-14);
    }
}
