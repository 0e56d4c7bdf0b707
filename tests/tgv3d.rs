//! The 3D Taylor–Green vortex at Re = 100 against Brachet et al. (1983)'s ε(t)
//! (`cases/tgv3d-re100.toml`, reference shipped in `reference/tgv3d/`; PHYSICS.md §4.3), at 16³
//! and 24³ to t = 6, where E falls by half and ε rises by 70 %: a solver that is frozen, has the
//! wrong viscosity or does not converge cannot meet these bars.
//!
//! Measured (2026-12-16): E/E_DNS − 1 at t = 6 is −0.208 at 16³ and −0.108 at 24³ (mostly the
//! start-up transient of issue 14: ε is 50 % high at t = 1); ε within 10 % of the DNS for t ≥ 3
//! at 24³; errors.dissipation_l2 0.43 (16³) and 0.19 (24³).
//!
//! Mutation check (shown once, 2026-12-16, with `--set flow.reynolds=50`, i.e. ν doubled, at
//! 24³): max |E/E_DNS − 1| = 0.39 (bar 0.12), ε 38 % above the DNS at t = 3 (bar 12 %),
//! dissipation_l2 0.54 (bar 0.25): all three bars fail.

use crate::util::*;

/// E_DNS(t) = E(0) − ∫ε_DNS dt (trapezoid on the reference points, ε(0) = 0.75/Re).
fn dns_energy(curve: &tsph::analysis::reference::Curve, t: f64) -> f64 {
    let mut pts: Vec<(f64, f64)> = vec![(0.0, 0.0075)];
    pts.extend(curve.t.iter().copied().zip(curve.y.iter().copied()));
    let mut e = 0.125;
    for w in pts.windows(2) {
        let ((t0, e0), (t1, e1)) = (w[0], w[1]);
        if t1 <= t {
            e -= 0.5 * (e0 + e1) * (t1 - t0);
        } else if t0 < t {
            let et = e0 + (e1 - e0) * (t - t0) / (t1 - t0);
            e -= 0.5 * (e0 + et) * (t - t0);
        }
    }
    e
}

fn run_at(
    res: u32,
) -> (
    Vec<f64>,
    Vec<f64>,
    Vec<f64>,
    serde_json::Value,
    std::path::PathBuf,
) {
    let out = tmp(&format!("tgv3d-re100-{res}"));
    let s = run_case(
        &root().join("cases/tgv3d-re100.toml"),
        &out,
        &[&format!("resolution={res}")],
        None,
    )
    .unwrap();
    let e = out.join("energy.csv");
    (
        column(&e, "t"),
        column(&e, "kinetic_energy"),
        column(&e, "dissipation"),
        s,
        out,
    )
}

/// E(t) within 12 % of the DNS at 24³ over t ≤ 6, its error at least 40 % smaller than at 16³
/// (convergence); ε(t) within 12 % of the DNS over 3 ≤ t ≤ 6 at 24³ (after the start-up
/// transient); the summary's reference errors agree; momentum at round-off.
#[test]
fn tgv3d_re100_converges_to_the_dns() {
    let curve = tsph::analysis::reference::Curve::read(
        &root().join("reference/tgv3d/brachet1983_Re100_dissipation_digitized.csv"),
        0,
        1,
    )
    .expect("the repository ships the reference file");
    let worst_e = |t: &[f64], ke: &[f64]| {
        t.iter()
            .zip(ke)
            .map(|(ti, ei)| (ei / dns_energy(&curve, *ti) - 1.0).abs())
            .fold(0.0f64, f64::max)
    };
    let (t16, ke16, _, _, _) = run_at(16);
    let (t, ke, eps, s, out) = run_at(24);
    assert!((ke[0] - 0.125).abs() < 1e-12, "E(0) = {}", ke[0]);
    let (w16, w24) = (worst_e(&t16, &ke16), worst_e(&t, &ke));
    assert!(w24 < 0.12, "24³: max |E/E_DNS − 1| = {w24}");
    assert!(w24 < 0.6 * w16, "no convergence: 16³ {w16}, 24³ {w24}");
    // The DNS ε itself changes by 70 % over the run; a frozen solver has ε = 0.
    for (ti, ei) in t
        .iter()
        .zip(&eps)
        .filter(|(ti, _)| (3.0..=5.95).contains(*ti))
    {
        let r = curve.at(*ti).unwrap();
        assert!((ei / r - 1.0).abs() < 0.12, "t = {ti}: ε = {ei}, DNS {r}");
    }
    let l2 = s["errors"]["dissipation_l2"].as_f64().unwrap();
    assert!(l2 > 0.0 && l2 < 0.25, "errors.dissipation_l2 = {l2}");
    let e = out.join("energy.csv");
    for c in ["momentum_x", "momentum_y", "momentum_z"] {
        let worst = column(&e, c).iter().fold(0.0f64, |a, b| a.max(b.abs()));
        assert!(worst < 1e-11, "{c} = {worst}");
    }
}

/// The Re = 1600 case reads its 512³ DNS and reports the reference errors and a spectrum on a
/// short run (the full comparison is docs/results/tgv3d, minutes not seconds).
#[test]
fn tgv3d_re1600_case_reports_reference_errors_and_spectrum() {
    let out = tmp("tgv3d");
    let s = run_case(
        &root().join("cases/tgv3d.toml"),
        &out,
        &[
            "resolution=16",
            "t_end=0.3",
            "output.every=0.05",
            "output.snapshots=false",
            "spectrum.times=[0.3]",
        ],
        None,
    )
    .unwrap();
    for k in [
        "dissipation_l2",
        "dissipation_peak",
        "dissipation_peak_time",
    ] {
        assert!(
            s["errors"][k].as_f64().is_some_and(f64::is_finite),
            "errors.{k}: {}",
            s["errors"]
        );
    }
    assert!(s["spectrum"]["slope"].as_f64().is_some_and(f64::is_finite));
    assert!(out.join(s["spectrum"]["file"].as_str().unwrap()).is_file());
}
