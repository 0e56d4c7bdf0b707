//! The f64 vector operations the force lanes use, for AVX2's four lanes (`__m256d`) and
//! AVX-512's eight (`__m512d`), so that the pair terms ([`super::lanes::pair_terms`]) and the
//! quintic ([`super::lanes::quintic`]) are written once for both widths.
//!
//! Every operation is the IEEE one lane by lane (no FMA), so a lane's result is the scalar
//! loop's whatever the width. The methods carry no target features of their own: they inline
//! into the loops that have them (`rows4`: AVX2, `rows8`: AVX-512F), as the intrinsics do.

use core::arch::x86_64::*;

/// An f64 vector of `LANES` lanes.
pub(crate) trait Lane: Copy {
    /// Which lanes an update applies to (eight bits for `__m512d`; `()` for `__m256d`,
    /// whose loops run only while every lane has an entry).
    type Mask: Copy;
    unsafe fn splat(x: f64) -> Self;
    /// `LANES` values from `p` (unaligned).
    unsafe fn loadu(p: *const f64) -> Self;
    unsafe fn add(self, b: Self) -> Self;
    unsafe fn sub(self, b: Self) -> Self;
    unsafe fn mul(self, b: Self) -> Self;
    unsafe fn div(self, b: Self) -> Self;
    /// maxpd's: `b` where either is NaN.
    unsafe fn max(self, b: Self) -> Self;
    /// `−self` (the sign bit flipped, as the scalar negation).
    unsafe fn neg(self) -> Self;
    /// `self + b` in the lanes of `m`, `self` in the others.
    unsafe fn add_in(self, b: Self, m: Self::Mask) -> Self;
}

impl Lane for __m256d {
    type Mask = ();
    #[inline(always)]
    unsafe fn splat(x: f64) -> Self {
        _mm256_set1_pd(x)
    }
    #[inline(always)]
    unsafe fn loadu(p: *const f64) -> Self {
        _mm256_loadu_pd(p)
    }
    #[inline(always)]
    unsafe fn add(self, b: Self) -> Self {
        _mm256_add_pd(self, b)
    }
    #[inline(always)]
    unsafe fn sub(self, b: Self) -> Self {
        _mm256_sub_pd(self, b)
    }
    #[inline(always)]
    unsafe fn mul(self, b: Self) -> Self {
        _mm256_mul_pd(self, b)
    }
    #[inline(always)]
    unsafe fn div(self, b: Self) -> Self {
        _mm256_div_pd(self, b)
    }
    #[inline(always)]
    unsafe fn max(self, b: Self) -> Self {
        _mm256_max_pd(self, b)
    }
    #[inline(always)]
    unsafe fn neg(self) -> Self {
        _mm256_xor_pd(self, _mm256_set1_pd(-0.0))
    }
    #[inline(always)]
    unsafe fn add_in(self, b: Self, _m: ()) -> Self {
        _mm256_add_pd(self, b)
    }
}

impl Lane for __m512d {
    type Mask = __mmask8;
    #[inline(always)]
    unsafe fn splat(x: f64) -> Self {
        _mm512_set1_pd(x)
    }
    #[inline(always)]
    unsafe fn loadu(p: *const f64) -> Self {
        _mm512_loadu_pd(p)
    }
    #[inline(always)]
    unsafe fn add(self, b: Self) -> Self {
        _mm512_add_pd(self, b)
    }
    #[inline(always)]
    unsafe fn sub(self, b: Self) -> Self {
        _mm512_sub_pd(self, b)
    }
    #[inline(always)]
    unsafe fn mul(self, b: Self) -> Self {
        _mm512_mul_pd(self, b)
    }
    #[inline(always)]
    unsafe fn div(self, b: Self) -> Self {
        _mm512_div_pd(self, b)
    }
    #[inline(always)]
    unsafe fn max(self, b: Self) -> Self {
        _mm512_max_pd(self, b)
    }
    #[inline(always)]
    unsafe fn neg(self) -> Self {
        // AVX-512F has no f64 xor (that is AVX-512DQ): flip the sign bit as integers.
        let sign = _mm512_set1_epi64(i64::MIN);
        _mm512_castsi512_pd(_mm512_xor_si512(_mm512_castpd_si512(self), sign))
    }
    #[inline(always)]
    unsafe fn add_in(self, b: Self, m: __mmask8) -> Self {
        _mm512_mask_add_pd(self, m, self, b)
    }
}
