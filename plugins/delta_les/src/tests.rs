//! δ-LES-SPH's pair terms on the SDK kit's disordered cloud: conservation where the form is
//! conservative, the harmonic means read from the neighbour, and the shifting cap.

use super::*;
use tsph_sdk::conformance as cf;
use tsph_sdk::testkit::{run_phase, Inputs};
use tsph_sdk::{phase, D2, D3};

fn obj<D: Dim>(params: &str, n: usize) -> tsph_sdk::abi::ClosureBox {
    tsph_sdk::create::<DeltaLes>(params, &cf::scene_json::<D>(n)).unwrap()
}

/// The cloud with a non-uniform density (so δ-diffusion acts) and a pressure of both signs.
fn cloud<D: Dim>(n: usize) -> Inputs<D> {
    let mut c = cf::cloud::<D>(n, 7);
    for k in 0..c.id.len() {
        let x = c.pos[k];
        c.rho[k] = 1.0 + 0.01 * (7.0 * x.get(0)).sin() * (3.0 * x.get(1)).cos();
        c.grad_rho[k] = D::V::ZERO;
        c.p[k] = 100.0 * (c.rho[k] - 1.0);
    }
    c
}

/// Without the tensile control and the ALE terms the pair terms (MCG viscosity with harmonic
/// means, δ-diffusion) are antisymmetric: Σ m a = 0 to round-off on a disordered set, in 2D
/// and 3D; outputs are Galilean invariant and chunking-independent. Catches: an α_ij that is
/// not symmetric in i and j (the destination's ν_t used for both).
#[test]
fn conservative_part_conserves_momentum() {
    let p = "tensile_control = false\nshifting = 0.0";
    let pm = cf::pair_momentum(&obj::<D2>(p, 12), &cloud::<D2>(12)).unwrap();
    assert!(pm < 1e-12, "2D {pm}");
    let o3 = obj::<D3>(p, 7);
    let c3 = cloud::<D3>(7);
    let pm = cf::pair_momentum(&o3, &c3).unwrap();
    assert!(pm < 1e-12, "3D {pm}");
    assert!(cf::galilean(&o3, &c3).unwrap() < 1e-12);
    assert!(cf::chunking(&o3, &c3).unwrap());
    assert!(cf::chunking(&obj::<D3>("", 7), &c3).unwrap());
}

/// With the default shifting the closure moves particles (δu ≠ 0 on a disordered cloud),
/// |δu| ≤ U_max/2 holds everywhere, and without strain ν_t = ν_δ = 0. Catches: a missing cap,
/// an eddy viscosity from the velocity instead of its gradient.
#[test]
fn shifting_is_capped_and_no_strain_means_no_eddy_viscosity() {
    let o = obj::<D2>("shifting = 50.0", 12);
    let c = cloud::<D2>(12);
    let out = cf::evaluate(&o, &c).unwrap();
    let u_max = c.vel.iter().map(|v| v.norm()).fold(0.0, f64::max);
    let worst = out.shift.iter().map(|s| s.norm()).fold(0.0, f64::max);
    assert!(
        worst > 0.0 && worst <= 0.5 * u_max * (1.0 + 1e-12),
        "{worst} vs {u_max}"
    );
    let zs = cf::zero_strain(
        &obj::<D2>("shifting = 0.0\ntensile_control = false", 12),
        &c,
    );
    let zs = zs.unwrap();
    assert_eq!(zs, 0.0);
}

/// The harmonic means read ν_t,j and ν_δ,j from the neighbour: a particle whose neighbours
/// all have ν_t = ν_δ = 0 feels only the laminar viscosity and no density diffusion, however
/// large its own ν_t. Catches the bug of a public δ-LES code (the destination's |D| read for j,
/// which turns the harmonic mean into ν_t,i).
#[test]
fn harmonic_means_read_the_neighbour() {
    let o = obj::<D2>("shifting = 0.0\ntensile_control = false", 12);
    let mut c = cloud::<D2>(12);
    let n = c.id.len();
    c.info.stage = 1;
    c.nu_t = vec![0.0; n];
    c.fields = vec![vec![0.0; 2 * n], vec![0.0; n], vec![1.0; n]];
    let base = run_phase(&o, &c, phase::PAIR).unwrap();
    c.nu_t[0] = 10.0;
    c.fields[NU_D][0] = 10.0;
    let own = run_phase(&o, &c, phase::PAIR).unwrap();
    assert_eq!(own.acc[0], base.acc[0]);
    assert_eq!(own.drho[0], base.drho[0]);
    // … while neighbours that share it change i.
    c.nu_t = vec![10.0; n];
    c.fields[NU_D] = vec![10.0; n];
    let all = run_phase(&o, &c, phase::PAIR).unwrap();
    assert!((all.acc[0] - base.acc[0]).length() > 1e-3 * base.acc[0].length());
    assert!(all.drho[0] != base.drho[0]);
}

