//! Closures through the real plugin boundary.

use crate::util::*;

const EDDY: &str = "[closure]\nname = \"eddy_viscosity\"\n[closure.params]\n";

fn energy(dir: &std::path::Path) -> String {
    std::fs::read_to_string(dir.join("energy.csv")).unwrap()
}

/// With L_m = 0 the closure adds ν_t = 0 exactly, so the run is bit-identical to standard SPH.
/// Catches: the host changing anything else when a closure is attached (an extra derived pass
/// feeding back, a different gradient operator, a dt limit).
#[test]
fn eddy_viscosity_with_zero_mixing_length_is_identical_to_no_closure() {
    let dir = tmp("eddy-zero");
    let none = write_case(&dir, "none.toml", &small_tgv2d(""));
    let zero = write_case(
        &dir,
        "zero.toml",
        &small_tgv2d(&format!("{EDDY}mixing_length_dx = 0.0\n")),
    );
    run_case(&none, &dir.join("none"), &[], None).unwrap();
    let s = run_case(&zero, &dir.join("zero"), &[], None).unwrap();
    assert_eq!(s["closure"]["name"], "eddy_viscosity");
    assert!(s["closure"]["library"]
        .as_str()
        .unwrap()
        .ends_with("libeddy_viscosity.so"));
    // Every column but `dissipation_model` (0 with an eddy viscosity, NaN without one).
    let strip = |d: &str| -> String {
        let (h, rows) = csv(&dir.join(d).join("energy.csv"));
        let k = h.iter().position(|c| c == "dissipation_model").unwrap();
        rows.iter()
            .map(|r| {
                r.iter()
                    .enumerate()
                    .filter(|(i, _)| *i != k)
                    .map(|(_, x)| format!("{:e}", x))
                    .collect::<Vec<_>>()
                    .join(",")
            })
            .collect::<Vec<_>>()
            .join("\n")
    };
    assert_eq!(strip("none"), strip("zero"));
    assert!(column(&dir.join("zero/energy.csv"), "dissipation_model")
        .iter()
        .all(|&x| x == 0.0));
}

/// With L_m > 0 the extra viscosity ν_t = L_m²|S| dissipates more: E(t_end) is lower, and the
/// energy lost grows with L_m. ν_t is in the snapshots. Catches: ν_t computed but not applied
/// (the host's `apply_eddy_viscosity` path), applied with the wrong sign.
#[test]
fn eddy_viscosity_decays_faster_and_writes_nu_t() {
    let dir = tmp("eddy-positive");
    let none = write_case(&dir, "none.toml", &small_tgv2d(""));
    run_case(&none, &dir.join("none"), &[], None).unwrap();
    let e_none = *column(&dir.join("none/energy.csv"), "kinetic_energy")
        .last()
        .unwrap();
    let mut last = e_none;
    for (k, lm) in ["0.02", "0.04"].iter().enumerate() {
        let case = write_case(
            &dir,
            &format!("lm{k}.toml"),
            &small_tgv2d(&format!("{EDDY}mixing_length = {lm}\n")),
        );
        let out = dir.join(format!("lm{k}"));
        run_case(&case, &out, &["output.snapshots=true"], None).unwrap();
        let e = *column(&out.join("energy.csv"), "kinetic_energy")
            .last()
            .unwrap();
        assert!(e < last, "L_m = {lm}: E = {e} is not below {last}");
        last = e;
        let vtu = std::fs::read_to_string(out.join("snapshot_00001.vtu")).unwrap();
        assert!(
            vtu.contains("Name=\"nu_t\""),
            "nu_t missing from the snapshot"
        );
        let pvd = std::fs::read_to_string(out.join("snapshots.pvd")).unwrap();
        assert!(pvd.contains("snapshot_00001.vtu"));
    }
    // The extra dissipation is a real effect, not round-off: at least 1 % of E.
    assert!(last < 0.99 * e_none, "E = {last} vs {e_none}");
}

/// The same plugin linked into this test as an rlib and loaded from its .so give identical results.
#[test]
fn linked_and_dlopened_plugin_give_identical_results() {
    let dir = tmp("linked-vs-dlopen");
    let case = write_case(
        &dir,
        "c.toml",
        &small_tgv2d(&format!("{EDDY}mixing_length = 0.03\n")),
    );
    let a = run_case(&case, &dir.join("dl"), &[], None).unwrap();
    let b = run_case(
        &case,
        &dir.join("linked"),
        &[],
        Some(eddy_viscosity::root_module()),
    )
    .unwrap();
    assert!(a["closure"]["library"].is_string());
    assert!(b["closure"]["library"].is_null());
    assert_eq!(energy(&dir.join("dl")), energy(&dir.join("linked")));
}

