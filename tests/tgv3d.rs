//! The 3D Taylor–Green vortex in a reduced run (24³, t ≤ 0.3) against the 512³ spectral DNS
//! read from ../shared/reference (PHYSICS.md §4.3).

use crate::util::*;

fn dns() -> Option<tsph::reference::Curve> {
    let p = root().join("../shared/reference/tgv3d/spectral_Re1600_512.gdiag");
    // Column 1 is E(t).
    tsph::reference::Curve::read(&p, 0, 1).ok()
}

/// E(0) = V0²/8 exactly, ζ(0) within 10 % of 3/8 (the SPH gradient at 24³), E(t) within 0.5 % of
/// the DNS up to t = 0.3, momentum at round-off, and the DNS comparison figures are reported.
#[test]
fn tgv3d_reduced_run_tracks_the_dns() {
    let dir = tmp("tgv3d");
    let out = dir.join("out");
    let s = run_case(
        &root().join("cases/tgv3d.toml"),
        &out,
        &[
            "resolution=24",
            "t_end=0.3",
            "output.every=0.05",
            "output.snapshots=false",
            "spectrum.times=[0.3]",
        ],
        None,
    )
    .unwrap();
    let e = out.join("energy.csv");
    let t = column(&e, "t");
    let ke = column(&e, "kinetic_energy");
    let z = column(&e, "enstrophy");
    assert!((ke[0] - 0.125).abs() < 1e-12, "E(0) = {}", ke[0]);
    assert!((z[0] / 0.375 - 1.0).abs() < 0.1, "ζ(0) = {}", z[0]);
    let eps_z = column(&e, "dissipation_enstrophy");
    assert!((eps_z[0] - 2.0 / 1600.0 * z[0]).abs() < 1e-15);
    if let Some(ref_e) = dns() {
        for (ti, ei) in t.iter().zip(&ke) {
            let r = ref_e.at(*ti).unwrap();
            assert!((ei / r - 1.0).abs() < 5e-3, "t = {ti}: E = {ei}, DNS {r}");
        }
        for k in [
            "dissipation_l2",
            "dissipation_peak",
            "dissipation_peak_time",
        ] {
            assert!(
                s["errors"][k].is_number(),
                "errors.{k} missing: {}",
                s["errors"]
            );
        }
    } else {
        eprintln!("skipping the DNS comparison: ../shared/reference not present");
    }
    for c in ["momentum_x", "momentum_y", "momentum_z"] {
        let worst = column(&e, c).iter().fold(0.0f64, |a, b| a.max(b.abs()));
        assert!(worst < 1e-11, "{c} = {worst}");
    }
    assert!(s["spectrum"]["slope"].is_number());
    assert!(out.join(s["spectrum"]["file"].as_str().unwrap()).is_file());
}