#[test]
fn bad_parameters_and_summation_density_are_errors() {
    let s = cf::scene_json::<D2>(12);
    for (p, key) in [
        ("c_delta = -1.0", "c_delta"),
        ("cs = 0.1", "cs"),
        ("gradient = \"mls\"", "gradient"),
        ("viscosity = \"artificial\"", "viscosity"),
    ] {
        let e = tsph_sdk::create::<DeltaLes>(p, &s).err().unwrap();
        assert!(e.contains(key), "{p}: {e}");
    }
    let mut sc: Scene = serde_json::from_str(&s).unwrap();
    sc.density = tsph_sdk::DensityMode::Summation;
    let e = tsph_sdk::create::<DeltaLes>("", &serde_json::to_string(&sc).unwrap())
        .err()
        .unwrap();
    assert!(e.contains("continuity"), "{e}");
}

/// The density-diffusion bound is `dt_diffusion · h²/ν_δ,max` (0.125 by default) and none with
/// `dt_diffusion = 0`; a negative factor is refused. Catches a bound that ignores the parameter,
/// takes the mean of ν_δ instead of its maximum, or reads ν_t.
#[test]
fn diffusion_time_step_bound_follows_its_factor() {
    let sc: Scene = serde_json::from_str(&cf::scene_json::<D2>(12)).unwrap();
    let mut c = cloud::<D2>(12);
    let n = c.id.len();
    c.nu_t = vec![100.0; n];
    c.fields = vec![vec![0.0; 2 * n], vec![0.0; n], vec![1.0; n]];
    c.fields[NU_D][3] = 2.0;
    c.fields[NU_D][5] = 0.5;
    // The MCG viscous bound (ν_t = 100 here) off: this test is about the diffusion bound.
    for (p, f) in [
        ("dt_viscous = 0.0", 0.125),
        ("dt_diffusion = 0.5\ndt_viscous = 0.0", 0.5),
    ] {
        let dt = run_phase(&obj::<D2>(p, 12), &c, phase::DT).unwrap().dt;
        let want = f * sc.h * sc.h / 2.0;
        assert!((dt - want).abs() <= 1e-14 * want, "{p:?}: {dt} vs {want}");
    }
    let none = "dt_diffusion = 0.0\ndt_viscous = 0.0";
    let dt = run_phase(&obj::<D2>(none, 12), &c, phase::DT).unwrap().dt;
    assert_eq!(dt, f64::INFINITY);
    let e = tsph_sdk::create::<DeltaLes>("dt_diffusion = -1.0", &cf::scene_json::<D2>(12))
        .err()
        .unwrap();
    assert!(e.contains("dt_diffusion"), "{e}");
}

