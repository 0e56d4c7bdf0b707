//! Solid walls (Adami, Hu & Adams 2012) on the laminar channel cases: convergence against the
//! series solutions of Morris et al. (1997), no fluid through a wall, mass conserved, the wall
//! stress against the body force, free slip, bad wall set-ups refused, exact restart.

use crate::util::*;
use std::path::Path;

/// The folder `run` wrote for a tag.
fn tmp_dir(tag: &str) -> std::path::PathBuf {
    bin_dir().join("test-tmp").join(tag)
}

fn case_path(name: &str) -> std::path::PathBuf {
    root().join("cases").join(name)
}

fn run(name: &str, tag: &str, sets: &[&str]) -> serde_json::Value {
    let dir = tmp(&format!("walls-{tag}"));
    let mut s = vec!["output.snapshots=false"];
    s.extend_from_slice(sets);
    let sum = run_case(&case_path(name), &dir, &s, None).unwrap();
    assert_eq!(sum["status"], "complete", "{sum}");
    assert_eq!(
        sum["walls"]["crossed"], 0,
        "fluid crossed a wall: {}",
        sum["walls"]
    );
    sum
}

fn err(s: &serde_json::Value, key: &str) -> f64 {
    s["errors"][key]
        .as_f64()
        .unwrap_or_else(|| panic!("no error {key}: {s}"))
}

/// Start-up Poiseuille flow at 10, 20 and 40 particles across, t = 0.25 (the transient): the
/// velocity error falls at order ≥ 1.5 per doubling (measured 1.85 and 1.71). A first-order
/// wall (the wall velocity instead of the ghost velocity in the viscous term, or ghost
/// velocities from the wall particles' own old values) or the η² bias of the default
/// `sph.eta2` (a 0.8 % floor) fail it.
#[test]
fn poiseuille_start_up_converges_at_second_order() {
    let e: Vec<f64> = [10, 20, 40]
        .iter()
        .map(|r| {
            let s = run(
                "poiseuille2d.toml",
                &format!("p{r}"),
                &[&format!("resolution={r}"), "t_end=0.25"],
            );
            err(&s, "velocity_l2")
        })
        .collect();
    for k in 0..2 {
        let order = (e[k] / e[k + 1]).log2();
        assert!(
            order >= 1.5,
            "order {order:.2} between refinements {k}: errors {e:?}"
        );
    }
    assert!(e[2] < 2e-3, "{e:?}");
}

/// Start-up Couette flow (the upper wall's particles moving at U) at 10, 20, 40 across: the
/// energy error over the run falls at order ≥ 1.5 per doubling (measured 2.0 and 1.9), the
/// velocity error at t_end at order ≥ 1 over the two doublings (measured 1.45; it flattens
/// near 3e-4, the sliding wall lattice's stir).
#[test]
fn couette_start_up_converges() {
    let runs: Vec<serde_json::Value> = [10, 20, 40]
        .iter()
        .map(|r| {
            run(
                "couette2d.toml",
                &format!("c{r}"),
                &[&format!("resolution={r}"), "t_end=0.25"],
            )
        })
        .collect();
    let em: Vec<f64> = runs.iter().map(|s| err(s, "energy_max")).collect();
    let ev: Vec<f64> = runs.iter().map(|s| err(s, "velocity_l2")).collect();
    for k in 0..2 {
        let order = (em[k] / em[k + 1]).log2();
        assert!(order >= 1.5, "energy order {order:.2}: {em:?}");
    }
    assert!(
        (ev[0] / ev[2]).log2() >= 2.0,
        "velocity order over 4x: {ev:?}"
    );
    assert!(ev[2] < 1e-3, "{ev:?}");
}

