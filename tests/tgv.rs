//! The 2D Taylor–Green vortex against its exact decay (PHYSICS.md §4.1).

use crate::util::*;
use std::path::{Path, PathBuf};

fn errors(s: &serde_json::Value) -> (f64, f64, f64) {
    let e = &s["errors"];
    (
        e["decay_rate"].as_f64().unwrap(),
        e["kinetic_energy"].as_f64().unwrap(),
        e["velocity_l2"].as_f64().unwrap(),
    )
}

/// The shipped case at its default size (50², t = 2) tracks the exact decay: tolerance 3 % on the
/// decay rate and 5 % on E(t_end) (PySPH's EDAC reaches +2.6 % / −4 % here, PEERS.md).
/// Catches: ν off by any factor (Re 100: a 10 % ν error moves the decay rate by 10 %), the
/// shifting or δ-SPH terms switched off (decay-rate error +15 % without shifting, see
/// docs/results/shifting), a wrong initial pressure.
#[test]
fn tgv2d_default_case_matches_exact_decay() {
    let out = tmp("tgv2d-default");
    let s = run_case(
        &root().join("cases/tgv2d.toml"),
        &out,
        &["output.snapshots=false"],
        None,
    )
    .unwrap();
    let (rate, ke, l2) = errors(&s);
    eprintln!("tgv2d 50²: decay_rate {rate:+.4}, kinetic_energy {ke:+.4}, velocity_l2 {l2:.4}");
    assert!(rate.abs() < 0.03, "decay-rate error {rate}");
    assert!(ke.abs() < 0.05, "kinetic-energy error {ke}");
    assert!(l2 < 0.05, "velocity L2 error {l2}");
}

/// Doubling the resolution lowers the error (25² → 50² → 100², to t = 0.5): the velocity L2
/// error falls at every doubling; the kinetic-energy error falls or stays within 1 %. (It is
/// not a clean O(Ma²) floor: to t = 2 the E error grows from +1.1 % at 50² to +2.1 % at 100²,
/// docs/results/resolution; shifting adds energy at a rate that does not fall with Δx.)
/// Catches: a kernel gradient or normalisation error (no convergence).
#[test]
fn tgv2d_error_falls_with_resolution() {
    let mut prev: Option<(f64, f64)> = None;
    for res in [25, 50, 100] {
        let out = tmp(&format!("tgv2d-conv-{res}"));
        let r = format!("resolution={res}");
        let s = run_case(
            &root().join("cases/tgv2d.toml"),
            &out,
            &[&r, "t_end=0.5", "output.snapshots=false"],
            None,
        )
        .unwrap();
        let (rate, ke, l2) = errors(&s);
        eprintln!(
            "tgv2d {res}²: decay_rate {rate:+.5}, kinetic_energy {ke:+.5}, velocity_l2 {l2:.5}"
        );
        if let Some((pke, pl2)) = prev {
            assert!(
                l2 < pl2,
                "{res}²: velocity L2 error {l2} did not fall from {pl2}"
            );
            assert!(ke.abs() < pke.max(0.01), "{res}²: kinetic-energy error {ke} neither fell from {pke} nor is below the 1 % floor");
        }
        prev = Some((ke.abs(), l2));
    }
}

/// Pressure and viscous pair forces are antisymmetric, so the total momentum of the periodic box
/// stays at round-off: |Σ m u| < 1e-13 Σ m |u|(0) at every output. Catches: p_i/ρ_i² used for
/// both particles, a missing mirror entry in the half-stencil list.
#[test]
fn periodic_tgv_conserves_momentum_to_round_off() {
    let dir = tmp("momentum");
    let case = write_case(&dir, "m.toml", &small_tgv2d(""));
    run_case(&case, &dir.join("out"), &["t_end=0.3"], None).unwrap();
    let e = dir.join("out/energy.csv");
    // Σ m |u| at t = 0 is about ρ0 |Ω| · 2U/π ≈ 0.64.
    for c in ["momentum_x", "momentum_y"] {
        let m = column(&e, c);
        let worst = m.iter().fold(0.0f64, |a, b| a.max(b.abs()));
        assert!(worst < 1e-13, "{c} drifted to {worst}");
    }
}

