//! Bad input gets a short, specific error and a non-zero exit: never a Rust panic message.

use crate::util::*;
use std::path::Path;

/// Runs `tsph ARGS`, expects failure with code `code`, returns stderr.
fn fails(args: &[&str], code: i32) -> String {
    let o = tsph_cmd(args, &[]);
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(o.status.code(), Some(code), "args {args:?}: stderr {err}");
    assert!(
        !err.contains("panicked at")
            && !err.contains("RUST_BACKTRACE")
            && !err.contains("internal error"),
        "{err}"
    );
    assert!(err.starts_with("tsph: error: "), "{err}");
    err
}

fn run_fails(dir: &Path, name: &str, text: &str, code: i32) -> String {
    let case = write_case(dir, name, text);
    let out = dir.join(format!("out-{name}"));
    let bins = bin_dir();
    let e = fails(
        &[
            "run",
            case.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--quiet",
            "--plugin-dir",
            bins.to_str().unwrap(),
        ],
        code,
    );
    let lines = e.lines().count();
    assert!(
        lines <= 2 || e.contains("searched:"),
        "{name}: {lines} lines: {e}"
    );
    e
}

#[test]
fn case_file_errors_name_the_place() {
    let dir = tmp("err-case");
    let e = run_fails(&dir, "syntax.toml", "dimension = 2\nresolution = = 4\n", 1);
    assert!(e.contains("syntax.toml:2:"), "{e}");
    let e = run_fails(
        &dir,
        "unknown.toml",
        &small_tgv2d("[time]\ncfll = 0.3\n"),
        1,
    );
    assert!(e.contains("cfll"), "{e}");
    let e = run_fails(
        &dir,
        "range.toml",
        &small_tgv2d("").replace("reynolds = 100.0", "reynolds = -1.0"),
        1,
    );
    assert!(e.contains("flow.reynolds"), "{e}");
    let case = write_case(&dir, "ok.toml", &small_tgv2d(""));
    let e = fails(
        &[
            "run",
            case.to_str().unwrap(),
            "--set",
            "sph.c0=0",
            "--quiet",
        ],
        1,
    );
    assert!(e.contains("sph.c0"), "{e}");
    // A scheme no folder of host/src/scheme implements is refused with the known ones.
    let e = fails(
        &[
            "run",
            case.to_str().unwrap(),
            "--set",
            "sph.scheme=\"isph\"",
            "--quiet",
        ],
        1,
    );
    assert!(e.contains("sph.scheme") && e.contains("wcsph_kdk"), "{e}");
}

#[test]
fn missing_plugin_lists_the_paths_searched() {
    let dir = tmp("err-missing");
    let e = run_fails(
        &dir,
        "m.toml",
        &small_tgv2d("[closure]\nname = \"no_such_closure\"\n"),
        1,
    );
    assert!(
        e.contains("libno_such_closure.so") && e.contains("searched:"),
        "{e}"
    );
    assert!(
        e.contains(dir.to_str().unwrap()),
        "the case folder must be listed: {e}"
    );
}

#[test]
fn a_library_that_is_not_a_plugin_is_refused() {
    let dir = tmp("err-notplugin");
    // A real shared library without the root-module symbol.
    let libm = [
        "/lib/x86_64-linux-gnu/libm.so.6",
        "/usr/lib/x86_64-linux-gnu/libm.so.6",
        "/lib64/libm.so.6",
    ]
    .iter()
    .find(|p| Path::new(p).exists())
    .expect("libm");
    std::fs::copy(libm, dir.join("libnotaplugin.so")).unwrap();
    let e = run_fails(
        &dir,
        "n.toml",
        &small_tgv2d("[closure]\nlibrary = \"./libnotaplugin.so\"\n"),
        1,
    );
    assert!(e.contains("not a tsph plugin"), "{e}");
    std::fs::write(dir.join("libgarbage.so"), b"not an elf").unwrap();
    let e = run_fails(
        &dir,
        "g.toml",
        &small_tgv2d("[closure]\nlibrary = \"./libgarbage.so\"\n"),
        1,
    );
    assert!(e.contains("cannot open plugin"), "{e}");
}

#[test]
fn closure_parameter_errors_name_the_closure_and_key() {
    let dir = tmp("err-params");
    let e = run_fails(
        &dir,
        "u.toml",
        &small_tgv2d(
            "[closure]\nname = \"eddy_viscosity\"\n[closure.params]\nmixing_lenght = 0.1\n",
        ),
        1,
    );
    assert!(
        e.contains("eddy_viscosity") && e.contains("mixing_lenght"),
        "{e}"
    );
    let e = run_fails(
        &dir,
        "v.toml",
        &small_tgv2d(
            "[closure]\nname = \"eddy_viscosity\"\n[closure.params]\nmixing_length = -0.1\n",
        ),
        1,
    );
    assert!(
        e.contains("eddy_viscosity") && e.contains("mixing_length"),
        "{e}"
    );
    let e = run_fails(
        &dir,
        "t.toml",
        &small_tgv2d(
            "[closure]\nname = \"eddy_viscosity\"\n[closure.params]\nmixing_length = \"long\"\n",
        ),
        1,
    );
    assert!(e.contains("eddy_viscosity"), "{e}");
}