/// Steady Poiseuille flow (t = 1, 20 across): the walls' force balances the body force to
/// within 2 % (measured 4e-5), the wall shear stress is 4νU/L to 1 %, the fluid mass is
/// unchanged to round-off (no particle changed kind or was lost), and the profile's L2 error is below 1 %.
/// The profile statistics (`[statistics]` from t = 0.9) give the exact profile 4Uy(L − y)/L²
/// bin by bin to 1 % of U, in wall units with u_τ = sqrt(gL/2) = 2.
#[test]
fn steady_poiseuille_balances_the_body_force() {
    let s = run("poiseuille2d.toml", "steady", &["statistics.start=0.9"]);
    assert_eq!(s["statistics"]["u_tau_force"], 2.0, "{}", s["statistics"]);
    let csv = tmp_dir("walls-steady").join("profiles.csv");
    let (y, u) = (column(&csv, "y"), column(&csv, "U"));
    assert_eq!(y.len(), 20);
    for (y, u) in y.iter().zip(&u) {
        let exact = 4.0 * y * (1.0 - y);
        // 1 % of U = 1; the first bin is off 0.4 % of U (4 % of its own value: the wall's
        // small slip), the centre 0.4 %.
        assert!((u - exact).abs() < 0.01, "U({y}) = {u}, exact {exact}");
    }
    let up = column(&csv, "U_plus");
    assert!((up[10] - u[10] / 2.0).abs() < 1e-9, "{} {}", up[10], u[10]);
    let w = &s["walls"];
    let fb = w["force_balance"].as_f64().unwrap();
    assert!(fb.abs() < 0.02, "force balance {fb}: {w}");
    let tau = w["shear_stress"].as_f64().unwrap();
    // U = L = 1, Re = 1: ν = 1, τ_w/ρ = 4νU/L = 4.
    assert!((tau / 4.0 - 1.0).abs() < 0.01, "τ_w = {tau}");
    assert!(err(&s, "velocity_l2") < 0.01, "{s}");
    assert_eq!(w["wall_particles"], 120);
    // 400 fluid particles of ρ0 Δx² = 1/400 each.
    let m = w["fluid_mass"].as_f64().unwrap();
    assert!((m - 1.0).abs() < 1e-12, "fluid mass {m}");
}

/// Free-slip walls carry no shear: the body-force-driven fluid accelerates as a plug,
/// u = F t everywhere (F = 8 here), to 0.1 %. A no-slip ghost velocity (or walls in the
/// viscous term) would hold the fluid near the walls back by tens of per cent.
#[test]
fn free_slip_walls_let_a_plug_accelerate() {
    let dir = tmp("walls-free-slip");
    let sum = run_case(
        &case_path("poiseuille2d.toml"),
        &dir,
        &[
            "output.snapshots=false",
            "walls.slip=\"free_slip\"",
            "t_end=0.05",
            // The flow's exact energy is the no-slip one; the growth stop would compare with it.
            "time.energy_growth_limit=0",
        ],
        None,
    )
    .unwrap();
    assert_eq!(sum["walls"]["crossed"], 0);
    let (t, e) = (
        column(&dir.join("energy.csv"), "t"),
        column(&dir.join("energy.csv"), "kinetic_energy"),
    );
    let (t, e) = (t[t.len() - 1], e[e.len() - 1]);
    let plug = 0.5 * (8.0 * t).powi(2);
    assert!(
        (e / plug - 1.0).abs() < 2e-3,
        "E = {e}, plug {plug} at t = {t}"
    );
}

fn refused(text: &str) -> String {
    tsph::case::load_str(text, Path::new("bad.toml"), &[])
        .err()
        .unwrap_or_else(|| panic!("accepted:\n{text}"))
}

