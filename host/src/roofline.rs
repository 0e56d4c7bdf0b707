//! A simple roofline for `tsph bench`: what this CPU can stream and compute on the bench's
//! threads, and the least time each pass of the default scheme could take per pair by the
//! bytes it moves, the flops it does and the divisions and square roots it needs.
//!
//! The machine side is measured here (a STREAM-like triad at three array sizes, independent
//! multiply–add chains, independent square roots and divisions). The pass side is a count, by
//! hand, of the operations in the source (`neighbours/geometry.rs`, `physics::derived`,
//! `physics::forces`) for the default scheme (continuity, δ-SPH with the renormalised ∇ρ,
//! Morris viscosity, shifting; no artificial viscosity); `pass_model` says where each count
//! comes from. Gathered neighbour values (positions, ρ_j, m_j, u_j, ∇ρ_j) are taken as cache
//! hits: particles are sorted by cell, so a particle's neighbours were read by its predecessor.

use rayon::prelude::*;
use std::hint::black_box;
use std::time::Instant;

/// What the machine did on the bench's threads.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Machine {
    /// Triad bandwidth (bytes/s; 24 B per element: two reads, one write) with all arrays
    /// together 1 MiB (in the cores' L2), 64 MiB, and 1536 MiB (beyond the last-level cache).
    pub bandwidth_small: f64,
    /// As above, 64 MiB.
    pub bandwidth_medium: f64,
    /// As above, 1536 MiB.
    pub bandwidth_large: f64,
    /// Last-level cache as the OS reports it (bytes; 0 if unknown).
    pub llc_bytes: usize,
    /// Double-precision flops/s of independent multiply–add chains with the instruction set
    /// the pair passes run with (`tsph::simd()`: four-lane AVX2, else two-lane SSE2); the pair
    /// loops are mostly scalar (their loads are gathers), so `1/lanes` of it is their ceiling.
    pub flops: f64,
    /// f64 lanes per SIMD operation at that rate (4 with AVX2, 2 with SSE2).
    pub lanes: f64,
    /// Square roots or divisions per second, independent, in the same instruction set.
    pub divsqrt: f64,
    /// [`Machine::flops`] in AVX-512's eight lanes, where the CPU has AVX-512F (else 0): the
    /// 3D force loop's flop rate where it runs eight lanes (`physics/lanes8.rs`, `simd`
    /// `avx512+lanes8`); the other passes run four.
    pub flops_avx512: f64,
}

/// The first CPU's caches from Linux sysfs, index by index: (level, type as sysfs names it,
/// `Data`, `Instruction` or `Unified`, bytes); empty where sysfs does not say.
pub(crate) fn caches() -> Vec<(u32, String, usize)> {
    let dir = std::path::Path::new("/sys/devices/system/cpu/cpu0/cache");
    let read = |k: usize, f: &str| {
        std::fs::read_to_string(dir.join(format!("index{k}")).join(f))
            .ok()
            .map(|s| s.trim().to_string())
    };
    let bytes = |t: &str| {
        let (num, mul) = match t.strip_suffix('K') {
            Some(k) => (k, 1 << 10),
            None => match t.strip_suffix('M') {
                Some(m) => (m, 1 << 20),
                None => (t, 1),
            },
        };
        num.parse::<usize>().ok().map(|v| v * mul)
    };
    (0..8)
        .filter_map(|k| {
            let level = read(k, "level")?.parse().ok()?;
            Some((level, read(k, "type")?, bytes(&read(k, "size")?)?))
        })
        .collect()
}

