//! Every shipped case validates and runs a few steps (PySPH's `--max-steps 1` habit).

use crate::util::*;

#[test]
fn every_shipped_case_checks_and_runs_three_steps() {
    let dir = root().join("cases");
    let mut n = 0;
    for e in std::fs::read_dir(&dir).unwrap() {
        let p = e.unwrap().path();
        if p.extension().and_then(|s| s.to_str()) != Some("toml") {
            continue;
        }
        let name = p.file_stem().unwrap().to_string_lossy().into_owned();
        let text = std::fs::read_to_string(&p).unwrap();
        assert!(
            text.lines().any(|l| l.starts_with("resolution")),
            "{name}: every case needs a top-level `resolution`"
        );
        let out = tmp(&format!("case-{name}"));
        let plugin_dir = bin_dir();
        let c = tsph_cmd(
            &[
                "check",
                p.to_str().unwrap(),
                "--plugin-dir",
                plugin_dir.to_str().unwrap(),
            ],
            &[],
        );
        assert!(
            c.status.success(),
            "{name}: check failed: {}",
            String::from_utf8_lossy(&c.stderr)
        );
        let s = run_case(
            &p,
            &out,
            &["time.max_steps=3", "output.snapshots=false"],
            None,
        )
        .unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(s["steps"], 3, "{name}");
        n += 1;
    }
    assert!(
        n >= 2,
        "expected at least the two foundation cases, found {n}"
    );
}

#[test]
fn resolution_override_refines_any_case() {
    let out = tmp("resolution-override");
    let s = run_case(
        &root().join("cases/tgv2d.toml"),
        &out,
        &[
            "resolution=30",
            "time.max_steps=1",
            "output.snapshots=false",
        ],
        None,
    )
    .unwrap();
    assert_eq!(s["particles"], 900);
}
