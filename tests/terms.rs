//! One test per term of the weakly compressible scheme (`tsph::physics::terms`), each run through
//! the host's fused pair loop with only that term switched on, on a periodic 48² lattice
//! (quintic, h = Δx), against the continuum operator it discretises. Fields are one-wavelength
//! sinusoids so that they are periodic; errors are relative L2 over all particles.

use std::f64::consts::PI;
use tsph::physics::{forces, ForceIn, Params};
use tsph::sim::Sim;
use tsph_sdk::glam::DVec2;
use tsph_sdk::D2;

const N: u64 = 48;

/// A 48² unperturbed lattice with its neighbour list built, and Params with every term off.
fn lattice() -> (Sim<D2>, Params) {
    lattice_h(1.0)
}

/// As [`lattice`] with h = `h_over_dx` Δx.
fn lattice_h(h_over_dx: f64) -> (Sim<D2>, Params) {
    let text = format!(
        "dimension = 2\nresolution = {N}\nt_end = 1.0\n[flow]\nkind = \"taylor_green_2d\"\nreynolds = 100.0\n[sph]\nh_over_dx = {h_over_dx:?}\n"
    );
    let lc = tsph::case::load_str(&text, std::path::Path::new("t.toml"), &[]).unwrap();
    let mut sim = Sim::<D2>::new(&lc.case).unwrap();
    sim.evaluate(0.0).unwrap();
    let mut pr = sim.pr.clone();
    pr.pressure_on = false;
    pr.continuity_on = false;
    pr.viscosity_on = false;
    pr.delta = 0.0;
    pr.alpha = 0.0;
    pr.shifting = 0.0;
    (sim, pr)
}

struct Fields {
    vel: Vec<DVec2>,
    rho: Vec<f64>,
    p: Vec<f64>,
    grad_rho: Vec<DVec2>,
}

fn uniform(sim: &Sim<D2>) -> Fields {
    let n = sim.n();
    Fields {
        vel: vec![DVec2::ZERO; n],
        rho: vec![1.0; n],
        p: vec![0.0; n],
        grad_rho: Vec::new(),
    }
}

/// Runs the fused loop with `pr` on `f`; returns (acc, drho, shift).
fn run(sim: &Sim<D2>, pr: &Params, f: &Fields) -> (Vec<DVec2>, Vec<f64>, Vec<DVec2>) {
    let n = sim.n();
    let mass: Vec<f64> = f.rho.iter().map(|r| r * (1.0 / N as f64).powi(2)).collect();
    let mut particles = Vec::new();
    tsph::physics::pair_data(&f.vel, &mass, &f.rho, &f.p, &mut particles);
    let inp = ForceIn::<D2> {
        particles: &particles,
        nu_t: &[],
        grad_rho: &f.grad_rho,
        kind: &[],
        body_force: DVec2::ZERO,
        wall_continuity: None,
        wall_vel: &[],
    };
    let (mut acc, mut drho, mut shift) = (vec![DVec2::ZERO; n], vec![0.0; n], vec![DVec2::ZERO; n]);
    tsph::with_geom!(&sim.nb, &sim.grid, &sim.kernel, &sim.pos, |g| {
        forces::<D2, _>(pr, g, &inp, &mut acc, &mut drho, &mut shift)
    });
    (acc, drho, shift)
}

fn rel_l2(got: impl Iterator<Item = f64>, want: impl Iterator<Item = f64>) -> f64 {
    let (mut num, mut den) = (0.0, 0.0);
    for (g, w) in got.zip(want) {
        num += (g - w).powi(2);
        den += w * w;
    }
    (num / den).sqrt()
}

const K: f64 = 2.0 * PI; // one wavelength per unit box