/// With the MCG operator the closure bounds the step by `dt_viscous · h²/(ν + ν_t,max)`
/// (0.125/3 by default: that form's longitudinal modes decay at 3νk², a third of Morris's step;
/// tests/walls.rs measures the instability past it), none with `dt_viscous = 0` or with the
/// Morris operator, whose bound is the host's. Catches a bound that ignores ν_t, takes its
/// mean, or applies to the Morris form.
#[test]
fn mcg_viscous_time_step_bound_reads_nu_plus_nu_t() {
    let sc: Scene = serde_json::from_str(&cf::scene_json::<D2>(12)).unwrap();
    let mut c = cloud::<D2>(12);
    let n = c.id.len();
    c.nu_t = vec![0.0; n];
    c.nu_t[4] = 3.0;
    c.nu_t[7] = 1.0;
    c.fields = vec![vec![0.0; 2 * n], vec![0.0; n], vec![1.0; n]];
    let nu_max = sc.nu + 3.0;
    for (p, f) in [
        ("dt_diffusion = 0.0", 0.125 / 3.0),
        ("dt_viscous = 0.1", 0.1),
    ] {
        let dt = run_phase(&obj::<D2>(p, 12), &c, phase::DT).unwrap().dt;
        let want = f * sc.h * sc.h / nu_max;
        assert!((dt - want).abs() <= 1e-14 * want, "{p:?}: {dt} vs {want}");
    }
    for p in ["dt_viscous = 0.0", "viscosity = \"morris\""] {
        let dt = run_phase(&obj::<D2>(p, 12), &c, phase::DT).unwrap().dt;
        assert_eq!(dt, f64::INFINITY, "{p:?}");
    }
    let e = tsph_sdk::create::<DeltaLes>("dt_viscous = -1.0", &cf::scene_json::<D2>(12))
        .err()
        .unwrap();
    assert!(e.contains("dt_viscous"), "{e}");
}

/// The fastest density mode of the diffusion term, the lattice checkerboard, decays at a rate
/// λ = −(dρ/dt)/δρ through the closure's own pair term; the host's density update is stable
/// while dt λ ≤ 1 (`tests/les.rs`), so the default bound 0.125 h²/ν_δ must lie below 1/λ.
/// With the kit's kernel (Wendland C2, h = 1.3Δx) 1/λ = 0.159 h²/ν_δ: the default is inside by
/// 27 % only (with the quintic at h = Δx the limit is 0.26, `tests/les.rs`). Catches: a
/// diffusion term stronger than its ν_δ (a doubled ψ, a ν_δ summed instead of its harmonic
/// mean), a default bound past the limit.
#[test]
fn default_diffusion_step_is_inside_the_stability_limit() {
    let n_side = 16;
    let (mut c, interior) = cf::linear_field::<D2>(n_side, <D2 as Dim>::M::ZERO_M, false);
    let n = c.id.len();
    let eps = 1e-7;
    let sign = |i: usize| {
        if (i % n_side + i / n_side) % 2 == 0 {
            1.0
        } else {
            -1.0
        }
    };
    c.rho = (0..n).map(|i| 1.0 + eps * sign(i)).collect();
    c.grad_rho = vec![<D2 as Dim>::V::ZERO; n];
    c.nu_t = vec![0.0; n];
    let nu_d = 1e-3;
    c.fields = vec![vec![0.0; 2 * n], vec![nu_d; n], vec![0.0; n]];
    c.info.stage = 1;
    let o = obj::<D2>("shifting = 0.0\ntensile_control = false", n_side);
    let out = run_phase(&o, &c, phase::PAIR).unwrap();
    let h = 1.3 / n_side as f64;
    let limits: Vec<f64> = interior
        .iter()
        .map(|&i| {
            let lam = -out.drho[i] / (eps * sign(i));
            1.0 / (lam * h * h / nu_d)
        })
        .collect();
    let (lo, hi) = limits
        .iter()
        .fold((f64::MAX, 0.0f64), |(a, b), &x| (a.min(x), b.max(x)));
    assert!(
        hi - lo < 1e-3 * lo,
        "not one rate on the lattice: {lo}..{hi}"
    );
    assert!((lo - 0.159).abs() < 0.002, "limit {lo} h²/ν_δ");
    assert!(0.125 < lo, "the default bound is past the limit {lo}");
}

/// A pair phase handed no pair geometry (what the host gives a closure without a pair phase,
/// SDK 0.5.1) refuses with an error naming it, instead of reading an empty array; the same
/// inputs with the geometry run. Catches a driver that indexes past an empty `nbr_geom` (a
/// panic caught at the boundary, or worse) or that silently skips the pairs.
#[test]
fn pair_phase_without_geometry_is_an_error() {
    let (o, mut c) = (obj::<D3>("", 7), cloud::<D3>(7));
    assert!(run_phase(&o, &c, phase::PAIR).is_ok());
    c.pair_geometry = false;
    let e = run_phase(&o, &c, phase::PAIR).unwrap_err();
    assert!(e.contains("no pair geometry"), "{e}");
}