/// Two different plugins load side by side in one process (abi_stable's caching loader would
/// return the first for both).
#[test]
fn two_plugins_load_in_one_process() {
    let a = tsph::closures::Plugin::load(&plugin("eddy_viscosity")).unwrap();
    let b = tsph::closures::Plugin::load(&plugin("faulty")).unwrap();
    assert_eq!(a.info.name, "eddy_viscosity");
    assert_eq!(b.info.name, "faulty");
    assert_eq!(a.info.sdk_version, tsph_sdk::SDK_VERSION);
    let defaults: Vec<_> = a
        .info
        .params
        .iter()
        .map(|p| (p.key.as_str(), p.default.as_str()))
        .collect();
    assert!(defaults.contains(&("mixing_length", "0.0")), "{defaults:?}");
}

/// `tsph plugins` lists what is on the path, with version and parameters.
#[test]
fn plugins_command_lists_closures_with_parameters() {
    let o = tsph_cmd(&["plugins"], &[]);
    let s = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success());
    assert!(s.contains("eddy_viscosity 0.1.0"), "{s}");
    assert!(s.contains("param mixing_length"), "{s}");
}

/// A case can load a library by file name, found on TSPH_PLUGIN_PATH.
#[test]
fn library_by_file_name_is_found_on_the_plugin_path() {
    let dir = tmp("by-library");
    // A renamed copy in a folder of its own can only be found through TSPH_PLUGIN_PATH.
    let libs = dir.join("libs");
    std::fs::create_dir_all(&libs).unwrap();
    std::fs::copy(plugin("eddy_viscosity"), libs.join("libev_copy.so")).unwrap();
    let case = write_case(
        &dir,
        "c.toml",
        &small_tgv2d(
            "[closure]\nlibrary = \"libev_copy.so\"\n[closure.params]\nmixing_length = 0.01\n",
        ),
    );
    let out = dir.join("out");
    let o = tsph_cmd(
        &[
            "run",
            case.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--quiet",
        ],
        &[("TSPH_PLUGIN_PATH", libs.to_str().unwrap())],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(summary(&out)["closure"]["name"], "eddy_viscosity");
}

/// `tsph compare` writes the table (one row per closure, best figures marked) and the plots.
#[test]
fn compare_writes_table_and_plots() {
    let dir = tmp("compare");
    let out = dir.join("out");
    let bins = bin_dir();
    let o = tsph_cmd(
        &[
            "compare",
            "cases/tgv2d.toml",
            "--closure",
            "none",
            "--closure",
            "eddy_viscosity",
            "--closure",
            "msph",
            "--closure",
            "no_such_closure",
            "--set",
            "resolution=25",
            "--set",
            "t_end=0.2",
            "--set",
            "output.snapshots=false",
            "--plugin-dir",
            bins.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
        &[],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (h, _) = (
        std::fs::read_to_string(out.join("compare.csv")).unwrap(),
        (),
    );
    let lines: Vec<&str> = h.lines().collect();
    assert_eq!(lines.len(), 5, "{h}");
    // Every record parses to the header's width (msph's `adjusted` cell holds quotes and the
    // refusal's reason may hold commas: both must be escaped).
    let width = csv_record(lines[0]).len();
    for l in &lines {
        assert_eq!(csv_record(l).len(), width, "{l}");
    }
    let msph = csv_record(lines[3]);
    let adjusted = csv_record(lines[0])
        .iter()
        .position(|c| c == "adjusted")
        .unwrap();
    assert_eq!(msph[adjusted], "sph.density=\"summation\"", "{}", lines[3]);
    for col in [
        "wall_s",
        "particle_steps_per_s",
        "error_decay_rate",
        "error_kinetic_energy",
        "error_velocity_l2",
        "best_in",
    ] {
        assert!(lines[0].contains(col), "missing {col}: {}", lines[0]);
    }
    assert!(lines[1].starts_with("none,none,complete,"), "{}", lines[1]);
    assert!(
        lines[2].starts_with("eddy_viscosity,eddy_viscosity,complete,"),
        "{}",
        lines[2]
    );
    // The failing closure keeps its row, with the reason.
    assert!(
        lines[4].contains("refused") && lines[4].contains("libno_such_closure.so"),
        "{}",
        lines[4]
    );
    // The extra eddy viscosity dissipates: standard SPH has the smaller kinetic-energy error here,
    // and it is marked best in that column.
    let md = std::fs::read_to_string(out.join("compare.md")).unwrap();
    assert!(md.contains("**"), "{md}");
    assert!(lines[1].contains("error_kinetic_energy"), "{}", lines[1]);
    for png in ["energy.png", "dissipation.png", "pareto.png"] {
        let bytes = std::fs::read(out.join(png)).unwrap();
        assert!(
            bytes.len() > 10_000 && bytes.starts_with(b"\x89PNG"),
            "{png}"
        );
    }
}

/// `tsph sweep` over resolution: error falls and cost rises, on one table and one plot.
#[test]
fn sweep_over_resolution_trades_cost_for_accuracy() {
    let dir = tmp("sweep");
    let out = dir.join("out");
    let o = tsph_cmd(
        &[
            "sweep",
            "cases/tgv2d.toml",
            "--set",
            "resolution=16,32",
            "--set",
            "t_end=0.25",
            "--set",
            "output.snapshots=false",
            "--out",
            out.to_str().unwrap(),
        ],
        &[],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let csv = out.join("sweep.csv");
    let text = std::fs::read_to_string(&csv).unwrap();
    let rows: Vec<&str> = text.lines().skip(1).collect();
    assert_eq!(rows.len(), 2, "{text}");
    let head: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let col = |r: &str, name: &str| -> f64 {
        let k = head.iter().position(|c| *c == name).unwrap();
        r.split(',').nth(k).unwrap().parse().unwrap()
    };
    assert!(col(rows[1], "error_velocity_l2") < col(rows[0], "error_velocity_l2"));
    // Cost by a measure that does not depend on the machine's load: twice the resolution needs
    // twice the steps (acoustic CFL), on four times the particles.
    assert!(
        col(rows[1], "steps") > 1.8 * col(rows[0], "steps"),
        "{text}"
    );
    // A second sweep into the same folder is refused without --force (nothing overwritten).
    let again = tsph_cmd(
        &[
            "sweep",
            "cases/tgv2d.toml",
            "--set",
            "resolution=16",
            "--out",
            out.to_str().unwrap(),
        ],
        &[],
    );
    let err = String::from_utf8_lossy(&again.stderr);
    assert_eq!(again.status.code(), Some(1), "{err}");
    assert!(err.contains("--force"), "{err}");
    assert_eq!(std::fs::read_to_string(&csv).unwrap(), text);
    assert!(std::fs::read(out.join("pareto.png"))
        .unwrap()
        .starts_with(b"\x89PNG"));
}

/// `tsph sweep` reports each run as complete or "unstable at step N, t = …: <check>"; the
/// comparison carries on past the unstable one.
#[test]
fn sweep_reports_unstable_runs_with_the_reason() {
    let dir = tmp("sweep-unstable");
    let case = write_case(
        &dir,
        "s.toml",
        &small_tgv2d("[sweep]\nset = [\"time.cfl=2.0,0.25\"]\n")
            .replace("t_end = 0.1", "t_end = 0.3")
            .replace("reynolds = 100.0", "reynolds = inf"),
    );
    let out = dir.join("out");
    let o = tsph_cmd(
        &[
            "sweep",
            case.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
        &[],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(out.join("sweep.csv")).unwrap();
    let rows: Vec<&str> = text.lines().skip(1).collect();
    assert_eq!(rows.len(), 2, "{text}");
    assert!(
        rows[0].contains(",unstable,") && rows[0].contains("unstable at step"),
        "{}",
        rows[0]
    );
    assert!(rows[1].contains(",complete,"), "{}", rows[1]);
}

/// `compare --resume` reuses complete runs and reruns only what did not finish.
#[test]
fn compare_resume_reuses_complete_runs() {
    let dir = tmp("compare-resume");
    let out = dir.join("out");
    let bins = bin_dir();
    let args = |resume: bool| {
        let mut a = vec![
            "compare",
            "cases/tgv2d.toml",
            "--closure",
            "none",
            "--closure",
            "no_such_closure",
            "--set",
            "resolution=20",
            "--set",
            "t_end=0.05",
            "--set",
            "output.snapshots=false",
            "--plugin-dir",
            bins.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ];
        if resume {
            a.push("--resume");
        }
        tsph_cmd(
            &a.iter()
                .map(|s| s.to_string())
                .collect::<Vec<_>>()
                .iter()
                .map(|s| s.as_str())
                .collect::<Vec<_>>(),
            &[],
        )
    };
    assert!(args(false).status.success());
    let o = args(true);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert_eq!(err.matches("reusing the complete run").count(), 1, "{err}");
    assert!(err.contains("running no_such_closure"), "{err}");
    let table = std::fs::read_to_string(out.join("compare.csv")).unwrap();
    assert!(
        table.lines().nth(1).unwrap().contains(",complete,"),
        "{table}"
    );
    // A run made before a key existed (its stored case lacks `flow.start`) is the same case
    // when the key's default is what this run would use: reused, the key named.
    let path = out.join("none").join("summary.json");
    let mut summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    let flow = summary["effective_case"]["flow"].as_object_mut().unwrap();
    assert!(flow.remove("start").is_some(), "{summary}");
    std::fs::write(&path, serde_json::to_string_pretty(&summary).unwrap()).unwrap();
    let o = args(true);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("predates key(s) flow.start"), "{err}");
    assert_eq!(err.matches("reusing the complete run").count(), 1, "{err}");
    // … and the rest of the stored case must still match this run's.
    let mut summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    let sph = summary["effective_case"]["sph"].as_object_mut().unwrap();
    sph.insert("delta_sph".into(), serde_json::json!(0.05));
    std::fs::write(&path, serde_json::to_string_pretty(&summary).unwrap()).unwrap();
    let o = args(true);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(!err.contains("reusing"), "{err}");
    // Other --set values: the earlier run is not reused. And when every variant fails, the
    // command says so with a non-zero exit.
    let o = tsph_cmd(
        &[
            "compare",
            "cases/tgv2d.toml",
            "--closure",
            "none",
            "--closure",
            "no_such_closure",
            "--set",
            "resolution=22",
            "--set",
            "t_end=0.05",
            "--set",
            "output.snapshots=false",
            "--plugin-dir",
            bins.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--resume",
        ],
        &[],
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(!err.contains("reusing"), "{err}");
    assert!(err.contains("another case or other settings"), "{err}");
    let o = tsph_cmd(
        &[
            "compare",
            "cases/tgv2d.toml",
            "--closure",
            "no_such_closure",
            "--out",
            dir.join("none-ok").to_str().unwrap(),
        ],
        &[],
    );
    assert_eq!(
        o.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
}

/// `tsph collect` sets finished runs made with different host settings side by side: one row
/// per folder with the figures of its own summary, the labels given; a folder that is not a
/// run is refused by name, and earlier tables are kept unless `--force`.
#[test]
fn collect_tabulates_finished_runs_with_their_own_figures() {
    let dir = tmp("collect");
    let run = |name: &str, extra: &[&str]| -> (String, f64) {
        let out = dir.join(name);
        let mut a = vec![
            "run",
            "cases/tgv2d.toml",
            "--set",
            "resolution=20",
            "--set",
            "t_end=0.1",
            "--set",
            "output.snapshots=false",
            "--force",
            "--out",
            out.to_str().unwrap(),
        ];
        a.extend_from_slice(extra);
        let o = tsph_run(&a, &[]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let s: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap())
                .unwrap();
        let e = s["errors"]["kinetic_energy"].as_f64().unwrap();
        (out.to_str().unwrap().to_string(), e)
    };
    let (a, ea) = run("default", &[]);
    let (b, eb) = run(
        "plain",
        &["--set", "sph.delta_sph=0", "--set", "sph.shifting=0"],
    );
    assert_ne!(ea, eb, "the two settings must give different runs");
    let table = dir.join("table");
    let (la, lb) = (format!("{a}=default scheme"), format!("{b}=plain"));
    let collect = |extra: &[&str]| {
        let mut args = vec![
            "collect",
            la.as_str(),
            lb.as_str(),
            "--out",
            table.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        tsph_cmd(&args, &[])
    };
    let o = collect(&[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let csv = std::fs::read_to_string(table.join("compare.csv")).unwrap();
    let lines: Vec<Vec<String>> = csv.lines().map(csv_record).collect();
    assert_eq!(lines.len(), 3, "{csv}");
    let col = lines[0]
        .iter()
        .position(|c| c == "error_kinetic_energy")
        .unwrap();
    for (line, label, e) in [(&lines[1], "default scheme", ea), (&lines[2], "plain", eb)] {
        assert_eq!(line[0], label);
        assert_eq!(line[col].parse::<f64>().unwrap(), e, "{csv}");
    }
    assert!(table.join("energy.png").exists());
    // Profiles are drawn for runs with wall statistics only (`walls.rs`).
    assert!(!table.join("profiles.png").exists());
    let o = collect(&[]);
    assert!(
        !o.status.success(),
        "earlier tables overwritten without --force"
    );
    assert!(collect(&["--force"]).status.success());
    // A summary written before walls and closure monitors existed (fields added since then
    // missing) is still collected, with its own figures.
    let path = std::path::Path::new(&b).join("summary.json");
    let mut old: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    for key in ["fluid_particles", "closure_monitors", "warnings"] {
        assert!(old.as_object_mut().unwrap().remove(key).is_some(), "{key}");
    }
    std::fs::write(&path, serde_json::to_string_pretty(&old).unwrap()).unwrap();
    let o = collect(&["--force"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let csv = std::fs::read_to_string(table.join("compare.csv")).unwrap();
    let line = csv.lines().map(csv_record).nth(2).unwrap();
    assert_eq!(line[col].parse::<f64>().unwrap(), eb, "{csv}");
    let missing = dir.join("no_run");
    let o = tsph_cmd(
        &[
            "collect",
            missing.to_str().unwrap(),
            "--out",
            table.to_str().unwrap(),
            "--force",
        ],
        &[],
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("no_run") && err.contains("not a finished tsph run"),
        "{err}"
    );
}

/// `tsph slope` refits a finished run's last spectrum over a given band: over the run's own band
/// it gives the run's own slope to the bit (the same fit); on a spectrum file replaced by
/// E(k) = 5 k⁻³ it gives −3 to round-off over any band; a band with one wavenumber has no slope,
/// and a reversed band or a folder that is not a run is an error naming it.
#[test]
fn slope_refits_a_run_spectrum_over_a_given_band() {
    let dir = tmp("slope");
    let run = dir.join("run");
    let o = tsph_run(
        &[
            "run",
            "cases/tgv2d-8x8.toml",
            "--set",
            "resolution=32",
            "--set",
            "t_end=0.05",
            "--set",
            "spectrum.times=[0.05]",
            "--set",
            "output.snapshots=false",
            "--force",
            "--out",
            run.to_str().unwrap(),
        ],
        &[],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("summary.json")).unwrap()).unwrap();
    let sp = &s["spectrum"];
    let (k0, k1) = (sp["k_min"].as_u64().unwrap(), sp["k_max"].as_u64().unwrap());
    let own = sp["slope"].as_f64().unwrap();
    let csv = dir.join("slopes.csv");
    let slope = |k: &str| -> Result<Vec<String>, String> {
        let arg = format!("{}=the run", run.display());
        let o = tsph_cmd(
            &["slope", &arg, "--k", k, "--out", csv.to_str().unwrap()],
            &[],
        );
        if !o.status.success() {
            return Err(String::from_utf8_lossy(&o.stderr).into_owned());
        }
        let text = std::fs::read_to_string(&csv).unwrap();
        Ok(csv_record(text.lines().nth(1).unwrap()))
    };
    let row = slope(&format!("{k0}-{k1}")).unwrap();
    assert_eq!(row[0], "the run");
    assert_eq!(row[4].parse::<f64>().unwrap(), own, "{row:?}");
    assert_eq!(row[7].parse::<f64>().unwrap(), own, "{row:?}");
    let file = run.join(sp["file"].as_str().unwrap());
    let mut synthetic = String::from("k,energy\n0,0\n");
    for k in 1..=16 {
        synthetic += &format!("{k},{:e}\n", 5.0 * (k as f64).powi(-3));
    }
    std::fs::write(&file, synthetic).unwrap();
    for band in ["1-16", "3-9"] {
        let m = slope(band).unwrap()[4].parse::<f64>().unwrap();
        assert!((m + 3.0).abs() < 1e-12, "{band}: {m}");
    }
    assert_eq!(slope("20-30").unwrap()[4], "", "no points, no slope");
    let e = slope("9-3").err().unwrap();
    assert!(e.contains("--k"), "{e}");
    let e = tsph_cmd(
        &[
            "slope",
            dir.to_str().unwrap(),
            "--k",
            "3-9",
            "--out",
            csv.to_str().unwrap(),
        ],
        &[],
    );
    let err = String::from_utf8_lossy(&e.stderr);
    assert!(!e.status.success() && err.contains("slope"), "{err}");
}