/// dρ/dt = −ρ∇·u for u = (sin kx, 0): within 1 %. Catches: the sign of u_ij or of ∇W, a
/// missing m_j, continuity summed over the wrong neighbour.
#[test]
fn continuity_is_minus_rho_div_u() {
    let (sim, mut pr) = lattice();
    pr.continuity_on = true;
    let mut f = uniform(&sim);
    f.vel = sim
        .pos
        .iter()
        .map(|x| DVec2::new((K * x.x).sin(), 0.0))
        .collect();
    let (_, drho, _) = run(&sim, &pr, &f);
    let want = sim.pos.iter().map(|x| -K * (K * x.x).cos());
    let e = rel_l2(drho.iter().copied(), want);
    assert!(e < 0.01, "relative L2 error {e}");
}

/// a = −∇p/ρ for p = sin kx (ρ = 1): within 1 %; a uniform p gives no force on the lattice.
/// Catches: a wrong sign, p_i/ρ_i² and p_j/ρ_j² not summed (the difference form), ρ not squared.
#[test]
fn pressure_is_minus_grad_p_over_rho() {
    let (sim, mut pr) = lattice();
    pr.pressure_on = true;
    let mut f = uniform(&sim);
    f.p = sim.pos.iter().map(|x| (K * x.x).sin()).collect();
    let (acc, _, _) = run(&sim, &pr, &f);
    let e = rel_l2(
        acc.iter().map(|a| a.x),
        sim.pos.iter().map(|x| -K * (K * x.x).cos()),
    );
    assert!(e < 0.01, "relative L2 error {e}");
    assert!(acc.iter().all(|a| a.y.abs() < 1e-9));
    f.p = vec![3.0; sim.n()];
    let (acc, _, _) = run(&sim, &pr, &f);
    assert!(
        acc.iter().all(|a| a.length() < 1e-9),
        "uniform pressure pushes"
    );
}

/// Relative L2 error of a viscous form against ν∇²u for the shear u = (sin ky, 0).
fn viscous_error(form: tsph::case::ViscosityForm, h_over_dx: f64) -> f64 {
    let (sim, mut pr) = lattice_h(h_over_dx);
    pr.viscosity_on = true;
    pr.viscosity = form;
    pr.nu = 0.01;
    let mut f = uniform(&sim);
    f.vel = sim
        .pos
        .iter()
        .map(|x| DVec2::new((K * x.y).sin(), 0.0))
        .collect();
    let (acc, _, _) = run(&sim, &pr, &f);
    let want = sim.pos.iter().map(|x| -0.01 * K * K * (K * x.y).sin());
    rel_l2(acc.iter().map(|a| a.x), want)
}

/// Morris gives ν∇²u within 2 % at h = Δx. Monaghan–Cleary converges to it as the kernel sum
/// does, and not before: measured 17 % at h = Δx, 6.8 % at 1.3 Δx, 3.6 % at 1.6 Δx for this
/// lattice-aligned shear (its fourth lattice moment is anisotropic with few neighbours; Morris
/// needs only the isotropic second moment). Catches: a missing factor 2 (Morris) or 2(d + 2)
/// (Monaghan–Cleary), ν_i/ν_j mixed up, the wrong sign.
#[test]
fn viscosity_is_nu_laplacian_u_in_both_forms() {
    use tsph::case::ViscosityForm::{MonaghanCleary, Morris};
    let e = viscous_error(Morris, 1.0);
    assert!(e < 0.02, "Morris: relative L2 error {e}");
    let m: Vec<f64> = [1.0, 1.3, 1.6]
        .iter()
        .map(|&h| viscous_error(MonaghanCleary, h))
        .collect();
    assert!(
        m[2] < 0.05 && m[2] < m[1] && m[1] < m[0] && m[0] < 0.25,
        "Monaghan–Cleary: {m:?}"
    );
}

