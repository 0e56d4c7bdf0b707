//! The LES closures in the host (issue 11): δ-LES-SPH without its model terms is the host's
//! plain scheme, and the SPS stress on the 3D Taylor–Green vortex at Re 400 against the shipped
//! pseudo-spectral curve (`reference/tgv3d/pseudospectral_Re400_N128.csv`).

use crate::util::*;

fn energy_at_end(dir: &std::path::Path) -> f64 {
    *column(&dir.join("energy.csv"), "kinetic_energy")
        .last()
        .unwrap()
}

/// δ-LES-SPH with C_S = C_δ = 0, no shifting and no tensile control adds only its laminar
/// viscous term, the MCG form of the host's `viscosity = "monaghan_cleary"`; run against the
/// host with δ-SPH and shifting off, E(0.5) agrees within 1 % (measured 0.41 %: the forms
/// differ by ρ0/ρ_i·V_j against m_j/ρ̄_ij, i.e. by the density noise of plain SPH). Catches:
/// a wrong K = 2(d + 2), a viscous sign, a continuity or ALE term that acts with δu = 0 (each
/// moves E by more than 10 %).
#[test]
fn delta_les_without_its_model_terms_is_the_host_scheme() {
    let d = tmp("les-delta-zero");
    let case = root().join("cases/tgv2d.toml");
    let common = [
        "output.snapshots=false",
        "t_end=0.5",
        "sph.viscosity=monaghan_cleary",
        "sph.delta_sph=0.0",
        "sph.shifting=0.0",
    ];
    run_case(&case, &d.join("host"), &common, None).unwrap();
    let mut sets = common.to_vec();
    sets.extend([
        "closure.name=delta_les",
        "closure.params.c_s=0.0",
        "closure.params.c_delta=0.0",
        "closure.params.shifting=0.0",
        "closure.params.tensile_control=false",
    ]);
    run_case(&case, &d.join("les"), &sets, None).unwrap();
    let (eh, el) = (
        energy_at_end(&d.join("host")),
        energy_at_end(&d.join("les")),
    );
    assert!(
        (el / eh - 1.0).abs() < 0.01,
        "E(0.5): host {eh:.6e}, delta_les {el:.6e}"
    );
}

/// SPS (Smagorinsky, D&R constants) on the 3D Taylor–Green vortex at Re 400, 24³, to t = 10,
/// against the N = 128 pseudo-spectral ε(t), beside plain (no-closure) runs of the same case.
/// Measured (2026-12-16): dissipation_l2 0.40 with SPS, 0.35 without; ε peak 15 % (SPS) and
/// 19 % (none) above the reference's 0.0110, 2.75 and 3.05 time units early (24³ is too coarse
/// for Re 400: the numerical dissipation peaks early). Bars: L2 < 0.5 and a peak within 25 % and
/// 3.5 time units of the reference's, and SPS's peak below plain SPH's (the eddy viscosity
/// drains energy before the peak). Catches: an anti-dissipative stress (sign of τ, peak above
/// plain SPH's), a stress 10× too strong (L2 and peak fail), a solver far from the reference.
#[test]
fn sps_on_the_3d_taylor_green_vortex_at_re_400() {
    let d = tmp("les-sps-3d");
    let case = root().join("cases/tgv3d-re400.toml");
    let common = [
        "output.snapshots=false",
        "resolution=24",
        "spectrum.times=[]",
    ];
    let mut sets = common.to_vec();
    sets.push("closure.name=sps");
    let s = run_case(&case, &d.join("sps"), &sets, None).unwrap();
    let n = run_case(&case, &d.join("none"), &common, None).unwrap();
    let (se, ne) = (&s["errors"], &n["errors"]);
    let l2 = se["dissipation_l2"].as_f64().unwrap();
    let peak = se["dissipation_peak"].as_f64().unwrap();
    let when = se["dissipation_peak_time"].as_f64().unwrap();
    assert!(l2 < 0.5, "sps dissipation_l2 {l2} (none {ne})");
    assert!(
        peak.abs() < 0.25 && when.abs() < 3.5,
        "sps peak {peak}, time {when}"
    );
    let none_peak = ne["dissipation_peak"].as_f64().unwrap();
    assert!(
        peak < none_peak,
        "sps peak error {peak} not below plain SPH's {none_peak}"
    );
}

/// δ-LES-SPH's density diffusivity ν_δ = (C_δ/C_S)² ν_t is 2500 ν_t, so its own time-step bound
/// `dt_diffusion · h²/ν_δ` sets the step. The host's density update (a predictor with the last
/// evaluation's rate, then the trapezoid: `scheme/wcsph.rs`) is stable for a decaying mode of
/// rate λ while dt λ ≤ 1, and the operator's fastest mode on a 2D lattice (the checkerboard,
/// quintic at h = Δx) has λ = 3.84 ν_δ/h²: the limit is dt ≤ 0.26 h²/ν_δ, twice the default
/// 0.125. On the 8×8 field at 32² to t = 0.1: factor 0.2 completes, 0.4 blows up (measured at
/// 64²: 0.5 and no bound blow up within 12 steps, 0.25 completes). Catches: a bound that does not
/// bound (the factor ignored, ν_t read instead of ν_δ), an integrator change that moves the limit.
#[test]
fn delta_les_density_diffusion_step_is_bounded_where_the_update_is_stable() {
    let d = tmp("les-delta-dt");
    let case = root().join("cases/tgv2d-8x8.toml");
    let run = |c: &str| {
        let sets = [
            "output.snapshots=false",
            "resolution=32",
            "t_end=0.1",
            "closure.name=delta_les",
            c,
        ];
        run_case(&case, &d.join(c.replace(['.', '='], "_")), &sets, None)
    };
    let ok = run("closure.params.dt_diffusion=0.2").unwrap();
    assert_eq!(ok["status"], "complete");
    let e = run("closure.params.dt_diffusion=0.4").err().unwrap();
    assert!(e.contains("unstable"), "{e}");
}
