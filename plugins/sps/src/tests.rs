//! The SPS formulas against their papers on analytic gradients, and the pair term's
//! conservation. Lattice tests use the SDK kit's SPH gradient of a linear field on interior
//! particles (Wendland C2, h = 1.3Δx), so they include the gradient's lattice error.

use super::*;
use tsph_sdk::conformance as cf;
use tsph_sdk::testkit::run_phase;
use tsph_sdk::{phase, Matrix, D2, D3};

const N2: usize = 24;
const N3: usize = 12;

fn obj<D: Dim>(params: &str, n: usize) -> tsph_sdk::abi::ClosureBox {
    tsph_sdk::create::<Sps>(params, &cf::scene_json::<D>(n)).unwrap()
}

/// ν_t of every interior particle of the linear field `g`, with the corrected SPH gradient
/// (exact for a linear field, so the formula is checked; `plain_gradient_on_a_lattice` bounds
/// the plain operator's lattice error).
fn nu_t_on_lattice<D: Dim>(params: &str, n: usize, g: D::M) -> Vec<f64> {
    nu_t_lattice::<D>(params, n, g, true)
}

fn nu_t_lattice<D: Dim>(params: &str, n: usize, g: D::M, corrected: bool) -> Vec<f64> {
    let (inp, interior) = cf::linear_field::<D>(n, g, corrected);
    let out = run_phase(&obj::<D>(params, n), &inp, phase::PRE).unwrap();
    interior.iter().map(|&i| out.nu_t[i]).collect()
}

fn worst_rel(got: &[f64], want: f64) -> f64 {
    got.iter()
        .map(|g| (g - want).abs() / want)
        .fold(0.0, f64::max)
}

fn m3(rows: [[f64; 3]; 3]) -> tsph_sdk::glam::DMat3 {
    tsph_sdk::glam::DMat3::from_fn(|a, b| rows[a][b])
}

/// Pure shear u = (a y, 0, 0): |S| = a, so Smagorinsky gives (C_s Δ)² a; WALE and σ vanish
/// (g² = 0, and g has one non-zero singular value). Catches: |S| without the factor 2
/// (√2 off), Δ = Δx/√d by default, a WALE or σ operator that does not vanish in shear.
#[test]
fn pure_shear_gives_smagorinsky_and_nothing_for_wale_and_sigma() {
    let a = 2.0;
    let dx = 1.0 / N3 as f64;
    let g = m3([[0.0, a, 0.0], [0.0; 3], [0.0; 3]]);
    let smag = nu_t_on_lattice::<D3>("", N3, g);
    let e = worst_rel(&smag, (0.12 * dx).powi(2) * a);
    assert!(e < 0.01, "Smagorinsky ν_t off by {e:.2e}");
    for m in ["wale", "sigma"] {
        let nu = nu_t_on_lattice::<D3>(&format!("model = \"{m}\""), N3, g);
        let worst = nu.iter().fold(0.0f64, |w, x| w.max(x.abs()));
        assert!(
            worst < 1e-10 * (0.12 * dx).powi(2) * a,
            "{m}: ν_t = {worst:e} in pure shear"
        );
    }
    let g2 = tsph_sdk::glam::DMat2::from_cols_array(&[0.0, 0.0, a, 0.0]);
    let e2 = worst_rel(
        &nu_t_on_lattice::<D2>("", N2, g2),
        (0.12 / N2 as f64).powi(2) * a,
    );
    assert!(e2 < 0.01, "2D Smagorinsky ν_t off by {e2:.2e}");
}

/// With the plain gradient the lattice's kernel-moment error enters ν_t linearly: measured
/// 2.6 % (2D, 24²) and 2.1 % (3D, 12³) for the kit's Wendland C2 at h = 1.3Δx; bounded here at
/// 3 %. Catches: a gradient operator that is not
/// first-order consistent on a lattice (an error of order one).
#[test]
fn plain_gradient_on_a_lattice() {
    let a = 2.0;
    let g3 = m3([[0.0, a, 0.0], [0.0; 3], [0.0; 3]]);
    let e3 = worst_rel(
        &nu_t_lattice::<D3>("", N3, g3, false),
        (0.12 / N3 as f64).powi(2) * a,
    );
    let g2 = tsph_sdk::glam::DMat2::from_cols_array(&[0.0, 0.0, a, 0.0]);
    let e2 = worst_rel(
        &nu_t_lattice::<D2>("", N2, g2, false),
        (0.12 / N2 as f64).powi(2) * a,
    );
    assert!(
        e2 < 0.03 && e3 < 0.03,
        "plain-gradient lattice error 2D {e2:.2e}, 3D {e3:.2e}"
    );
}