/// With the renormalised (here exact) density gradient, δ-SPH's diffusion of a smooth density
/// field ρ = 1 + 0.01 sin kx is at least 20× smaller than without the gradient term (the
/// Molteni–Colagrossi form, which diffuses ∝ ∇²ρ): the point of Antuono's correction is that
/// it acts on the noise, not on the resolved field. Catches: the ½(∇ρ_i + ∇ρ_j)·x_ij term
/// with the wrong sign or factor (the cancellation is lost).
#[test]
fn delta_sph_leaves_a_resolved_density_field_alone() {
    let (sim, mut pr) = lattice();
    pr.delta = 0.1 * pr.h * pr.c0;
    let mut f = uniform(&sim);
    f.rho = sim
        .pos
        .iter()
        .map(|x| 1.0 + 0.01 * (K * x.x).sin())
        .collect();
    f.grad_rho = sim
        .pos
        .iter()
        .map(|x| DVec2::new(0.01 * K * (K * x.x).cos(), 0.0))
        .collect();
    let (_, with_grad, _) = run(&sim, &pr, &f);
    f.grad_rho = Vec::new();
    let (_, without, _) = run(&sim, &pr, &f);
    let norm = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
    let ratio = norm(&with_grad) / norm(&without);
    assert!(norm(&without) > 0.0);
    assert!(ratio < 0.05, "renormalised/plain = {ratio}");
}

/// Monaghan's AV dissipates: for the compressive field u = (−sin kx, 0) the power
/// Σ m a·u < 0, it is zero for a uniform translation, and it acts only on approaching pairs
/// (the receding half of the field alone gives no force where all pairs recede). Catches: the
/// sign of Π_ij, AV on receding pairs.
#[test]
fn artificial_viscosity_dissipates_and_ignores_receding_pairs() {
    let (sim, mut pr) = lattice();
    pr.alpha = 0.1;
    let mut f = uniform(&sim);
    f.vel = vec![DVec2::new(0.3, -0.2); sim.n()];
    let (acc, _, _) = run(&sim, &pr, &f);
    assert!(acc.iter().all(|a| a.length() < 1e-12));
    f.vel = sim
        .pos
        .iter()
        .map(|x| DVec2::new(-(K * x.x).sin(), 0.0))
        .collect();
    let (acc, _, _) = run(&sim, &pr, &f);
    let power: f64 = acc.iter().zip(&f.vel).map(|(a, v)| a.dot(*v)).sum();
    assert!(power < 0.0, "AV power {power}");
    // A pure expansion u = x − x_c near the centre: every pair there recedes, so no force.
    let c = DVec2::splat(0.5);
    f.vel = sim.pos.iter().map(|x| *x - c).collect();
    let (acc, _, _) = run(&sim, &pr, &f);
    let near: Vec<&DVec2> = sim
        .pos
        .iter()
        .zip(&acc)
        .filter(|(x, _)| (**x - c).length() < 0.2)
        .map(|(_, a)| a)
        .collect();
    assert!(!near.is_empty() && near.iter().all(|a| a.length() < 1e-12));
}

/// Shifting: zero on a perfect lattice; a particle displaced by 0.2 Δx is shifted back towards
/// its site; the shift is capped at U/2 however strong ζ is. Catches: the sign (particles pushed
/// into clusters), a missing cap.
#[test]
fn shifting_restores_a_displaced_particle_and_is_capped() {
    let (mut sim, mut pr) = lattice();
    pr.shifting = 0.5;
    let f = uniform(&sim);
    let (_, _, shift) = run(&sim, &pr, &f);
    assert!(
        shift.iter().all(|s| s.length() < 1e-10),
        "shift on a perfect lattice"
    );
    // Displace one particle and rebuild its geometry.
    let dx = 1.0 / N as f64;
    let k0 = sim.n() / 2;
    let id0 = sim.id[k0];
    sim.pos[k0].x += 0.2 * dx;
    sim.evaluate(0.0).unwrap();
    let k = sim.id.iter().position(|&i| i == id0).unwrap();
    let f = uniform(&sim);
    let (_, _, shift) = run(&sim, &pr, &f);
    assert!(
        shift[k].x < 0.0 && shift[k].x.abs() > 10.0 * shift[k].y.abs(),
        "{}",
        shift[k]
    );
    pr.shifting = 1e6;
    let (_, _, shift) = run(&sim, &pr, &f);
    let cap = 0.5 * pr.u_ref;
    assert!(shift.iter().all(|s| s.length() <= cap * (1.0 + 1e-12)));
    assert!((shift[k].length() - cap).abs() < 1e-12 * cap);
}