/// Runs `case` with the tsph binary on 1 and 2 threads, into `dir/out1` and `dir/out2`;
/// returns each output folder with its energy.csv.
fn on_one_and_two_threads(dir: &Path, case: &Path) -> Vec<(PathBuf, String)> {
    ["1", "2"]
        .iter()
        .map(|n| {
            let out = dir.join(format!("out{n}"));
            let o = tsph_cmd(
                &[
                    "run",
                    case.to_str().unwrap(),
                    "--out",
                    out.to_str().unwrap(),
                    "--quiet",
                ],
                &[("RAYON_NUM_THREADS", n)],
            );
            assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
            assert_eq!(summary(&out)["threads"], n.parse::<u64>().unwrap());
            let e = std::fs::read_to_string(out.join("energy.csv")).unwrap();
            (out, e)
        })
        .collect()
}

/// The thread count does not change a single bit of the results. Catches: a parallel
/// reduction whose order depends on the split (a rayon `sum` of floats), a race.
#[test]
fn one_and_two_threads_give_identical_energy_csv() {
    let dir = tmp("threads");
    let case = write_case(&dir, "t.toml", &small_tgv2d(""));
    let outs = on_one_and_two_threads(&dir, &case);
    assert!(outs[0].1.lines().count() > 5);
    assert_eq!(outs[0].1, outs[1].1);
}

/// `flow.relax` (issue 14) moves a disordered start towards a uniform distribution and samples
/// the flow on the new positions, the same on 1 and 2 threads. From a 0.45 Δx perturbation
/// (2D, 25²) 200 sweeps lower max |Σ V0 ∇W| h from about 0.6 to below 1/20 of it, E(0) is the
/// exact U²/4 within 1 %, and the velocity error after six steps is below 1 %.
/// Catches: a relaxation that does not move the particles (residual unchanged), moves them the
/// wrong way (residual grows), the flow not resampled (E(0) of a lattice-sampled field on moved
/// particles), a thread-dependent sweep.
#[test]
fn relaxation_evens_out_a_disordered_start_on_any_thread_count() {
    let dir = tmp("relax");
    let case = write_case(
        &dir,
        "r.toml",
        &small_tgv2d("")
            .replace("perturbation = 0.1", "perturbation = 0.45\nrelax = 200")
            .replace("t_end = 0.1", "t_end = 0.005")
            .replace("every = 0.01", "every = 0.001"),
    );
    let outs = on_one_and_two_threads(&dir, &case);
    for (out, _) in &outs {
        let s = summary(out);
        let r = &s["relaxation"];
        let (before, after) = (
            r["residual_before"].as_f64().unwrap(),
            r["residual_after"].as_f64().unwrap(),
        );
        assert!(
            before > 0.3 && after < 0.05 * before,
            "residual {before} -> {after}"
        );
        let e0 = column(&out.join("energy.csv"), "kinetic_energy")[0];
        assert!((e0 / 0.25 - 1.0).abs() < 0.01, "E(0) = {e0}");
        // Sampled at the moved particles the field is exact there (measured 0.002 after 6
        // steps); left as sampled on the lattice it is off by the moves (0.06).
        let l2 = s["errors"]["velocity_l2"].as_f64().unwrap();
        assert!(l2 < 0.01, "velocity L2 at t = 0.005: {l2}");
    }
    assert_eq!(outs[0].1, outs[1].1);
}