/// Bad wall set-ups are refused before step 0, naming the key.
#[test]
fn bad_wall_set_ups_are_refused_with_the_key() {
    let base = |flow: &str, extra: &str, res: u32| {
        format!(
            "dimension = 2\nresolution = {res}\nt_end = 0.1\n[flow]\nkind = \"{flow}\"\nreynolds = 1.0\n{extra}"
        )
    };
    let e = refused(&base("poiseuille_2d", "[walls]\nlayers = 2\n", 20));
    assert!(e.contains("walls.layers") && e.contains("thinner"), "{e}");
    let e = refused(&base("poiseuille_2d", "periodic_length = 4.0\n", 5));
    assert!(
        e.contains("resolution") && e.contains("two kernel supports"),
        "{e}"
    );
    let e = refused(&base("taylor_green_2d", "[walls]\n", 20));
    assert!(e.contains("walls") && e.contains("no walls"), "{e}");
    let e = refused(&base("poiseuille_2d", "body_force = [1.0, 0.0, 0.0]\n", 20));
    assert!(e.contains("flow.body_force"), "{e}");
    let e = refused(&base("couette_2d", "periodic_length = 0.2\n", 20));
    assert!(e.contains("flow.periodic_length"), "{e}");
    let e = refused(&base("couette_2d", "[walls]\nslip = \"sticky\"\n", 20));
    assert!(e.contains("sticky") || e.contains("slip"), "{e}");
    let e = refused(&base("taylor_green_2d", "start = \"rest\"\n", 20));
    assert!(e.contains("flow.start") && e.contains("channel_2d"), "{e}");
    let e = refused(&base("poiseuille_2d", "relax = 10\n", 20));
    assert!(e.contains("flow.relax") && e.contains("periodic"), "{e}");
}

