use super::*;
use tsph_sdk::{testkit, D2};

fn scene(walls: bool) -> String {
    serde_json::to_string(&Scene {
        dim: 2,
        dx: 0.1,
        h: 0.1,
        nu: 1e-3,
        walls,
        ..Scene::default()
    })
    .unwrap()
}

/// In the log layer's local equilibrium (k = u_τ²/√C_μ, ε = u_τ³/(κy), ∂U/∂y = u_τ/(κy)) the
/// sources vanish: P = 2ν_t S:S = ε and C_ε1 P = C_ε2 ε fails only by (C_ε2 − C_ε1) ε²/k, the
/// known imbalance the diffusion of ε closes. ν_t = κ u_τ y. Catches the thesis's P = C_d|S|, a
/// missing factor 2 in P or in S:S, and ν_t = C_μ k/ε.
#[test]
fn log_layer_equilibrium_sources() {
    let obj = tsph_sdk::create::<KEpsilon>("", &scene(false)).unwrap();
    let (ut, kappa, y): (f64, f64, f64) = (0.5, 0.41, 0.2);
    let k = ut * ut / 0.09f64.sqrt();
    let eps = ut.powi(3) / (kappa * y);
    let mut inp = testkit::Inputs::<D2>::new(1);
    let dudy = ut / (kappa * y);
    inp.grad_v = vec![tsph_sdk::glam::DMat2::from_cols_array(&[
        0.0, 0.0, dudy, 0.0,
    ])];
    inp.fields = vec![vec![k], vec![eps]];
    let out = testkit::run_phase(&obj, &inp, tsph_sdk::phase::PRE).unwrap();
    let nu_t = out.nu_t[0];
    assert!(
        (nu_t / (kappa * ut * y) - 1.0).abs() < 1e-12,
        "ν_t = {nu_t}"
    );
    let rate_k = out.fields[0][0];
    assert!(rate_k.abs() < 1e-12 * eps, "dk/dt = {rate_k}");
    let rate_e = out.fields[1][0];
    let want = (1.44 - 1.92) * eps * eps / k;
    assert!(
        (rate_e / want - 1.0).abs() < 1e-12,
        "dε/dt = {rate_e}, want {want}"
    );
}

/// Bad parameters and wall options without walls are refused, naming the key.
#[test]
fn bad_parameters_are_refused() {
    let e = tsph_sdk::create::<KEpsilon>("c_mu = -1", &scene(true))
        .err()
        .unwrap();
    assert!(e.to_string().contains("c_mu"), "{e}");
    let e = tsph_sdk::create::<KEpsilon>("wall_function = true", &scene(false))
        .err()
        .unwrap();
    assert!(e.to_string().contains("walls"), "{e}");
    let e = tsph_sdk::create::<KEpsilon>("equilibrium = true", &scene(true))
        .err()
        .unwrap();
    assert!(e.to_string().contains("u_tau"), "{e}");
    let e = tsph_sdk::create::<KEpsilon>("sigma_kk = 1", &scene(true))
        .err()
        .unwrap();
    assert!(e.to_string().contains("sigma_kk"), "{e}");
}

/// The k diffusion sum of a linear k field on the conformance lattice is zero (a Laplacian of a
/// linear field). Catches a gradient-form sum
/// (∝ Σ V k_j ∇W) instead of the Laplacian.
#[test]
fn diffusion_of_a_linear_field_vanishes() {
    use tsph_sdk::conformance as cf;
    let obj = tsph_sdk::create::<KEpsilon>("", &cf::scene_json::<D2>(12)).unwrap();
    let g = tsph_sdk::glam::DMat2::ZERO;
    let (mut inp, interior) = cf::linear_field::<D2>(12, g, false);
    let n = inp.id.len();
    inp.fields = vec![
        inp.pos.iter().map(|x| 1.0 + 0.3 * x.x).collect(),
        vec![1.0; n],
    ];
    inp.nu_t = vec![0.01; n];
    let out = testkit::run_phase(&obj, &inp, tsph_sdk::phase::PAIR).unwrap();
    // Interior particles (away from the lattice edge, where the sum is truncated).
    assert!(!interior.is_empty());
    let worst = interior
        .iter()
        .map(|&i| out.fields[0][i].abs())
        .fold(0.0, f64::max);
    assert!(worst < 1e-9, "diffusion of a linear k: {worst}");
}