/// The energy table has the documented columns and starts at E0 = U²/4.
#[test]
fn energy_csv_has_documented_columns() {
    let dir = tmp("columns");
    let case = write_case(&dir, "c.toml", &small_tgv2d(""));
    run_case(&case, &dir.join("out"), &[], None).unwrap();
    let (h, rows) = csv(&dir.join("out/energy.csv"));
    for c in [
        "t",
        "kinetic_energy",
        "kinetic_energy_exact",
        "momentum_x",
        "momentum_y",
        "max_mach",
        "compressional_energy",
        "total_energy",
    ] {
        assert!(h.iter().any(|x| x == c), "missing column {c}");
    }
    assert!((rows[0][1] - 0.25).abs() < 1e-3, "E(0) = {}", rows[0][1]);
    assert!(
        (rows.last().unwrap()[0] - 0.1).abs() < 1e-12,
        "last row must be at t_end"
    );
}

/// The energy budget of inviscid WCSPH (no δ-SPH, shifting or artificial viscosity; Re = ∞,
/// 32², t = 1): the kinetic energy alone falls by 16–18 % (plain SPH's lattice noise turns it
/// into acoustic, compressional energy), while kinetic + EOS energy (`total_energy`) is kept to
/// 4.5 % at CFL 0.25 and 0.53 % at CFL 0.125 (measured 2026-12-16): a time-integration error
/// that falls with dt. Bars: drift < 1 % at CFL 0.125, at least 4× smaller than at 0.25, and
/// 10× smaller than the kinetic change. Catches: an EOS energy of the wrong sign or scale (the
/// compressional part must absorb the 16 % the kinetic part loses, so either leaves a drift of
/// that size), a dt-independent leak. (A missing constant-volume part, `Σ m(1/r − 1)`, would
/// not be caught: in a periodic box it barely changes.)
#[test]
fn inviscid_wcsph_conserves_kinetic_plus_compressional_energy() {
    let dir = tmp("energy-budget");
    let case = root().join("cases/tgv2d.toml");
    let drift = |cfl: &str| {
        let out = dir.join(cfl);
        let c = format!("time.cfl={cfl}");
        let sets = [
            "output.snapshots=false",
            "flow.reynolds=inf",
            "sph.delta_sph=0.0",
            "sph.shifting=0.0",
            "t_end=1.0",
            "resolution=32",
            c.as_str(),
        ];
        run_case(&case, &out, &sets, None).unwrap();
        let k = column(&out.join("energy.csv"), "kinetic_energy");
        let tot = column(&out.join("energy.csv"), "total_energy");
        let worst = |v: &[f64]| v.iter().map(|x| (x - v[0]).abs()).fold(0.0, f64::max) / v[0];
        (worst(&k), worst(&tot))
    };
    let (k1, t1) = drift("0.25");
    let (k2, t2) = drift("0.125");
    assert!(t2 < 0.01, "total-energy drift {t2:.2e} at CFL 0.125");
    assert!(t2 < t1 / 4.0, "drift {t1:.2e} → {t2:.2e} when dt halves");
    assert!(
        k2 > 10.0 * t2 && k1 > 0.1,
        "kinetic change {k1:.2e}, {k2:.2e}"
    );
}

