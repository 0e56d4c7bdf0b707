//! The seed's closures (glm, msph) through the plugin boundary, on the host.

use crate::util::*;
use tsph::sim::Sim;
use tsph_sdk::D2;

fn run_bin(case: &std::path::Path, out: &std::path::Path, threads: &str, extra: &[&str]) -> String {
    let mut args = vec![
        "run",
        case.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let o = tsph_run(&args, &[("RAYON_NUM_THREADS", threads)]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    std::fs::read_to_string(out.join("energy.csv")).unwrap()
}

/// GLM's noise comes from a counter-based stream: the same seed gives bit-identical runs on 1
/// and 2 threads; another seed gives another run. Catches: a thread-local or shared RNG, a
/// stream keyed by the particle index (which changes with the cell sort) instead of its id.
#[test]
fn glm_is_reproducible_across_threads_and_seed_dependent() {
    let dir = tmp("glm-repro");
    let case = write_case(&dir, "g.toml", &small_tgv2d(GLM));
    let a = run_bin(&case, &dir.join("a"), "1", &[]);
    let b = run_bin(&case, &dir.join("b"), "2", &[]);
    assert_eq!(a, b);
    let c = run_bin(&case, &dir.join("c"), "2", &["--set", "seed=2"]);
    assert_ne!(a, c);
    // The noise is active: without it the run differs too.
    let d = run_bin(
        &case,
        &dir.join("d"),
        "2",
        &["--set", "closure.params.noise=false"],
    );
    assert_ne!(a, d);
    let s = summary(&dir.join("a"));
    assert_eq!(s["closure"]["name"], "glm");
    assert!(s["closure"]["library"]
        .as_str()
        .unwrap()
        .ends_with("libglm.so"));
}

fn msph_case(extra_flow: &str) -> String {
    format!(
        "dimension = 2\nresolution = 30\nt_end = 0.2\n[flow]\nkind = \"taylor_green_2d\"\nreynolds = 100.0\n{extra_flow}\n\
         [sph]\ndensity = \"summation\"\n[output]\nevery = 0.01\nsnapshots = false\n[closure]\nname = \"msph\"\n"
    )
}

/// Spread of particle volumes (summation density) before and after 200 steps of a perturbed
/// lattice almost at rest, with p_b = `factor`·ρ0c0². Uniform masses, so that the density
/// spread measures the particles' disorder (kernel-sum masses would hide it at t = 0).
fn msph_relaxation(factor: f64) -> (f64, f64) {
    let dir = tmp(&format!("msph-relax-{factor}"));
    let case = write_case(
        &dir,
        "r.toml",
        &format!(
            "{}[closure.params]\nbackground_pressure_factor = {factor:?}\n",
            msph_case("velocity = 1e-9\nperturbation = 0.3")
        )
        .replace("[sph]\n", "[sph]\nsummation_mass = \"uniform\"\n"),
    );
    let lc = tsph::case::load(&case, &[]).unwrap();
    let plugin = tsph::closures::Plugin::load(&plugin("msph")).unwrap();
    let mut sim = Sim::<D2>::new(&lc.case).unwrap();
    let inst = plugin
        .create(&lc.case.closure.as_ref().unwrap().params, &sim.scene)
        .unwrap();
    sim.attach(inst).unwrap();
    sim.evaluate(0.0).unwrap();
    let spread = |rho: &[f64]| {
        let m = rho.iter().sum::<f64>() / rho.len() as f64;
        (rho.iter().map(|r| (r - m).powi(2)).sum::<f64>() / rho.len() as f64).sqrt() / m
    };
    let s0 = spread(&sim.rho);
    for _ in 0..200 {
        let dt = sim.compute_dt();
        sim.advance(dt).unwrap();
    }
    (s0, spread(&sim.rho))
}

/// A perturbed lattice (almost at rest) relaxes towards uniformity under the background-pressure
/// transport velocity: the spread of particle volumes falls by at least 2×, and by at least 2×
/// more than in the control with p_b = 0 (same pressure and viscous forces, no transport
/// velocity). Catches: the transport shift not applied, or applied with the wrong sign.
#[test]
fn msph_relaxes_a_perturbed_lattice() {
    let (s0, s1) = msph_relaxation(1.0);
    let (c0, c1) = msph_relaxation(0.0);
    eprintln!("volume spread p_b = ρ0c0²: {s0:.4e} -> {s1:.4e}; p_b = 0: {c0:.4e} -> {c1:.4e}");
    assert!(s1 < 0.5 * s0, "spread {s0} -> {s1}");
    assert!(s1 < 0.5 * c1, "p_b = 0 relaxes as well: {c1} vs {s1}");
}

/// mSPH's pair forces are antisymmetric: the periodic TGV keeps its momentum at round-off.
/// Catches: a one-sided volume (V_i² instead of V_i² + V_j²) in the pressure pair term.
#[test]
fn msph_conserves_momentum() {
    let dir = tmp("msph-momentum");
    let case = write_case(&dir, "m.toml", &msph_case("perturbation = 0.1"));
    run_case(&case, &dir.join("out"), &[], None).unwrap();
    // mSPH replaces every host term, so the host's force loop visits no pair.
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("out/summary.json")).unwrap())
            .unwrap();
    assert_eq!(s["force_terms"], "none");
    for c in ["momentum_x", "momentum_y"] {
        // Drift from P(0): with masses solving Σ m_j W_ij = ρ_exact on a perturbed lattice,
        // Σ m u(0) is not exactly 0 (3.7e-4 here), but it must not change.
        let p = column(&dir.join("out/energy.csv"), c);
        let worst = p.iter().fold(0.0f64, |a, b| a.max((b - p[0]).abs()));
        assert!(worst < 1e-13, "{c} drifted by {worst}");
    }
}