/// Solid rotation about z: no strain, so Smagorinsky and σ give 0; WALE does not vanish here
/// (Nicoud & Ducros 1999 §3: S^d:S^d = ⅔ω⁴), ν_t = (C_w Δ)² (⅔)^{1/4} ω. Catches: a WALE
/// traceless part built from S instead of g², σ from the symmetric part.
#[test]
fn solid_rotation_gives_wale_value_and_nothing_for_smagorinsky_and_sigma() {
    let w = 1.5;
    let dx = 1.0 / N3 as f64;
    let g = m3([[0.0, -w, 0.0], [w, 0.0, 0.0], [0.0; 3]]);
    let wale = nu_t_on_lattice::<D3>("model = \"wale\"", N3, g);
    let e = worst_rel(&wale, (0.325 * dx).powi(2) * (2.0f64 / 3.0).powf(0.25) * w);
    assert!(e < 0.01, "WALE ν_t off by {e:.2e} in solid rotation");
    for m in ["smagorinsky", "sigma"] {
        let nu = nu_t_on_lattice::<D3>(&format!("model = \"{m}\""), N3, g);
        let worst = nu.iter().fold(0.0f64, |x, y| x.max(y.abs()));
        assert!(
            worst < 1e-10 * dx * dx * w,
            "{m}: ν_t = {worst:e} in solid rotation"
        );
    }
}

/// A 3D pure strain g = a·diag(3, −1, −2): singular values 3a, 2a, a, so σ gives
/// (C_σΔ)² a/9; WALE and Smagorinsky their closed forms. Catches: singular values taken from
/// g instead of gᵀg, a wrong ordering, the WALE exponents.
#[test]
fn three_dimensional_strain_gives_the_closed_forms() {
    let a = 0.8;
    let dx = 1.0 / N3 as f64;
    let g = m3([[3.0 * a, 0.0, 0.0], [0.0, -a, 0.0], [0.0, 0.0, -2.0 * a]]);
    let sig = nu_t_on_lattice::<D3>("model = \"sigma\"", N3, g);
    let e = worst_rel(&sig, (1.35 * dx).powi(2) * a / 9.0);
    assert!(e < 0.01, "σ ν_t off by {e:.2e}");
    // S = g; g² = a² diag(9, 1, 4), S^d = a² diag(13, −11, −2)/3.
    let sd2 = (169.0 + 121.0 + 4.0) / 9.0 * a.powi(4);
    let s2: f64 = 14.0 * a * a;
    let wale_want = (0.325 * dx).powi(2) * sd2.powf(1.5) / (s2.powf(2.5) + sd2.powf(1.25));
    let e = worst_rel(&nu_t_on_lattice::<D3>("model = \"wale\"", N3, g), wale_want);
    assert!(e < 0.01, "WALE ν_t off by {e:.2e}");
    let e = worst_rel(
        &nu_t_on_lattice::<D3>("", N3, g),
        (0.12 * dx).powi(2) * (2.0 * s2).sqrt(),
    );
    assert!(e < 0.01, "Smagorinsky ν_t off by {e:.2e}");
}

/// σ vanishes in every two-dimensional flow, exactly (σ3 = |det g|/(σ1σ2) = 0), and so does its
/// stress; Smagorinsky does not. Catches: σ3 from the trigonometric formula (round-off ~1e-8 of
/// σ1 would leave a small ν_t), an isotropic part applied where ν_t = 0.
#[test]
fn sigma_vanishes_in_two_dimensional_flow() {
    let cloud = cf::cloud::<D2>(12, 3);
    let out = run_phase(&obj::<D2>("model = \"sigma\"", 12), &cloud, phase::PRE).unwrap();
    assert!(out.nu_t.iter().all(|x| *x == 0.0));
    assert!(out.fields[TAU].iter().all(|x| *x == 0.0));
    let smag = run_phase(&obj::<D2>("", 12), &cloud, phase::PRE).unwrap();
    assert!(smag.nu_t.iter().all(|x| *x > 0.0));
}