fn llc_bytes() -> usize {
    caches()
        .into_iter()
        .filter(|(level, kind, _)| *level == 3 && kind != "Instruction")
        .map(|(_, _, b)| b)
        .next()
        .unwrap_or(0)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Triad `a = b + s c` over arrays of `total_bytes` together, in parallel chunks.
fn triad(total_bytes: usize) -> f64 {
    let n = total_bytes / 24;
    let b = vec![1.0f64; n];
    let c = vec![2.0f64; n];
    let mut a = vec![0.0f64; n];
    let reps = (4 * (1usize << 30) / total_bytes).clamp(3, 2000);
    let mut times = Vec::new();
    for _ in 0..5 {
        let t0 = Instant::now();
        for r in 0..reps {
            let s = black_box(0.5 + r as f64 * 1e-9);
            a.par_chunks_mut(1 << 14)
                .zip(b.par_chunks(1 << 14).zip(c.par_chunks(1 << 14)))
                .for_each(|(a, (b, c))| {
                    for ((x, y), z) in a.iter_mut().zip(b).zip(c) {
                        *x = y + s * z;
                    }
                });
        }
        times.push(t0.elapsed().as_secs_f64() / reps as f64);
        black_box(&a);
    }
    24.0 * n as f64 / median(times)
}

/// Independent chains per thread in [`flop_rate`] and [`divsqrt_rate`]: fourteen registers
/// in flight, all but two of the sixteen that AVX2 and SSE2 have (the other two hold the
/// constants). Fewer leave the pipes idle waiting on each chain's latency: the sixteen f64
/// chains (four AVX2 registers) that this measured until 2026-12-24 gave 32.4 Gflop/s on two
/// threads (`docs/results/bench/bench.json` as committed in b082217), fourteen registers 105.4
/// on the same host (as committed in 3e3ccd8).
const CHAINS: usize = 14;

/// A packed f64 register and the operations the rates time.
trait Packed: Copy {
    fn splat(x: f64) -> Self;
    fn add(self, b: Self) -> Self;
    fn mul(self, b: Self) -> Self;
    fn div(self, b: Self) -> Self;
    fn sqrt(self) -> Self;
    fn sum(self) -> f64;
}

/// The x86_64 registers, each operation one instruction. Only called from functions with the
/// register's target feature enabled ([`avx`], [`avx512`]; SSE2 is x86_64's baseline), into
/// which they inline.
#[cfg(target_arch = "x86_64")]
mod regs {
    use super::Packed;
    use core::arch::x86_64::*;

    macro_rules! packed {
        ($t:ty, $l:expr, $set:ident, $add:ident, $mul:ident, $div:ident, $sqrt:ident, $st:ident) => {
            // Safety: the callers run only where the instruction set was detected.
            impl Packed for $t {
                #[inline(always)]
                fn splat(x: f64) -> Self {
                    unsafe { $set(x) }
                }
                #[inline(always)]
                fn add(self, b: Self) -> Self {
                    unsafe { $add(self, b) }
                }
                #[inline(always)]
                fn mul(self, b: Self) -> Self {
                    unsafe { $mul(self, b) }
                }
                #[inline(always)]
                fn div(self, b: Self) -> Self {
                    unsafe { $div(self, b) }
                }
                #[inline(always)]
                fn sqrt(self) -> Self {
                    unsafe { $sqrt(self) }
                }
                #[inline(always)]
                fn sum(self) -> f64 {
                    let mut o = [0.0; $l];
                    unsafe { $st(o.as_mut_ptr(), self) };
                    o.iter().sum()
                }
            }
        };
    }
    packed!(
        __m128d,
        2,
        _mm_set1_pd,
        _mm_add_pd,
        _mm_mul_pd,
        _mm_div_pd,
        _mm_sqrt_pd,
        _mm_storeu_pd
    );
    packed!(
        __m256d,
        4,
        _mm256_set1_pd,
        _mm256_add_pd,
        _mm256_mul_pd,
        _mm256_div_pd,
        _mm256_sqrt_pd,
        _mm256_storeu_pd
    );
    packed!(
        __m512d,
        8,
        _mm512_set1_pd,
        _mm512_add_pd,
        _mm512_mul_pd,
        _mm512_div_pd,
        _mm512_sqrt_pd,
        _mm512_storeu_pd
    );
}

impl Packed for f64 {
    fn splat(x: f64) -> Self {
        x
    }
    fn add(self, b: Self) -> Self {
        self + b
    }
    fn mul(self, b: Self) -> Self {
        self * b
    }
    fn div(self, b: Self) -> Self {
        self / b
    }
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
    fn sum(self) -> f64 {
        self
    }
}

/// `iters` turns of `x = x·a + b` on [`CHAINS`] registers (`DIV`: `x = √(x + b)` in the even
/// chains, `x = b/x` in the odd ones); returns their sum.
#[inline(always)]
fn chains<V: Packed, const DIV: bool>(iters: usize, seed: f64) -> f64 {
    let mut x = [V::splat(seed); CHAINS];
    for (k, v) in x.iter_mut().enumerate() {
        *v = V::splat(seed + k as f64 * 1e-3);
    }
    let a = V::splat(black_box(0.999_999));
    let b = V::splat(black_box(if DIV { 2.0 } else { 1e-7 }));
    for _ in 0..iters {
        for (k, v) in x.iter_mut().enumerate() {
            *v = match (DIV, k % 2) {
                (false, _) => v.mul(a).add(b),
                (true, 0) => v.add(b).sqrt(),
                (true, _) => b.div(*v),
            };
        }
    }
    x.iter().map(|v| v.sum()).sum()
}

/// [`chains`] in AVX's four lanes.
///
/// # Safety
/// AVX must be present.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn avx<const DIV: bool>(iters: usize, seed: f64) -> f64 {
    chains::<core::arch::x86_64::__m256d, DIV>(iters, seed)
}

