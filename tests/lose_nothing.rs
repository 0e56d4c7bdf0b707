//! Checkpoints and exact restart, blow-up diagnosis, hostile input, provenance.

use crate::util::*;
use std::path::Path;
use std::process::Command;
use std::time::Duration;
use tsph::io::checkpoint;

fn bin_run(args: &[&str]) -> std::process::Output {
    tsph_run(args, &[])
}

fn arrays(dir: &Path) -> Vec<(String, checkpoint::Array)> {
    let (_, a) = checkpoint::read(dir).unwrap();
    a
}

/// The shipped 3D Re 400 case at 10³ particles to `t_end`, without snapshots, into `out`.
fn small_re400(out: &Path, t_end: &str) -> std::process::Output {
    bin_run(&[
        "run",
        "cases/tgv3d-re400.toml",
        "--set",
        "resolution=10",
        "--set",
        &format!("t_end={t_end}"),
        "--set",
        "output.snapshots=false",
        "--out",
        out.to_str().unwrap(),
    ])
}

/// A run of a shipped case (its reference file named relative to the case) restarts from
/// another working directory: the case folder resolves through the directory the run started
/// in, and the continuation still reads the reference (its ε(t) error is reported).
#[test]
fn restart_from_another_working_directory_finds_the_reference() {
    let dir = tmp("restart-elsewhere");
    let (a, b) = (dir.join("a"), dir.join("b"));
    let o = small_re400(&a, "0.2");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = Command::new(tsph())
        .current_dir(&dir)
        .args([
            "run",
            "--quiet",
            "--restart",
            a.to_str().unwrap(),
            "--set",
            "t_end=0.4",
            "--out",
            b.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let summary = std::fs::read_to_string(b.join("summary.json")).unwrap();
    assert!(summary.contains("\"dissipation_l2\""), "{summary}");
}

/// Running to t = 0.1 and restarting to t = 0.2 gives the same energy.csv and the same final
/// state, bit for bit, as running straight to t = 0.2, GLM noise included.
#[test]
fn restart_continues_bit_for_bit() {
    let dir = tmp("restart");
    let case = write_case(&dir, "g.toml", &small_tgv2d(GLM));
    let c = case.to_str().unwrap();
    let (a, b, s) = (dir.join("a"), dir.join("b"), dir.join("straight"));
    assert!(
        bin_run(&["run", c, "--out", a.to_str().unwrap(), "--set", "t_end=0.1"])
            .status
            .success()
    );
    let o = bin_run(&[
        "run",
        "--restart",
        a.to_str().unwrap(),
        "--out",
        b.to_str().unwrap(),
        "--set",
        "t_end=0.2",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        bin_run(&["run", c, "--out", s.to_str().unwrap(), "--set", "t_end=0.2"])
            .status
            .success()
    );
    let eb = std::fs::read_to_string(b.join("energy.csv")).unwrap();
    let es = std::fs::read_to_string(s.join("energy.csv")).unwrap();
    assert!(
        eb.lines().last().unwrap().starts_with("2.0000000000000"),
        "{}",
        eb.lines().last().unwrap()
    );
    assert_eq!(eb, es);
    let (xb, xs) = (arrays(&b), arrays(&s));
    let bits = |a: &checkpoint::Array| -> Vec<u64> {
        match a {
            checkpoint::Array::F64(v) => v.iter().map(|x| x.to_bits()).collect(),
            checkpoint::Array::U64(v) => v.clone(),
        }
    };
    for (name, v) in &xs {
        let other = &xb.iter().find(|x| &x.0 == name).unwrap().1;
        assert_eq!(bits(other), bits(v), "final state array `{name}` differs");
    }
    let sb = summary(&b);
    assert_eq!(sb["restarted_from"]["t"], 0.1);
    assert_eq!(sb["status"], "complete");
    // The restart's throughput is its own steps over its own wall time, not the whole run's.
    let own = (sb["steps"].as_f64().unwrap() - sb["restarted_from"]["step"].as_f64().unwrap())
        * sb["particles"].as_f64().unwrap()
        / sb["wall_seconds"].as_f64().unwrap();
    let rate = sb["particle_steps_per_second"].as_f64().unwrap();
    assert!((rate / own - 1.0).abs() < 1e-9, "{rate} against {own}");
    // A --set that would change the continuation is refused, naming the key and the allowed ones.
    let o = bin_run(&[
        "run",
        "--restart",
        a.to_str().unwrap(),
        "--out",
        dir.join("c").to_str().unwrap(),
        "--set",
        "t_end=0.2",
        "--set",
        "sph.c0=20",
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("sph.c0") && err.contains("t_end"), "{err}");
    assert!(!dir.join("c").join("summary.json").exists());
}

/// A truncated or corrupted checkpoint is refused with a clear error (exit 1), never a panic.
#[test]
fn damaged_checkpoints_are_refused() {
    let dir = tmp("damaged");
    let case = write_case(&dir, "c.toml", &small_tgv2d(""));
    let a = dir.join("a");
    assert!(
        bin_run(&["run", case.to_str().unwrap(), "--out", a.to_str().unwrap()])
            .status
            .success()
    );
    let good = std::fs::read(a.join(checkpoint::FILE)).unwrap();
    for (name, bytes, expect) in [
        ("truncated", good[..good.len() / 2].to_vec(), "truncated"),
        (
            "corrupted",
            {
                let mut b = good.clone();
                b[good.len() / 3] ^= 1;
                b
            },
            "corrupted",
        ),
        ("empty", Vec::new(), "signature"),
    ] {
        let d = dir.join(name);
        std::fs::create_dir_all(&d).unwrap();
        std::fs::write(d.join(checkpoint::FILE), &bytes).unwrap();
        let o = bin_run(&[
            "run",
            "--restart",
            d.to_str().unwrap(),
            "--out",
            dir.join(format!("{name}-out")).to_str().unwrap(),
        ]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{name}: {err}");
        assert!(
            err.contains(expect) && !err.contains("panicked"),
            "{name}: {err}"
        );
    }
}

/// Killing a run (SIGKILL) at any moment leaves a readable checkpoint: it is written to a
/// temporary file, synced and renamed.
#[test]
fn kill_during_checkpoint_writes_leaves_a_valid_checkpoint() {
    let dir = tmp("kill");
    // Checkpoint at every step, so kills land inside writes often.
    let case = write_case(
        &dir,
        "k.toml",
        &small_tgv2d("[checkpoint]\nevery_steps = 1\n").replace("t_end = 0.1", "t_end = 50.0"),
    );
    let bins = bin_dir();
    let mut seen = 0;
    for (k, ms) in [150u64, 230, 310, 420, 555].iter().enumerate() {
        let out = dir.join(format!("out{k}"));
        let mut child = Command::new(tsph())
            .args([
                "run",
                case.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
                "--quiet",
                "--plugin-dir",
                bins.to_str().unwrap(),
            ])
            .spawn()
            .unwrap();
        std::thread::sleep(Duration::from_millis(*ms));
        child.kill().unwrap();
        child.wait().unwrap();
        let f = out.join(checkpoint::FILE);
        if f.exists() {
            let (h, _) = checkpoint::read(&out)
                .unwrap_or_else(|e| panic!("kill after {ms} ms left a bad checkpoint: {e}"));
            assert!(h.step > 0);
            seen += 1;
        }
        assert!(
            !out.join("summary.json").exists(),
            "a killed run must not look finished"
        );
    }
    assert!(seen >= 3, "only {seen} of 5 runs had written a checkpoint");
}

/// SIGINT: the run writes a checkpoint, says so, exits 130; the restart finishes it exactly.
#[test]
fn sigint_checkpoints_and_the_restart_finishes_exactly() {
    let dir = tmp("sigint");
    let case = write_case(
        &dir,
        "s.toml",
        &small_tgv2d(GLM).replace("t_end = 0.1", "t_end = 3.0"),
    );
    let bins = bin_dir();
    let out = dir.join("a");
    let child = Command::new(tsph())
        .args([
            "run",
            case.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--quiet",
            "--plugin-dir",
            bins.to_str().unwrap(),
        ])
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(700));
    let _ = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status();
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(130), "{err}");
    assert!(
        err.contains("interrupted") && err.contains("checkpoint"),
        "{err}"
    );
    assert_eq!(summary(&out)["status"], "interrupted");
    let b = dir.join("b");
    let o = bin_run(&[
        "run",
        "--restart",
        out.to_str().unwrap(),
        "--out",
        b.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = dir.join("straight");
    assert!(
        bin_run(&["run", case.to_str().unwrap(), "--out", s.to_str().unwrap()])
            .status
            .success()
    );
    assert_eq!(
        std::fs::read_to_string(b.join("energy.csv")).unwrap(),
        std::fs::read_to_string(s.join("energy.csv")).unwrap()
    );
}

/// A blow-up stops the run with the step, time, check, closure, particles and field; writes the
/// offending particles and their neighbours; keeps the last good checkpoint; exit code 2.
#[test]
fn blow_up_is_diagnosed_and_the_last_good_checkpoint_kept() {
    let dir = tmp("blowup");
    let text = small_tgv2d("[checkpoint]\nevery_steps = 1\n[closure]\nname = \"faulty\"\n[closure.params]\nfault = \"nan\"\nat_step = 4\n");
    let case = write_case(&dir, "b.toml", &text);
    let out = dir.join("out");
    let o = bin_run(&[
        "run",
        case.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("unstable at step 4") && err.contains("faulty") && err.contains("velocity"),
        "{err}"
    );
    let s = summary(&out);
    assert_eq!(s["status"], "unstable");
    let inst = &s["instability"];
    assert_eq!(inst["step"], 4);
    assert_eq!(inst["closure"], "faulty");
    assert_eq!(inst["check"], "non-finite value");
    assert_eq!(inst["particles"][0], 7);
    let vtu = std::fs::read_to_string(out.join("unstable_particles.vtu")).unwrap();
    let npts: usize = vtu
        .split("NumberOfPoints=\"")
        .nth(1)
        .unwrap()
        .split('"')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!(
        npts > 5 && npts < 100,
        "the offending particle and its neighbours: {npts}"
    );
    let (h, _) = checkpoint::read(&out).unwrap();
    assert_eq!(
        h.step, 3,
        "the last good checkpoint is the step before the blow-up"
    );
}

/// Provenance: versions, commit, case hash, closure library hash in summary, snapshots and
/// checkpoints; a changed library is a warning at restart.
#[test]
fn provenance_is_recorded_and_a_changed_library_warns() {
    let dir = tmp("provenance");
    let libs = dir.join("libs");
    std::fs::create_dir_all(&libs).unwrap();
    std::fs::copy(plugin("glm"), libs.join("libglm.so")).unwrap();
    let case = write_case(
        &dir,
        "p.toml",
        &small_tgv2d(GLM).replace("snapshots = false", "snapshots = true"),
    );
    let a = dir.join("a");
    let o = tsph_cmd(
        &[
            "run",
            case.to_str().unwrap(),
            "--out",
            a.to_str().unwrap(),
            "--quiet",
            "--plugin-dir",
            libs.to_str().unwrap(),
        ],
        &[],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let p = &summary(&a)["provenance"];
    for k in [
        "tsph_version",
        "git_commit",
        "rustc",
        "sdk_abi_version",
        "case_sha256",
    ] {
        assert!(p[k].as_str().is_some_and(|s| !s.is_empty()), "{k}: {p}");
    }
    assert_eq!(
        p["case_sha256"].as_str(),
        checkpoint::file_sha256(&case).as_deref()
    );
    assert_eq!(
        p["closure"]["sha256"].as_str(),
        checkpoint::file_sha256(&libs.join("libglm.so")).as_deref()
    );
    assert!(
        p["closure"]["params"]["c1"].is_number(),
        "effective parameters with defaults: {p}"
    );
    let vtu = std::fs::read_to_string(a.join("snapshot_00000.vtu")).unwrap();
    assert!(vtu.contains(p["case_sha256"].as_str().unwrap()));
    let (h, _) = checkpoint::read(&a).unwrap();
    assert_eq!(h.provenance["git_commit"], p["git_commit"]);
    // Change the library file (same closure, other bytes): the restart warns and goes on.
    let mut bytes = std::fs::read(libs.join("libglm.so")).unwrap();
    bytes.extend_from_slice(b"tsph-test-padding");
    std::fs::write(libs.join("libglm.so"), bytes).unwrap();
    let o = tsph_cmd(
        &[
            "run",
            "--restart",
            a.to_str().unwrap(),
            "--out",
            dir.join("b").to_str().unwrap(),
            "--quiet",
            "--set",
            "t_end=0.15",
        ],
        &[],
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("warning") && err.contains("differs"), "{err}");
}

/// Hostile input: thousands of mutated case files and `--set` strings never make the loader
/// panic, and every refusal names the file (and a line or key).
#[test]
fn mutated_case_files_and_sets_never_panic() {
    let base = std::fs::read_to_string(root().join("cases/tgv2d-glm.toml")).unwrap();
    let bytes = base.as_bytes();
    let mut state = 0x9e3779b97f4a7c15u64;
    let mut rnd = move |n: usize| {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state % n as u64) as usize
    };
    let junk = [
        "=",
        "[",
        "]",
        "\"",
        "-1",
        "nan",
        "inf",
        "1e309",
        "0",
        "\n",
        "[[x]]",
        "{",
        "}",
        ",",
        "9999999999999999999999",
    ];
    let path = Path::new("fuzz.toml");
    let mut reached = 0;
    for _ in 0..3000 {
        let mut b = bytes.to_vec();
        for _ in 0..1 + rnd(4) {
            let at = rnd(b.len());
            match rnd(3) {
                0 => b.truncate(at),
                1 => {
                    let j = junk[rnd(junk.len())].as_bytes();
                    b.splice(at..at, j.iter().copied());
                }
                _ => {
                    b.remove(at.min(b.len().saturating_sub(1)));
                }
            }
            if b.is_empty() {
                break;
            }
        }
        let text = String::from_utf8_lossy(&b).into_owned();
        let r = std::panic::catch_unwind(|| tsph::case::load_str(&text, path, &[]));
        match r {
            Ok(Ok(lc)) => {
                // A case that loads goes on to particle creation, the cell grid, the neighbour
                // list and one evaluation: none may panic; a refusal is a message.
                if lc.case.resolution.pow(lc.case.dimension) <= 4096 {
                    let built = std::panic::catch_unwind(|| first_evaluation(&lc.case));
                    assert!(built.is_ok(), "set-up panicked on:\n{text}");
                    reached += 1;
                }
            }
            Ok(Err(e)) => assert!(
                e.starts_with("fuzz.toml"),
                "refusal does not name the file: {e}"
            ),
            Err(_) => panic!("the loader panicked on:\n{text}"),
        }
    }
    // The mutations must leave enough valid cases for the set-up path to be exercised.
    assert!(
        reached > 100,
        "only {reached} mutated cases reached particle creation"
    );
    let keys = [
        "resolution",
        "sph.c0",
        "flow.reynolds",
        "t_end",
        "eos.gamma",
        "closure.params.c1",
        "sph",
        "x.y.z",
        "",
        ".",
        "a..b",
        "output.every",
    ];
    let vals = [
        "0",
        "-3",
        "nan",
        "inf",
        "-inf",
        "1e400",
        "\"text\"",
        "[1,2]",
        "{a=1}",
        "",
        "=",
        "true",
        "1e9",
        "18446744073709551616",
    ];
    let ok = std::fs::read_to_string(root().join("cases/tgv2d.toml")).unwrap();
    for k in keys {
        for v in vals {
            let set = format!("{k}={v}");
            let r = std::panic::catch_unwind(|| tsph::case::load_str(&ok, path, &[set.clone()]));
            match r {
                Ok(Ok(_)) => {}
                Ok(Err(e)) => assert!(e.contains("fuzz.toml") || e.contains("--set"), "{set}: {e}"),
                Err(_) => panic!("--set {set} panicked"),
            }
        }
    }
}

/// Particles, grid, neighbour list and the first right-hand side of a case (no closure).
fn first_evaluation(case: &tsph::case::Case) -> Result<(), String> {
    use tsph_sdk::{D2, D3};
    if case.dimension == 2 {
        let mut sim = tsph::sim::Sim::<D2>::new(case)?;
        sim.evaluate(0.0)
    } else {
        let mut sim = tsph::sim::Sim::<D3>::new(case)?;
        sim.evaluate(0.0)
    }
}

/// The extremes a user can type are refused up front with the key (and the memory for 10⁹).
#[test]
fn extreme_values_are_refused_with_their_key() {
    let ok = std::fs::read_to_string(root().join("cases/tgv2d.toml")).unwrap();
    for (set, expect) in [
        ("resolution=0", "resolution"),
        ("resolution=-5", "resolution"),
        ("flow.reynolds=-100", "flow.reynolds"),
        ("sph.c0=0", "sph.c0"),
        ("resolution=4", "kernel supports"),
        ("resolution=1000000", "GiB"),
        ("t_end=nan", "t_end"),
        ("sph.c0=inf", "sph.c0"),
        ("output.every=0", "output.every"),
    ] {
        let e = tsph::case::load_str(&ok, Path::new("cases/tgv2d.toml"), &[set.to_string()])
            .unwrap_err();
        assert!(e.contains(expect), "{set}: {e}");
    }
    let dim3 = std::fs::read_to_string(root().join("cases/tgv3d.toml")).unwrap();
    let e = tsph::case::load_str(
        &dim3,
        Path::new("cases/tgv3d.toml"),
        &["resolution=1000".into()],
    )
    .unwrap_err();
    assert!(e.contains("1.000e9") && e.contains("GiB"), "{e}");
}

/// A checkpoint whose particles are not in this build's cell order (one written by a build that
/// ordered the cells otherwise: here the state reversed) restarts with the state sorted, and
/// continues the same run to round-off: E(t) within 1e-12 of the run straight through.
#[test]
fn restart_from_another_particle_order_continues_the_run() {
    let dir = tmp("restart-order");
    let (a, b, s) = (dir.join("a"), dir.join("b"), dir.join("straight"));
    let run = |out: &Path, t: &str| {
        let o = small_re400(out, t);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    };
    run(&a, "0.1");
    run(&s, "0.2");
    let (header, arrays) = checkpoint::read(&a).unwrap();
    let n = match &arrays.iter().find(|x| x.0 == "id").unwrap().1 {
        checkpoint::Array::U64(v) => v.len(),
        _ => unreachable!(),
    };
    let reversed: Vec<(String, checkpoint::Array)> = arrays
        .into_iter()
        .map(|(name, a)| {
            let rev = |len: usize| {
                (0..n)
                    .rev()
                    .flat_map(move |i| i * (len / n)..(i + 1) * (len / n))
            };
            let a = match a {
                checkpoint::Array::F64(v) if v.len() % n == 0 && !v.is_empty() => {
                    checkpoint::Array::F64(rev(v.len()).map(|k| v[k]).collect())
                }
                checkpoint::Array::U64(v) if v.len() % n == 0 && !v.is_empty() => {
                    checkpoint::Array::U64(rev(v.len()).map(|k| v[k]).collect())
                }
                other => other,
            };
            (name, a)
        })
        .collect();
    let refs: Vec<(&str, checkpoint::Section)> = reversed
        .iter()
        .map(|(k, v)| (k.as_str(), v.section()))
        .collect();
    checkpoint::write(&a, &header, &refs).unwrap();
    let o = bin_run(&[
        "run",
        "--restart",
        a.to_str().unwrap(),
        "--set",
        "t_end=0.2",
        "--out",
        b.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let energy = |d: &Path| {
        let f = d.join("energy.csv");
        let (t, e) = (column(&f, "t"), column(&f, "kinetic_energy"));
        t.into_iter().zip(e).collect::<Vec<_>>()
    };
    let (eb, es) = (energy(&b), energy(&s));
    assert_eq!(eb.len(), es.len());
    assert_eq!(eb.last().unwrap().0, 0.2);
    for ((tb, e1), (ts, e2)) in eb.iter().zip(&es) {
        assert_eq!(tb, ts);
        assert!(
            (e1 / e2 - 1.0).abs() < 1e-12,
            "t = {tb}: E {e1} against {e2}"
        );
    }
}