/// The stress is symmetric and, for Smagorinsky, blind to rotation: τ(g + Ω) = τ(g).
/// Catches: τ built from ∇u instead of S.
#[test]
fn stress_is_symmetric_and_independent_of_vorticity() {
    let scene: Scene = serde_json::from_str(&cf::scene_json::<D3>(N3)).unwrap();
    let sps = Sps::new(Params::default(), &scene).unwrap();
    let g = m3([[0.3, 1.1, -0.4], [0.2, -0.5, 0.7], [0.9, 0.1, 0.2]]);
    let omega = m3([[0.0, 2.0, -1.0], [-2.0, 0.0, 0.5], [1.0, -0.5, 0.0]]);
    let (t, _) = sps.stress::<D3>(&g);
    let (t2, _) = sps.stress::<D3>(&(g + omega));
    for a in 0..3 {
        for b in 0..3 {
            assert_eq!(t.at(a, b), t.at(b, a));
            assert!((t.at(a, b) - t2.at(a, b)).abs() < 1e-15 * t.ddot(&t).sqrt());
        }
    }
}

/// DualSPHysics' constant set (PHYSICS-NEXT §0.1): ν_t = ⅔(0.12)²(Δx²/d)|S| = 0.0032 Δx²|S| in
/// 3D. Catches: the ⅔ or the √d dropped.
#[test]
fn dualsphysics_constants() {
    let a = 2.0;
    let dx = 1.0 / N3 as f64;
    let g = m3([[0.0, a, 0.0], [0.0; 3], [0.0; 3]]);
    let nu = nu_t_on_lattice::<D3>("dualsphysics = true\ndelta = \"dx_over_sqrt_d\"", N3, g);
    let e = worst_rel(&nu, 0.0032 * dx * dx * a);
    assert!(e < 0.01, "off by {e:.2e}");
    let nu = nu_t_on_lattice::<D3>("delta = 0.05", N3, g);
    assert!(worst_rel(&nu, (0.12f64 * 0.05).powi(2) * a) < 0.01);
}

/// The SDK's conformance kit for every model: the pair term conserves momentum to round-off on
/// a disordered cloud (τ_j read from the neighbour), no effect without strain, Galilean
/// invariance, chunking-independent bits. Catches: τ_i used for both particles.
#[test]
fn conformance() {
    for m in ["smagorinsky", "wale", "sigma"] {
        let p = format!("model = \"{m}\"");
        let o2 = obj::<D2>(&p, 12);
        let c2 = cf::cloud::<D2>(12, 7);
        let o3 = obj::<D3>(&p, 7);
        let c3 = cf::cloud::<D3>(7, 7);
        if m != "sigma" {
            let pm = cf::pair_momentum(&o2, &c2).unwrap();
            assert!(pm < 1e-12, "{m} 2D: {pm}");
        }
        let pm = cf::pair_momentum(&o3, &c3).unwrap();
        assert!(pm < 1e-12, "{m} 3D: {pm}");
        assert_eq!(cf::zero_strain(&o2, &c2).unwrap(), 0.0, "{m}");
        assert_eq!(cf::zero_strain(&o3, &c3).unwrap(), 0.0, "{m}");
        assert!(cf::galilean(&o3, &c3).unwrap() < 1e-12, "{m}");
        assert!(cf::chunking(&o3, &c3).unwrap(), "{m}");
    }
}

#[test]
fn bad_parameters_are_errors_naming_the_key() {
    let s = cf::scene_json::<D2>(12);
    for (p, key) in [
        ("modle = \"wale\"", "modle"),
        ("model = \"dynamic\"", "dynamic"),
        ("delta = \"h\"", "delta"),
        ("delta = -1.0", "delta"),
        ("c_s = -0.1", "c_s"),
        ("gradient = \"mls\"", "gradient"),
    ] {
        let e = tsph_sdk::create::<Sps>(p, &s).err().unwrap();
        assert!(e.contains(key), "{p}: {e}");
    }
}