/// [`chains`] in AVX-512's eight lanes.
///
/// # Safety
/// AVX-512F must be present.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn avx512<const DIV: bool>(iters: usize, seed: f64) -> f64 {
    chains::<core::arch::x86_64::__m512d, DIV>(iters, seed)
}

/// The lanes of the packed instruction set the pair passes run with (AVX2's four, SSE2's two,
/// elsewhere one).
fn pass_lanes() -> usize {
    if cfg!(target_arch = "x86_64") {
        if crate::simd() == "baseline" {
            2
        } else {
            4
        }
    } else {
        1
    }
}

/// Whether the CPU has AVX-512F.
fn has_avx512() -> bool {
    #[cfg(target_arch = "x86_64")]
    return std::arch::is_x86_feature_detected!("avx512f");
    #[cfg(not(target_arch = "x86_64"))]
    false
}

/// [`chains`] in the pair passes' packed instruction set ([`pass_lanes`]), or (`AVX512`) in
/// AVX-512's eight lanes, which only the 3D force loop uses (0 where the CPU lacks AVX-512F).
fn packed<const DIV: bool, const AVX512: bool>(iters: usize, seed: f64) -> f64 {
    #[cfg(target_arch = "x86_64")]
    // Safety: each runs only where its instruction set was detected (`pass_lanes` 4: AVX2).
    unsafe {
        if AVX512 {
            return if has_avx512() {
                avx512::<DIV>(iters, seed)
            } else {
                0.0
            };
        }
        match pass_lanes() {
            4 => avx::<DIV>(iters, seed),
            _ => chains::<core::arch::x86_64::__m128d, DIV>(iters, seed),
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    match AVX512 {
        true => 0.0,
        false => chains::<f64, DIV>(iters, seed),
    }
}

/// `f(iters, seed)` on each of the pool's threads: operations per second, `per` for each
/// chain, lane and turn.
fn rate(iters: usize, lanes: usize, per: f64, f: impl Fn(usize, f64) -> f64 + Sync) -> f64 {
    let threads = rayon::current_num_threads();
    let t0 = Instant::now();
    let s: f64 = (0..threads)
        .into_par_iter()
        .map(|t| f(iters, 1.0 + t as f64))
        .sum();
    black_box(s);
    (threads * iters * CHAINS * lanes) as f64 * per / t0.elapsed().as_secs_f64()
}

/// Flops/s of independent multiply–add chains (2 flops a turn), all threads, in the pair
/// passes' packed instruction set.
fn flop_rate() -> f64 {
    rate(20_000_000, pass_lanes(), 2.0, packed::<false, false>)
}

/// Square roots or divisions per second (independent, half of each), all threads, in the
/// pair passes' packed instruction set.
fn divsqrt_rate() -> f64 {
    rate(2_000_000, pass_lanes(), 1.0, packed::<true, false>)
}

/// [`flop_rate`] in AVX-512's eight lanes where the CPU has AVX-512F, else 0.
fn flop_rate_avx512() -> f64 {
    if has_avx512() {
        rate(20_000_000, 8, 2.0, packed::<false, true>)
    } else {
        0.0
    }
}

/// Measures the machine on the current rayon pool's threads (a few seconds).
pub fn machine() -> Machine {
    Machine {
        bandwidth_small: triad(1 << 20),
        bandwidth_medium: triad(64 << 20),
        bandwidth_large: triad(1536 << 20),
        llc_bytes: llc_bytes(),
        flops: flop_rate(),
        lanes: pass_lanes() as f64,
        divsqrt: divsqrt_rate(),
        flops_avx512: flop_rate_avx512(),
    }
}

impl Machine {
    /// The triad bandwidth that matches a working set of `bytes`.
    fn bandwidth_for(&self, bytes: f64) -> f64 {
        if bytes <= (4 << 20) as f64 {
            self.bandwidth_small
        } else if self.llc_bytes == 0 || bytes <= self.llc_bytes as f64 / 2.0 {
            self.bandwidth_medium
        } else {
            self.bandwidth_large
        }
    }
}

/// Operations of one pass per listed pair.
#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct PassModel {
    /// Bytes streamed from the pair arrays (read and written).
    pub bytes: f64,
    /// Flops (adds, multiplies, compares, max).
    pub flops: f64,
    /// Square roots and divisions.
    pub divsqrt: f64,
}

/// The default scheme's passes in dimension `d` per listed pair, `active` the fraction of
/// listed pairs within the support (the rest, the Verlet skin, only the geometry pass visits).
/// `geometry` is `bench::Row::geometry`: `indexed` (`sph.pair_geometry = "indexed"`), the
/// active list holds j, the image code, W and F, and the force loop recomputes x_ij and r (the
/// positions it reads, 8d B per particle, stay in cache and are not counted); `indices`, j and
/// the image code only, the force loop recomputing W and F too; else stored.
pub fn pass_model(d: usize, active: f64, geometry: &str) -> [(&'static str, PassModel); 3] {
    let stored = pair_bytes(d, geometry);
    let d = d as f64;
    // The force loop's x_ij, r² and √ when indexed; with the kernel's 29 flops and one
    // division (as the geometry pass's) when only the indices are kept.
    let (re_flops, re_sqrt) = match geometry {
        "indexed" => (4.0 * d - 1.0, 1.0),
        "indices" => (4.0 * d - 1.0 + 29.0, 2.0),
        _ => (0.0, 0.0),
    };
    [
        (
            // Every listed pair: read j and its image code (5 B); x_i − x_j − shift (2d),
            // |·|² (2d − 1), the compare (the write is branch-free: a skin pair's slot is
            // rewritten by the next pair). Then the active pairs only (`row_kernel`): √,
            // q = r/h, the quintic's three clamped powers and both sums (27), one division
            // (f'/q), the two prefactors (2).
            "geometry",
            PassModel {
                bytes: 5.0 + active * stored,
                flops: 4.0 * d + active * 29.0,
                divsqrt: 2.0 * active,
            },
        ),
        (
            // Active pairs: read them; V_j F x_ij (d + 1), M += (−x_ij) ⊗ (2d²), ∇ρ (2d + 1).
            // (Indexed, it runs fused: the rows come from the geometry pass's scratch.)
            "derived",
            PassModel {
                bytes: active * stored,
                flops: active * (2.0 * d * d + 3.0 * d + 2.0),
                divsqrt: 0.0,
            },
        ),
        (
            // Active pairs: read them; u_ij and F x_ij (2d), r² (1), continuity (2d), δ-SPH
            // diffusion (3d + 6), pressure (5), u_ij·x_ij (2d − 1), Morris (9 + 2d), the
            // pressure coefficient times ∇W (2d), shifting (6 + 2d): 14d + 26; one division,
            // Morris's 1/(r² + η²) (p_j/ρ_j², m_j/ρ_j and 1/ρ_i are computed per particle).
            "forces",
            PassModel {
                bytes: active * stored,
                flops: active * (14.0 * d + 26.0 + re_flops),
                divsqrt: active * (1.0 + re_sqrt),
            },
        ),
    ]
}

/// Bytes of the active list per active pair in `geometry`'s layout (see [`pass_model`]).
fn pair_bytes(d: usize, geometry: &str) -> f64 {
    match geometry {
        "indexed" => crate::neighbours::INDEXED_PAIR_BYTES as f64,
        "indices" => crate::neighbours::BARE_PAIR_BYTES as f64,
        _ => (d as f64 + 3.0) * 8.0 + 4.0, // x_ij, r, W, F and the index j of an active pair
    }
}

/// One pass against its limit.
#[derive(Clone, Debug, serde::Serialize)]
pub struct PassLimit {
    /// Pass.
    pub pass: String,
    /// The model.
    pub model: PassModel,
    /// Least ns per listed pair from the bytes (at the bandwidth matching the working set).
    pub memory_ns: f64,
    /// Least ns per listed pair from the flops and from the square roots and divisions,
    /// added (they issue from the same ports on this kind of core).
    pub compute_ns: f64,
    /// The larger of the two: the roofline.
    pub limit_ns: f64,
    /// Which bounds it: "memory" or "compute".
    pub bound: String,
    /// Measured ns per listed pair.
    pub measured_ns: f64,
    /// Measured ÷ limit.
    pub ratio: f64,
    /// The roofline for scalar code: the flops at `1/lanes` of the measured rate.
    pub scalar_limit_ns: f64,
    /// Measured ÷ scalar limit.
    pub scalar_ratio: f64,
}

/// The default scheme's passes in dimension `d` against the roofline, from the measured ns
/// per listed pair (`geometry`, `derived`, `forces`), the active fraction and the listed
/// pairs' count (for the working set). With `fused` the derived fields were computed in the
/// geometry pass: one row for both, with the geometry's bytes (the derived part reads the
/// rows from cache) and both passes' operations. `geometry`: see [`pass_model`].
pub fn limits(
    m: &Machine,
    d: usize,
    active: f64,
    pairs: f64,
    measured: [f64; 3],
    (fused, geometry): (bool, &str),
) -> Vec<PassLimit> {
    // The list's entries and each listed pair's Verlet index and image code.
    let per = pair_bytes(d, geometry) + 5.0;
    let bw = m.bandwidth_for(pairs * per);
    let mut model: Vec<(&str, PassModel, f64)> = pass_model(d, active, geometry)
        .iter()
        .zip(measured)
        .map(|(&(name, model), ns)| (name, model, ns))
        .collect();
    if fused {
        let (g, dv) = (model[0].1, model[1].1);
        let both = PassModel {
            bytes: g.bytes,
            flops: g.flops + dv.flops,
            divsqrt: g.divsqrt + dv.divsqrt,
        };
        model.splice(0..2, [("geometry + derived", both, measured[0])]);
    }
    // The 3D force loop in eight lanes: its flops at the eight-lane rate (its divisions and
    // square roots at the four-lane one, as measured: the divider is not timed in eight).
    let eight = d == 3 && crate::physics::simd_lanes8() && m.flops_avx512 > 0.0;
    model
        .into_iter()
        .map(|(name, model, measured_ns)| {
            let memory_ns = model.bytes / bw * 1e9;
            let flops = if eight && name == "forces" {
                m.flops_avx512
            } else {
                m.flops
            };
            let compute_ns = (model.flops / flops + model.divsqrt / m.divsqrt) * 1e9;
            let limit_ns = memory_ns.max(compute_ns);
            // Scalar code: one lane of the four-lane rate, whatever the pass runs.
            let scalar_ns = (m.lanes * model.flops / m.flops + model.divsqrt / m.divsqrt) * 1e9;
            let scalar_limit_ns = memory_ns.max(scalar_ns);
            PassLimit {
                pass: name.into(),
                model,
                memory_ns,
                compute_ns,
                limit_ns,
                bound: if memory_ns >= compute_ns {
                    "memory"
                } else {
                    "compute"
                }
                .into(),
                measured_ns,
                ratio: measured_ns / limit_ns,
                scalar_limit_ns,
                scalar_ratio: measured_ns / scalar_limit_ns,
            }
        })
        .collect()
}
