//! What the plugin boundary costs (issue 13: a plugin closure ≤ 1.05× the same closure linked
//! in-process): `eddy_viscosity` loaded from its `.so` against the same crate linked into this
//! binary (`RunOptions::linked`), on `cases/tgv2d-eddy.toml` (50², t = 2), alternating the
//! two and which goes first (ABBA, so that a warm-up or a clock change does not fall on one
//! side), median of `REPEAT` (default 6) each. The closure's own phase time (`closure_pre` +
//! `closure_post`) is the figure that isolates the boundary; the whole run's wall time is
//! printed beside it. Writes `docs/results/bench/boundary.json`.
//!
//! `cargo build --release --workspace && cargo bench -p tsph-tests --bench boundary`

use std::path::{Path, PathBuf};

/// Long enough (about 4 s a run here) that the closure's phases are not a few milliseconds.
const T_END: f64 = 2.0;

fn run(root: &Path, out: &Path, linked: bool) -> (f64, f64) {
    let opts = tsph::RunOptions {
        out: out.to_path_buf(),
        sets: vec![format!("t_end={T_END}"), "output.snapshots=false".into()],
        plugin_dirs: vec![root.join("target/release")],
        force: true,
        progress: false,
        linked: linked.then(eddy_viscosity::root_module),
        closure_override: None,
    };
    let s = tsph::run(&root.join("cases/tgv2d-eddy.toml"), &opts).expect("run");
    assert_eq!(
        s.closure.as_ref().map(|c| c.library.is_none()),
        Some(linked)
    );
    let t = &s.phase_seconds;
    (t.closure_pre + t.closure_post, s.wall_seconds)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let repeat: usize = std::env::var("REPEAT")
        .ok()
        .and_then(|r| r.parse().ok())
        .unwrap_or(6);
    let out = std::env::temp_dir().join("tsph-bench-boundary");
    let (mut plugin, mut linked) = (Vec::new(), Vec::new());
    for r in 0..repeat {
        if r % 2 == 0 {
            plugin.push(run(&root, &out.join("plugin"), false));
            linked.push(run(&root, &out.join("linked"), true));
        } else {
            linked.push(run(&root, &out.join("linked"), true));
            plugin.push(run(&root, &out.join("plugin"), false));
        }
    }
    let phase = |v: &[(f64, f64)]| median(v.iter().map(|x| x.0).collect());
    let wall = |v: &[(f64, f64)]| median(v.iter().map(|x| x.1).collect());
    let (pp, lp, pw, lw) = (phase(&plugin), phase(&linked), wall(&plugin), wall(&linked));
    println!("eddy_viscosity on tgv2d-eddy 50², t = {T_END}, median of {repeat}:");
    println!(
        "  closure phases: plugin {pp:.4} s, linked {lp:.4} s, ratio {:.3}",
        pp / lp
    );
    println!(
        "  whole run:      plugin {pw:.3} s, linked {lw:.3} s, ratio {:.3}",
        pw / lw
    );
    let doc = serde_json::json!({
        "machine": tsph::bench::machine(),
        "case": format!("cases/tgv2d-eddy.toml, t_end {T_END}"),
        "repeat": repeat,
        "closure_phase_seconds": {"plugin": pp, "linked": lp, "ratio": pp / lp},
        "wall_seconds": {"plugin": pw, "linked": lw, "ratio": pw / lw},
    });
    let path = root.join("docs/results/bench/boundary.json");
    std::fs::write(&path, serde_json::to_string_pretty(&doc).unwrap()).expect("write");
    println!("  -> {}", path.display());
}