/// `wall = "van_driest"`: in pure shear ∂u/∂y = a near a wall, ν_t = L² a with L = min(κy(1 −
/// e^{−y⁺/A⁺}), C_sΔ): the undamped Smagorinsky value far from the wall (y⁺ = 500), the damped
/// κy length in the buffer layer (y⁺ = 2.5, where κy < C_sΔ), ≈ 0 deep in the sublayer, 0 on a
/// wall particle; τ scales with it. Refused without walls, without u_τ and for WALE and σ
/// (which vanish at a wall by construction). Catches an undamped length at the wall (ν_t there
/// is then (C_sΔ)²a, the over-dissipation the damping exists to remove) and a cap other than
/// C_sΔ.
#[test]
fn van_driest_damps_the_smagorinsky_length_at_walls() {
    use tsph_sdk::testkit;
    let (dx, nu, u_tau, a) = (0.01, 1e-3, 0.5, 2.0);
    let scene = Scene {
        dim: 2,
        dx,
        nu,
        walls: true,
        ..Scene::default()
    };
    let js = serde_json::to_string(&scene).unwrap();
    let obj = tsph_sdk::create::<Sps>("wall = \"van_driest\"\nu_tau = 0.5", &js).unwrap();
    // y⁺ = y u_τ/ν = 500 y: y = 1 (y⁺ 500), 0.005 (y⁺ 2.5), 2e-4 (y⁺ 0.1), a wall particle.
    let ys = [1.0, 0.005, 2e-4, -0.005];
    let mut inp = testkit::Inputs::<D2>::new(4);
    inp.grad_v = vec![tsph_sdk::glam::DMat2::from_cols_array(&[0.0, 0.0, a, 0.0]); 4];
    inp.kind = vec![0, 0, 0, 1];
    inp.wall = ys.iter().flat_map(|&y| [y, 0.0, 1.0]).collect();
    let out = run_phase(&obj, &inp, phase::PRE).unwrap();
    let cap = 0.12 * dx;
    let damped = |y: f64| (0.41 * y * (1.0 - (-y * u_tau / (26.0 * nu)).exp())).min(cap);
    assert!(
        (out.nu_t[0] / (cap * cap * a) - 1.0).abs() < 1e-12,
        "{:?}",
        out.nu_t
    );
    assert!(
        damped(0.005) < 0.5 * cap,
        "the buffer-layer point must be damped"
    );
    assert!((out.nu_t[1] / (damped(0.005).powi(2) * a) - 1.0).abs() < 1e-12);
    assert!(out.nu_t[2] < 1e-4 * cap * cap * a, "{:?}", out.nu_t);
    assert_eq!(out.nu_t[3], 0.0);
    // τ (incl. its isotropic k_I) scales with L²: particle 1's is particle 0's times the ratio.
    let (tau, m) = (&out.fields[TAU], out.fields[TAU].len() / 4);
    let r = out.nu_t[1] / out.nu_t[0];
    for c in 0..m {
        assert!(
            (tau[m + c] - r * tau[c]).abs() <= 1e-12 * tau[c].abs().max(1e-30),
            "{tau:?}"
        );
    }
    assert!(tau[..m].iter().any(|x| *x != 0.0));
    let bad = |p: &str, s: &Scene| {
        tsph_sdk::create::<Sps>(p, &serde_json::to_string(s).unwrap())
            .err()
            .unwrap()
    };
    let open = Scene {
        walls: false,
        ..scene.clone()
    };
    assert!(bad("wall = \"van_driest\"\nu_tau = 0.5", &open).contains("walls"));
    assert!(bad("wall = \"van_driest\"", &scene).contains("u_tau"));
    let e = bad(
        "wall = \"van_driest\"\nu_tau = 0.5\nmodel = \"wale\"",
        &scene,
    );
    assert!(e.contains("wale"), "{e}");
}