/// `sph.pair_geometry = "stored"`, `"indexed"`, `"indices"` and `"computed"` are the same arithmetic in another order of
/// memory traffic: the energy tables must agree byte for byte in 2D and 3D, with the default
/// scheme's δ-SPH, shifting and derived-field pass all reading the geometry. Catches: a pass
/// reading a stale or mirrored geometry, or a computed path that rounds differently (r² from
/// the squared root, the skin test, the image shift).
#[test]
fn stored_and_computed_pair_geometry_give_the_same_bits() {
    // auto: stored at these sizes in 2D, ∇ρ in its own pass; indexed in 3D where the lanes run
    // (else stored), ∇ρ fused; fused: ∇ρ inside the geometry pass; unfused: auto's list, ∇ρ
    // in its own pass (over an indexed list, each four rows' geometry written to a scratch
    // for the derived lanes); computed: each pass evaluates the kernel over the whole Verlet
    // list (with the SIMD lanes, read as an indexed list whose skin gets W = F = 0); stored and indexed: as named (indexed:
    // x_ij and r recomputed by each pass from the positions, W and F stored; indices: W and F
    // recomputed too, by the force lanes' AVX2 quintic; auto in 3D is indices). Plain 2D:
    // the force lanes' plain set over the indexed rows, alone in its step.
    let plain: &[&str] = &["sph.delta_sph=0", "sph.shifting=0"];
    for (case, sets, more) in [
        ("cases/tgv2d.toml", ["resolution=24", "t_end=0.2"], &[][..]),
        ("cases/tgv2d.toml", ["resolution=24", "t_end=0.2"], plain),
        ("cases/tgv3d.toml", ["resolution=12", "t_end=0.2"], &[][..]),
        // A closure without a pair phase (SDK ≥ 0.5.1) gets no stored geometry: under auto
        // its list is indexed too, its ∇u fused into the geometry pass.
        (
            "cases/tgv3d-eddy.toml",
            ["resolution=12", "t_end=0.2"],
            &[][..],
        ),
        // A closure with a pair phase (the SPS model): stored under auto at this size, and
        // over an indexed list each chunk's geometry written into a window (SDK 0.6).
        (
            "cases/tgv3d.toml",
            ["resolution=12", "t_end=0.2"],
            &["closure.name=\"sps\""][..],
        ),
    ] {
        let pair_closure = !more.is_empty() && more[0].starts_with("closure");
        let mut tables = Vec::new();
        for mode in [
            "auto", "fused", "unfused", "computed", "stored", "indexed", "indices",
        ] {
            let out = tmp(&format!("geometry-{mode}-{}-{}", &case[6..11], more.len()));
            let geometry = match mode {
                "fused" => "sph.fuse_derived=\"on\"".to_string(),
                "unfused" => "sph.fuse_derived=\"off\"".to_string(),
                _ => format!("sph.pair_geometry=\"{mode}\""),
            };
            let mut args = vec![
                sets[0],
                sets[1],
                "output.snapshots=false",
                "spectrum.times=[]",
                &geometry,
            ];
            args.extend_from_slice(more);
            let s = run_case(&root().join(case), &out, &args, None).unwrap();
            tables.push(std::fs::read_to_string(out.join("energy.csv")).unwrap());
            // The layout named is the one that ran: auto in 3D with the lanes is indices
            // (stored for a pair phase while it fits `STORE_MAX_BYTES`), a set layout is
            // itself (fused: auto's), except that a closure's chunk view holds an active
            // list: computed is stored there.
            let layout = s["pair_geometry"].as_str().unwrap().to_string();
            let want = match mode {
                "auto" | "fused" | "unfused" if pair_closure => "stored",
                "auto" | "fused" | "unfused"
                    if case.contains("3d") && tsph::simd() != "baseline" =>
                {
                    "indices"
                }
                "auto" | "fused" | "unfused" => layout.as_str(),
                "computed" if case.contains("eddy") || pair_closure => "stored",
                m => m,
            };
            assert_eq!(layout, want, "{case} {mode}: summary's pair_geometry");
        }
        assert!(tables[0].lines().count() > 3, "{case}: too few rows");
        assert_eq!(tables[0], tables[1], "{case}: fused and separate ∇ρ differ");
        assert_eq!(tables[1], tables[2], "{case}: fused and unfused ∇ρ differ");
        assert_eq!(
            tables[2], tables[3],
            "{case}: auto and computed geometry differ"
        );
        assert_eq!(tables[3], tables[4], "{case}: computed and stored differ");
        assert_eq!(tables[4], tables[5], "{case}: stored and indexed differ");
        assert_eq!(tables[5], tables[6], "{case}: indexed and indices differ");
    }
}