#[test]
fn unmet_requirements_say_which_key_to_change() {
    let dir = tmp("err-requires");
    for (req, key) in [
        ("summation", "sph.density"),
        ("linear_eos", "eos.gamma"),
        ("dim3", "dimension"),
    ] {
        let extra =
            format!("[closure]\nname = \"faulty\"\n[closure.params]\nrequire = \"{req}\"\n");
        let text = small_tgv2d(&extra).replace("[sph]\n", "[eos]\ngamma = 7.0\n[sph]\n");
        let e = run_fails(&dir, &format!("{req}.toml"), &text, 1);
        assert!(e.contains("faulty") && e.contains(key), "{req}: {e}");
    }
}

#[test]
fn plugin_panics_are_contained_and_reported_with_the_closure_name() {
    let dir = tmp("err-panics");
    let e = run_fails(
        &dir,
        "c.toml",
        &small_tgv2d("[closure]\nname = \"faulty\"\n[closure.params]\nfault = \"panic_create\"\n"),
        1,
    );
    assert!(
        e.contains("faulty") && e.contains("deliberate panic in create"),
        "{e}"
    );
    for phase in ["pre", "pair", "post"] {
        let text = small_tgv2d(&format!("[closure]\nname = \"faulty\"\n[closure.params]\nfault = \"panic_{phase}\"\nat_step = 2\n"));
        let e = run_fails(&dir, &format!("{phase}.toml"), &text, 2);
        assert!(
            e.contains("faulty")
                && e.contains(&format!("phase {phase}"))
                && e.contains("deliberate panic"),
            "{phase}: {e}"
        );
        let s = summary(&dir.join(format!("out-{phase}.toml")));
        assert_eq!(s["status"], "failed");
        assert_eq!(s["steps"], 2, "the run stops at the failing step");
    }
}

#[test]
fn closure_nan_and_bad_dt_are_caught() {
    let dir = tmp("err-nan");
    let e = run_fails(
        &dir,
        "nan.toml",
        &small_tgv2d(
            "[closure]\nname = \"faulty\"\n[closure.params]\nfault = \"nan\"\nat_step = 3\n",
        ),
        2,
    );
    assert!(
        e.contains("unstable at step 3") && e.contains("faulty") && e.contains("particle id 7"),
        "{e}"
    );
    assert_eq!(summary(&dir.join("out-nan.toml"))["status"], "unstable");
    for f in ["zero_dt", "negative_dt"] {
        let e = run_fails(
            &dir,
            &format!("{f}.toml"),
            &small_tgv2d(&format!(
                "[closure]\nname = \"faulty\"\n[closure.params]\nfault = \"{f}\"\n"
            )),
            2,
        );
        assert!(e.contains("time-step bound"), "{f}: {e}");
    }
}

#[test]
fn an_earlier_output_is_not_overwritten_without_force() {
    let dir = tmp("err-overwrite");
    let case = write_case(&dir, "c.toml", &small_tgv2d(""));
    let out = dir.join("out");
    let args = [
        "run",
        case.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ];
    assert!(tsph_cmd(&args, &[]).status.success());
    let e = fails(&args, 1);
    assert!(e.contains("--force"), "{e}");
    let mut forced = args.to_vec();
    forced.push("--force");
    assert!(tsph_cmd(&forced, &[]).status.success());
}

/// A case whose reference file is missing is refused by `check` and `run` (exit 1, the key and
/// the path named), not run without its comparison. Catches: a missing reference downgraded to
/// a warning (a run that then reports no reference errors reads as "not compared").
#[test]
fn a_missing_reference_file_is_an_error() {
    let dir = tmp("missing-reference");
    let case = write_case(
        &dir,
        "r.toml",
        &small_tgv2d("[reference]\ndissipation = \"no/such/file.csv\"\n"),
    );
    for cmd in ["check", "run"] {
        let out = dir.join(format!("out-{cmd}"));
        let mut args = vec![cmd, case.to_str().unwrap()];
        if cmd == "run" {
            args.extend(["--out", out.to_str().unwrap()]);
        }
        let err = fails(&args, 1);
        assert!(
            err.contains("reference.dissipation") && err.contains("file.csv"),
            "{err}"
        );
        assert!(!out.join("summary.json").exists());
    }
}

/// A run that leaves the weakly compressible regime is not passed off as a clean result: at
/// c0 = 2 U the Taylor–Green vortex starts at Mach U/c0 = 0.5, above `MACH_WARN` (0.3), and
/// `tsph run` ends with a warning on stderr and in summary.json, which records the largest Mach
/// number (within 2 % of U/c0); at c0 = 10 U (Mach 0.1) there is no warning. Catches: the Mach
/// monitor lost, or a threshold that flags every run (or none).
#[test]
fn a_run_above_the_weakly_compressible_mach_limit_is_warned_about() {
    let dir = tmp("mach-warning");
    let case = write_case(&dir, "m.toml", &small_tgv2d(""));
    for (c0, warned) in [(2.0, true), (10.0, false)] {
        let out = dir.join(format!("out-{c0}"));
        let set = format!("sph.c0={c0}");
        let o = tsph_run(
            &[
                "run",
                case.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
                "--set",
                &set,
            ],
            &[],
        );
        let err = String::from_utf8_lossy(&o.stderr).into_owned();
        assert!(o.status.success(), "{err}");
        let s = summary(&out);
        let mach = s["conservation"]["max_mach"].as_f64().unwrap();
        assert!((mach * c0 - 1.0).abs() < 0.02, "c0 {c0}: max Mach {mach}");
        let w = s["warnings"].as_array().unwrap();
        assert_eq!(!w.is_empty(), warned, "c0 {c0}: {w:?}");
        assert_eq!(err.contains("warning: max Mach"), warned, "c0 {c0}: {err}");
    }
}