/// A walled run restarted half-way ends bit for bit where the straight run ends (the wall
/// particles' kinds and velocities and the profile accumulators are in the checkpoint).
#[test]
fn restart_with_walls_is_exact() {
    let dir = tmp("walls-restart");
    let c = case_path("couette2d.toml");
    let c = c.to_str().unwrap();
    let (a, b, s) = (dir.join("a"), dir.join("b"), dir.join("s"));
    let common = [
        "--set",
        "resolution=10",
        "--set",
        "output.snapshots=false",
        "--set",
        "statistics.start=0.02",
    ];
    let go = |args: &[&str]| {
        let mut v = args.to_vec();
        v.extend_from_slice(&common);
        let o = tsph_run(&v, &[]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    };
    go(&[
        "run",
        c,
        "--out",
        a.to_str().unwrap(),
        "--set",
        "t_end=0.05",
    ]);
    let o = tsph_run(
        &[
            "run",
            "--restart",
            a.to_str().unwrap(),
            "--out",
            b.to_str().unwrap(),
            "--set",
            "t_end=0.1",
        ],
        &[],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    go(&["run", c, "--out", s.to_str().unwrap(), "--set", "t_end=0.1"]);
    let eb = std::fs::read_to_string(b.join("energy.csv")).unwrap();
    let es = std::fs::read_to_string(s.join("energy.csv")).unwrap();
    assert_eq!(eb, es);
    let prof = |d: &Path| std::fs::read_to_string(d.join("profiles.csv")).unwrap();
    assert_eq!(prof(&b), prof(&s), "profiles differ after a restart");
    let arrays = |d: &Path| tsph::io::checkpoint::read(d).unwrap().1;
    let bits = |a: &tsph::io::checkpoint::Array| -> Vec<u64> {
        match a {
            tsph::io::checkpoint::Array::F64(v) => v.iter().map(|x| x.to_bits()).collect(),
            tsph::io::checkpoint::Array::U64(v) => v.clone(),
        }
    };
    let (xb, xs) = (arrays(&b), arrays(&s));
    assert!(
        xs.iter().any(|a| a.0 == "kind"),
        "no kinds in the checkpoint"
    );
    for (name, v) in &xs {
        let other = &xb.iter().find(|x| &x.0 == name).unwrap().1;
        assert_eq!(bits(other), bits(v), "final state array `{name}` differs");
    }
}

/// A closure that reads the wall distance is refused in a scene without walls, before step 0
/// and naming the need; in a walled scene the same closure runs (the channel's first steps).
#[test]
fn wall_distance_needs_walls() {
    let dir = tmp("walls-need");
    let case = write_case(
        &dir,
        "c.toml",
        &small_tgv2d(
            "[closure]\nname = \"eddy_viscosity\"\n[closure.params]\nwall = \"van_driest\"\nu_tau = 1.0\n",
        ),
    );
    let e = run_case(&case, &dir.join("out"), &[], None).unwrap_err();
    assert!(e.contains("walls"), "{e}");
    let s = run(
        "channel2d-mixing-length.toml",
        "channel-start",
        &["t_end=0.01", "resolution=45", "flow.periodic_length=0.3"],
    );
    assert!(s["errors"]["u_plus"].as_f64().unwrap() < 0.05, "{s}");
}

/// The review's turbulent Poiseuille flow with the van Driest mixing length (Re_τ 180, Δy⁺ = 2,
/// t = 0.2 δ/u_τ from the model's exact solution): the walls' stress balances the body force to
/// 2 % (measured −0.75 %), U⁺ stays within 0.5 % of the exact solution (measured 0.04 %) and
/// the model's own distance from the log law is the 1D solution's (measured 4.7 %, < 6 %). At
/// Δy⁺ = 4 the balance is −3.5 % and fails; so would a wall distance measured from the wrong
/// wall or the first wall layer instead of the wall surface.
#[test]
fn mixing_length_channel_holds_its_solution_at_dy_plus_2() {
    let s = run("channel2d-mixing-length.toml", "channel", &["t_end=0.2"]);
    let fb = s["walls"]["force_balance"].as_f64().unwrap();
    assert!(fb.abs() < 0.02, "force balance {fb}: {}", s["walls"]);
    assert!(err(&s, "u_plus") < 0.005, "{s}");
    assert!(err(&s, "log_law") < 0.06, "{s}");
}

/// The k–ε closure with log-law wall functions on the coarse channel (Re_τ 1000, 20 particles
/// across, first layer at y⁺ = 50, free-slip walls, from the mixing-length U and the log-layer
/// equilibrium k, ε), t = 1 δ/u_τ: U⁺ within 5 % of the log law over 30 < y⁺ < 300 (measured
/// 2.9 % at t = 5) and the walls' (the wall function's) stress within 10 % of the body force
/// (measured +4 %). Catches a wall function that drags with u_k² instead of u_k u* (or with the
/// wrong layer thickness), and k–ε without its wall stress (free-slip walls then drag nothing).
#[test]
fn k_epsilon_channel_holds_the_log_law() {
    let s = run("channel2d-k-epsilon.toml", "k-eps", &["t_end=1"]);
    assert!(err(&s, "log_law") < 0.05, "{s}");
    let fb = s["walls"]["force_balance"].as_f64().unwrap();
    assert!(fb.abs() < 0.1, "force balance {fb}: {}", s["walls"]);
}

/// `flow.start = "rest"`: the k–ε channel (k, ε at their small uniform defaults) started from
/// rest accelerates as a plug away from the walls, U = g t: the ten centre bins' U averaged
/// over t in [0.4, 0.5] within 0.1 % of g·0.45 (measured 1e-8; the first bin 0.6 % low) (g = u_τ²/δ = 1; laminar diffusion reaches
/// √(νt) ≈ 0.02 δ from a wall by then, the first bin's centre is at 0.05 δ). A start from the
/// mixing-length solution (U_c⁺ ≈ 20) or a lost body force fails it. That the run reaches the
/// solution-started steady state is docs/results/channel/from-rest (t = 150, too long here).
#[test]
fn a_channel_started_from_rest_accelerates_as_a_plug() {
    let s = run(
        "channel2d-k-epsilon.toml",
        "rest",
        &[
            "flow.start=\"rest\"",
            "closure.params.equilibrium=false",
            "t_end=0.5",
            "statistics.start=0.4",
        ],
    );
    assert_eq!(s["effective_case"]["flow"]["start"], "rest", "{s}");
    let u = column(&tmp_dir("walls-rest").join("profiles.csv"), "U");
    assert_eq!(u.len(), 20);
    for (b, u) in u.iter().enumerate().take(15).skip(5) {
        assert!(
            (u / 0.45 - 1.0).abs() < 1e-3,
            "bin {b}: U = {u}, g t = 0.45"
        );
    }
}

/// Fluid at rest between walls under gravity across the channel (Adami et al. 2012 §6's
/// hydrostatic check, here closed by both walls): after settling the mean pressure of every
/// wall-normal bin lies on p = p_0 − ρ0 g y, slope within 2 % and every bin within 1 % of ρ0gH
/// of the fitted line, the first and last bins included. Without the (g − a_w)·Σρ r W term of
/// the wall pressure the bins next to the walls leave the line.
#[test]
fn hydrostatic_pressure_between_walls() {
    let s = run(
        "couette2d.toml",
        "hydrostatic",
        &[
            // A wall velocity of 1e-6 and Re = 1e-6: ν = 1, a fluid practically at rest.
            "flow.velocity=1e-6",
            "flow.reynolds=1e-6",
            "flow.body_force=[0.0, -1.0, 0.0]",
            "t_end=3",
            "statistics.start=2",
            // The Couette exact energy is ~0: the growth stop would compare with it.
            "time.energy_growth_limit=0",
        ],
    );
    let csv = tmp_dir("walls-hydrostatic").join("profiles.csv");
    let (y, p) = (column(&csv, "y"), column(&csv, "p"));
    let n = y.len() as f64;
    let (my, mp) = (y.iter().sum::<f64>() / n, p.iter().sum::<f64>() / n);
    let slope = y
        .iter()
        .zip(&p)
        .map(|(a, b)| (a - my) * (b - mp))
        .sum::<f64>()
        / y.iter().map(|a| (a - my).powi(2)).sum::<f64>();
    // ρ0 = 1, g = 1: dp/dy = −1.
    assert!((slope + 1.0).abs() < 0.02, "dp/dy = {slope}");
    for (a, b) in y.iter().zip(&p) {
        let off = b - (mp + slope * (a - my));
        assert!(
            off.abs() < 0.01,
            "p({a}) is {off:+.4} off the hydrostatic line"
        );
    }
    let fb = s["walls"]["force"][1].as_f64().unwrap();
    assert!(
        (fb - 1.0).abs() < 0.01,
        "walls hold the fluid's weight: {fb}"
    );
    // The stored state (checkpoint, snapshots) carries the walls' current pressure: the first
    // wall layer below and above the fluid lies on the same hydrostatic line within 1 % of
    // ρ0gH (a state that kept the walls' step-0 density, ρ0, would show p = 0 on both).
    let (_, a) = tsph::io::checkpoint::read(&tmp_dir("walls-hydrostatic")).unwrap();
    let get = |name: &str| -> Vec<f64> {
        match &a.iter().find(|x| x.0 == name).unwrap().1 {
            tsph::io::checkpoint::Array::F64(v) => v.clone(),
            tsph::io::checkpoint::Array::U64(v) => v.iter().map(|&k| k as f64).collect(),
        }
    };
    let (pos, rho, kind) = (get("pos"), get("rho"), get("kind"));
    let c = &s["effective_case"];
    let (c0, dx) = (
        c["sph"]["c0"].as_f64().unwrap(),
        1.0 / c["resolution"].as_f64().unwrap(),
    );
    assert_eq!(
        c["eos"]["gamma"].as_f64(),
        Some(1.0),
        "p = c0²(ρ − ρ0) below"
    );
    let offset = s["walls"]["layers"].as_f64().unwrap() * dx;
    for (yw, side) in [(-0.5 * dx, "lower"), (1.0 + 0.5 * dx, "upper")] {
        let layer: Vec<f64> = (0..rho.len())
            .filter(|&i| kind[i] == 1.0 && (pos[2 * i + 1] - offset - yw).abs() < 1e-9)
            .map(|i| c0 * c0 * (rho[i] - 1.0))
            .collect();
        assert!(!layer.is_empty(), "no {side} wall layer at y = {yw}");
        let pw = layer.iter().sum::<f64>() / layer.len() as f64;
        let line = mp + slope * (yw - my);
        assert!(
            (pw - line).abs() < 0.01,
            "{side} wall p = {pw:.4}, hydrostatic line {line:.4}"
        );
    }
}

/// The same start-up Poiseuille flow in 3D (walls normal to y, periodic in x and z, 12 particles
/// along each periodic edge): the 1D solution holds, the error falls at order ≥ 1.5 from 10 to
/// 20 across (measured 1.93) and stays within 15 % of the 2D error at 20 (3D 0.0043, 2D
/// 0.0048: the 3D quintic kernel). Checks the wall layout, wall particles and wall pass in 3D.
#[test]
fn poiseuille_in_3d_converges_like_2d() {
    let e: Vec<f64> = [(10, "1.2"), (20, "0.6")]
        .iter()
        .map(|(r, pl)| {
            let s = run(
                "poiseuille2d.toml",
                &format!("p3d{r}"),
                &[
                    "dimension=3",
                    "flow.kind=\"poiseuille_3d\"",
                    &format!("flow.periodic_length={pl}"),
                    &format!("resolution={r}"),
                    "t_end=0.25",
                ],
            );
            err(&s, "velocity_l2")
        })
        .collect();
    let order = (e[0] / e[1]).log2();
    assert!(order >= 1.5, "3D order {order:.2}: {e:?}");
    assert!(
        (e[1] / 0.00475 - 1.0).abs() < 0.15,
        "3D error at 20 across: {}",
        e[1]
    );
}

/// The 3D channel (issue 10) starts and holds its walls: at 12 particles across (t = 0.02
/// δ/u_τ) no fluid particle leaves the channel, the run is stable, and the disturbance is in
/// the field: the largest plane-averaged w'w' is that of the analytic disturbance, A²g'²/4 =
/// 0.84 u_τ² at η = −1/√3 (measured 0.66 averaged over t ≤ 0.02, after the start's acoustic
/// adjustment: the disturbance starts without its pressure), where the mean profile alone
/// gives none. Catches a 3D flow without its disturbance, walls not built along y in 3D, a box
/// that joins the two walls across the periodic seam.
#[test]
fn channel_3d_starts_with_its_disturbance_inside_its_walls() {
    let s = run(
        "channel3d-180.toml",
        "channel3d",
        &[
            "t_end=0.02",
            "resolution=12",
            "statistics.start=0.01",
            "output.every=0.01",
        ],
    );
    assert!(s["errors"]["log_law"].as_f64().is_some(), "{s}");
    let (h, rows) = csv(&tmp_dir("walls-channel3d").join("profiles.csv"));
    let ww = h.iter().position(|c| c == "ww").unwrap();
    let peak = rows.iter().map(|r| r[ww]).fold(0.0, f64::max);
    assert!((0.4..1.0).contains(&peak), "largest w'w' {peak}");
}

/// A fluid particle has crossed a wall when its centre is past the first wall layer's: moved
/// 0.4 Δx beyond the lower wall's surface (still short of that layer, where the wall's
/// pressure pushes it back) the state is sound, 0.6 Δx beyond it (past the layer) the check
/// names it; the same above the upper wall.
#[test]
fn a_particle_crosses_a_wall_past_its_first_layer() {
    use tsph_sdk::{Vector, D2};
    let lc = tsph::case::load(&case_path("poiseuille2d.toml"), &[]).unwrap();
    let mut sim = tsph::sim::Sim::<D2>::new(&lc.case).unwrap();
    let w = sim.layout.walls.unwrap();
    let dx = w.offset / w.layers as f64;
    let (lo, hi) = (w.offset, w.offset + sim.layout.fluid_box[1]);
    let i = (0..sim.n()).find(|&i| sim.is_fluid(i)).unwrap();
    assert!(sim.check_state().is_none());
    for (y, crossed) in [
        (lo - 0.4 * dx, false),
        (lo - 0.6 * dx, true),
        (hi + 0.4 * dx, false),
        (hi + 0.6 * dx, true),
    ] {
        sim.pos[i].set(1, y);
        let c = sim.check_state();
        assert_eq!(
            c.as_ref().map(|c| c.check.as_str()),
            crossed.then_some("fluid particle crossed a wall"),
            "particle at y = {y} (surfaces {lo}, {hi}, Δx {dx})"
        );
        if crossed {
            assert_eq!(c.unwrap().particles, vec![sim.id[i]]);
        }
    }
}

/// `walls.continuity`: a solenoidal field that satisfies no-slip at both walls, ψ = sin(kx)
/// y²(1 − y)² (u = ψ_y, v = −ψ_x, streaks varying along the wall as in a turbulent channel).
/// Its exact dρ/dt is zero. The no-slip ghost velocity mirrors both components with a sign, a
/// field whose divergence is −2∂u/∂x: as a wall neighbour's continuity term it compresses and
/// expands the first fluid layers. `normal` keeps only the wall-normal part (the mirrored v,
/// the solenoidal continuation). Measured: max |dρ/dt| over the fluid, printed below.
#[test]
fn normal_wall_continuity_sees_no_ghost_compression() {
    use tsph_sdk::{Vector, D2};
    let rate = |mode: &str| -> (f64, f64) {
        let sets = vec![format!("walls.continuity=\"{mode}\"")];
        let lc = tsph::case::load(&case_path("poiseuille2d.toml"), &sets).unwrap();
        let mut sim = tsph::sim::Sim::<D2>::new(&lc.case).unwrap();
        let w = sim.layout.walls.unwrap();
        let k = 2.0 * std::f64::consts::PI / sim.layout.fluid_box[0];
        for i in 0..sim.n() {
            if sim.is_fluid(i) {
                let (x, y) = (sim.pos[i].get(0), sim.pos[i].get(1) - w.offset);
                let (g, g1) = (
                    y * y * (1.0 - y) * (1.0 - y),
                    2.0 * y * (1.0 - y) * (1.0 - 2.0 * y),
                );
                sim.vel[i].set(0, (k * x).sin() * g1);
                sim.vel[i].set(1, -k * (k * x).cos() * g);
            }
        }
        sim.evaluate(0.0).unwrap();
        let support = sim.kernel.support;
        let max = |near: bool| {
            (0..sim.n())
                .filter(|&i| sim.is_fluid(i))
                .filter(|&i| {
                    let y = sim.pos[i].get(1) - w.offset;
                    (y.min(1.0 - y) < support) == near
                })
                .map(|i| sim.drho[i].abs())
                .fold(0.0, f64::max)
        };
        (max(true), max(false))
    };
    let ((normal, inner), (ghost, _), (mirror, _)) =
        (rate("normal"), rate("ghost"), rate("mirror"));
    eprintln!("max |dρ/dt| within a support of the walls: normal {normal:e}, ghost {ghost:e}, mirror {mirror:e}; interior {inner:e}");
    // Measured 0.025, 0.089 and 0.038 (interior 7e-6). `normal` drops the wall side's share of
    // ∂u/∂x; `mirror` restores it with the right sign but too large: ũ is one Shepard average
    // per wall particle, the fluid's velocity about a support from the wall whatever the
    // particle's depth, not the field at its mirror point, so the even extension overshoots.
    assert!(ghost > 3.0 * normal, "normal {normal:e}, ghost {ghost:e}");
    assert!(
        ghost > 2.0 * mirror && mirror > normal,
        "normal {normal:e}, mirror {mirror:e}, ghost {ghost:e}"
    );
    assert!(inner < 1e-4, "interior {inner:e}");
}

/// `tsph compare` and `tsph collect` over channel runs draw every run's profiles on one plot,
/// U⁺(y⁺) with the log law and the reference DNS, and the Reynolds stresses only where the case
/// has a reference for them (a Taylor–Green table has neither, `plugins.rs`). The two runs
/// (mixing length and none, t = 0.05 δ/u_τ at Δy⁺ = 4) differ, so the plot holds two curves.
#[test]
fn compare_and_collect_draw_the_profiles_of_every_channel_run() {
    let out = tmp("walls-compare-profiles");
    let ml = "eddy_viscosity:wall=van_driest,u_tau=1,mixing_length=1000";
    let case = case_path("channel2d-mixing-length.toml");
    let mut args = vec!["compare", case.to_str().unwrap()];
    for s in [
        "resolution=90",
        "flow.periodic_length=0.16",
        "t_end=0.05",
        "statistics.start=0",
        "output.snapshots=false",
    ] {
        args.extend(["--set", s]);
    }
    args.extend([
        "--closure",
        "none",
        "--closure",
        ml,
        "--out",
        out.to_str().unwrap(),
    ]);
    let o = tsph_cmd(&args, &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(out.join("profiles.png").exists());
    // The 2D case names no reference stresses: no stress plot.
    assert!(!out.join("stresses.png").exists());
    let table = out.join("collected");
    let runs = [
        format!("{}=none", out.join("none").display()),
        format!(
            "{}=mixing length",
            out.join(tsph::report::compare::variant_dir(ml)).display()
        ),
    ];
    let o = tsph_cmd(
        &[
            "collect",
            &runs[0],
            &runs[1],
            "--out",
            table.to_str().unwrap(),
        ],
        &[],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(table.join("profiles.png").exists());
}

/// δ-LES-SPH between walls: laminar start-up Poiseuille flow at 20 across, t = 0.25, against
/// the series solution. The plugin's default viscous operator, the paper's Monaghan–Cleary–
/// Gingold form, is 17 % weak with the quintic at h = Δx (tests/terms.rs), and here the flow
/// is set by viscosity: measured velocity L2 0.093 (0.0048 for the host alone, Morris form).
/// `viscosity = "morris"` brings it to 0.0076. Asserted: the Morris option within 1.5 % and
/// within 2× the host's own error, and the MCG default at least 5 % off (so a change of that
/// default, or a Morris option that still takes the MCG path, shows here).
#[test]
fn delta_les_between_walls_needs_the_morris_operator_at_h_dx() {
    let host = err(
        &run("poiseuille2d.toml", "dles-none", &["t_end=0.25"]),
        "velocity_l2",
    );
    let les = |tag: &str, visc: &str| {
        let v = format!("closure.params.viscosity=\"{visc}\"");
        let sets = ["t_end=0.25", "closure.name=\"delta_les\"", v.as_str()];
        err(&run("poiseuille2d.toml", tag, &sets), "velocity_l2")
    };
    let (mcg, morris) = (les("dles-mcg", "mcg"), les("dles-morris", "morris"));
    assert!(
        morris < 0.015 && morris < 2.0 * host,
        "morris {morris} host {host}"
    );
    assert!(mcg > 0.05, "mcg {mcg} (host {host}, morris {morris})");
}

/// The Monaghan–Cleary–Gingold viscous form needs a third of Morris's viscous time step (its
/// longitudinal modes decay at 3νk²; scheme/mod.rs), and past its limit it does not blow up:
/// it gains energy. On the Poiseuille start-up at t = 0.25 (20 across) the host's MCG form
/// gave velocity L2 0.355 at the old default bound 0.125 h²/ν and 0.0914 at 0.09 h²/ν and
/// below; δ-LES-SPH's MCG default 0.107 (its ν_δ bound shortening the step) and 0.093 with a
/// short step. Asserted: with the default bounds, halving the step (the host's `time.viscous`,
/// the plugin's `dt_viscous`) moves each error by less than 0.002 (measured: 0 to 4 digits).
/// Catches: an MCG bound that lost its κ = 3, in the host or in the plugin.
#[test]
fn the_mcg_viscous_operator_runs_at_a_stable_step() {
    let mcg = "sph.viscosity=\"monaghan_cleary\"";
    let host = |tag: &str, extra: &[&str]| {
        let mut sets = vec!["t_end=0.25", mcg];
        sets.extend(extra);
        err(&run("poiseuille2d.toml", tag, &sets), "velocity_l2")
    };
    let (h1, h2) = (
        host("mcg-dt1", &[]),
        host("mcg-dt2", &["time.viscous=0.0625"]),
    );
    assert!(
        (h1 - h2).abs() < 0.002,
        "host MCG: {h1} at the default step, {h2} at half"
    );
    let les = |tag: &str, extra: &[&str]| {
        let mut sets = vec!["t_end=0.25", "closure.name=\"delta_les\""];
        sets.extend(extra);
        err(&run("poiseuille2d.toml", tag, &sets), "velocity_l2")
    };
    let half = format!("closure.params.dt_viscous={}", 0.125 / 6.0);
    let (l1, l2) = (les("dles-dt1", &[]), les("dles-dt2", &[half.as_str()]));
    assert!(
        (l1 - l2).abs() < 0.002,
        "delta_les MCG: {l1} at the default step, {l2} at half"
    );
}