/// The pair passes' AVX2 lanes (`physics::lanes`: the 3D and 2D force loops and the 3D and 2D
/// derived pass, four particles at once; `neighbours::lanes`: the 3D and 2D geometry and the 3D
/// list build, four pairs at once) do the scalar loops' operations lane by lane: with `TSPH_SIMD=off` (the
/// scalar loops) the energy tables must be the same bytes, in 3D and 2D, for the default term
/// set (δ-SPH, shifting), the plain one, the eddy-viscosity closure's (ν_t), δ-LES's (no viscous
/// operator) and SPH-ε's (no continuity term). Catches a lane reading another particle's row or
/// neighbour, a term in another order or fused into an FMA, or a scalar tail not carrying on
/// from the lanes' sums. Where the CPU has AVX-512F the 3D force loop runs eight lanes to the
/// end of each row (`physics/lanes8.rs`), so `TSPH_SIMD=avx2` checks the four-lane loop too; a
/// lane that adds a term past its row's end fails here. So does the diagnostics' ∇u, eight rows
/// at once over the indexed list (`lanes8::grad_v8`): the enstrophy is a column of the table.
#[test]
fn simd_lanes_give_the_scalar_bits() {
    let plain = "--set=sph.delta_sph=0 --set=sph.shifting=0";
    let les = "--set=closure.name=delta_les";
    for (name, case, extra, set) in [
        ("default", "cases/tgv3d.toml", "", "default"),
        ("plain", "cases/tgv3d.toml", plain, "plain"),
        ("eddy", "cases/tgv3d-eddy.toml", "", "eddy"),
        ("δ-LES", "cases/tgv3d.toml", les, "inviscid"),
        (
            "SPH-ε",
            "cases/tgv3d.toml",
            "--set=closure.name=sph_epsilon",
            "own_continuity",
        ),
        ("2D default", "cases/tgv2d.toml", "", "default"),
        ("2D plain", "cases/tgv2d.toml", plain, "plain"),
        ("2D eddy", "cases/tgv2d-eddy.toml", "", "eddy"),
        ("2D δ-LES", "cases/tgv2d.toml", les, "inviscid"),
    ] {
        let mut tables = Vec::new();
        // `avx2`: the four-lane force loop where the CPU would run eight (the same as `on`
        // where it has no AVX-512).
        for simd in ["on", "off", "avx2"] {
            let out = tmp(&format!("lanes-{name}-{simd}"));
            let mut args = vec![
                "run",
                case,
                "--set=resolution=12",
                "--set=t_end=0.3",
                "--set=output.snapshots=false",
                "--set=spectrum.times=[]",
                "--force",
                "--out",
                out.to_str().unwrap(),
            ];
            args.extend(extra.split_whitespace());
            let o = tsph_run(&args, &[("TSPH_SIMD", simd)]);
            assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
            let s = summary(&out);
            // The set the loop ran: one with lanes, else this test would compare the scalar
            // loop with itself.
            assert_eq!(s["force_terms"], set, "{name}: the force loop's term set");
            // On: the lanes, in their AVX-512 copy where this CPU has AVX-512F/VL, with eight
            // lanes in 3D's force loop (`+lanes8`) where it has AVX-512F.
            let want = match simd {
                "on" => tsph::simd(),
                "avx2" => match tsph::simd() {
                    "avx512+lanes8" => "avx512vl+lanes",
                    s => s,
                },
                _ => "avx2",
            };
            if simd == "on" && tsph::simd() != "baseline" {
                assert!(
                    want.contains("+lanes"),
                    "{name}: lanes off by default: {want}"
                );
            }
            if tsph::simd() != "baseline" {
                assert_eq!(s["simd"], want, "{name}: summary's simd");
            }
            tables.push(std::fs::read_to_string(out.join("energy.csv")).unwrap());
        }
        assert!(tables[0].lines().count() > 3, "{name}: too few rows");
        assert_eq!(tables[0], tables[1], "{name}: lanes and scalar loop differ");
        assert_eq!(
            tables[2], tables[1],
            "{name}: four lanes and scalar loop differ"
        );
    }
}