/// mSPH's requirements are checked before step 0, naming the key.
#[test]
fn msph_requires_summation_density() {
    let dir = tmp("msph-requires");
    let case = write_case(
        &dir,
        "q.toml",
        &msph_case("").replace("density = \"summation\"", "density = \"continuity\""),
    );
    let e = run_case(&case, &dir.join("out"), &[], None).unwrap_err();
    assert!(e.contains("msph") && e.contains("sph.density"), "{e}");
}

/// max |ε − ε_ref| up to `t_end` and E_c(0) of msph on the 3D Taylor–Green vortex at Re 400,
/// 24³, with the given summation masses and further settings.
fn msph_start(mass: &str, t_end: f64, more: &[&str]) -> (f64, f64) {
    let d = tmp(&format!("msph-start-{mass}-{}", more.join("-")));
    let case = root().join("cases/tgv3d-re400.toml");
    let m = format!("sph.summation_mass={mass}");
    let t = format!("t_end={t_end}");
    let mut sets = vec![
        "closure.name=msph",
        "sph.density=summation",
        "sph.delta_sph=0.0",
        "sph.shifting=0.0",
        "resolution=24",
        "spectrum.times=[]",
        "output.snapshots=false",
        m.as_str(),
        t.as_str(),
    ];
    sets.extend_from_slice(more);
    run_case(&case, &d, &sets, None).unwrap();
    let t = column(&d.join("energy.csv"), "t");
    let eps = column(&d.join("energy.csv"), "dissipation");
    let ec = column(&d.join("energy.csv"), "compressional_energy");
    let reference = tsph::analysis::reference::Curve::read(
        &root().join("reference/tgv3d/pseudospectral_Re400_N128.csv"),
        0,
        2,
    )
    .unwrap();
    let worst = t
        .iter()
        .zip(&eps)
        .map(|(t, e)| (e - reference.at(*t).unwrap()).abs())
        .fold(0.0, f64::max);
    (worst, ec[0])
}

/// Issue 14: a summation-density run starts in the flow's pressure field. With masses solving
/// Σ m_j W_ij = ρ_exact (the default) msph's ε stays within 0.003 of the DNS over t ≤ 0.5
/// (measured 0.0024, the one-sided difference at t = 0) and the start holds only the physical
/// compressional energy (1.1e-4); with uniform masses (the old start) ε is −0.045 at t = 0
/// (measured max error 0.047) and the lattice's kernel-sum error stores 3.1e-2 of EOS energy,
/// a quarter of the kinetic energy. Catches: the masses not set, or set from ρ Δx³ (which keeps
/// the kernel-sum error). Later, at t ≈ 0.8, msph rearranges its particles and ε rises to 7×
/// the DNS: that is the lattice (see the next test).
#[test]
fn msph_starts_in_the_exact_pressure_field() {
    let (e_new, ec_new) = msph_start("kernel_sum", 0.5, &[]);
    let (e_old, ec_old) = msph_start("uniform", 0.5, &[]);
    assert!(e_new < 0.003, "max |ε − ε_ref| over t ≤ 0.5: {e_new}");
    assert!(
        e_old > 0.01,
        "the old start should show its transient: {e_old}"
    );
    assert!(ec_new < 0.01 * ec_old, "E_c(0) {ec_new:e} vs {ec_old:e}");
}

/// Issue 14: the burst at t ≈ 1 is the lattice's, and a glass start removes it. Over t ≤ 1.5
/// (24³) msph started on the perturbed lattice (0.1 Δx) has max |ε − ε_ref| 0.0125 (ε 6× the
/// DNS at t = 1: the lattice's rows collapse under the strain), the same lattice relaxed
/// (`flow.relax`, which returns it to the lattice) 0.0158, and a glass (0.45 Δx, then 300
/// relaxation sweeps) 0.0021, inside the 0.003. Catches: relaxation not run, the flow
/// not resampled at the relaxed positions (ε(0) off), a relaxation that leaves the particles
/// where they were (0.45 Δx unrelaxed blows up at step 2).
#[test]
fn a_glass_start_removes_the_lattice_burst() {
    let (glass, _) = msph_start(
        "kernel_sum",
        1.5,
        &["flow.perturbation=0.45", "flow.relax=300"],
    );
    let (lattice, _) = msph_start("kernel_sum", 1.5, &[]);
    assert!(
        glass < 0.003,
        "glass: max |ε − ε_ref| over t ≤ 1.5 = {glass}"
    );
    assert!(
        lattice > 0.006,
        "lattice: max |ε − ε_ref| over t ≤ 1.5 = {lattice}"
    );
}
