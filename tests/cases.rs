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

/// Every numeric key documented in docs/case-format.md, set to −1, 0, NaN and ∞ on a valid case,
/// is either refused with an error naming the key (or its table), or accepted with that value's
/// meaning written in the key's row ("0: off", "≥ 0", "`inf`: inviscid"). Negative and NaN values
/// are never accepted. Catches: a new key without a range check (e.g. `sph.verlet_skin = -1`
/// used to be accepted and silently dropped pairs).
#[test]
fn every_documented_numeric_key_refuses_or_documents_extreme_values() {
    let doc = std::fs::read_to_string(root().join("docs/case-format.md")).unwrap();
    let base = root().join("cases/tgv2d.toml");
    let text = std::fs::read_to_string(&base).unwrap();
    let mut section = String::new();
    let mut tried = 0;
    for line in doc.lines() {
        if let Some(h) = line.strip_prefix("## ") {
            section = h
                .split('`')
                .nth(1)
                .map(|s| s.trim_matches(['[', ']']).to_string())
                .unwrap_or_default();
            continue;
        }
        let cells: Vec<&str> = line.split('|').map(str::trim).collect();
        if cells.len() < 4 || !cells[1].starts_with('`') {
            continue;
        }
        let default = cells[2];
        let numeric = default.starts_with(|c: char| c.is_ascii_digit())
            || (default == "**required**"
                && !["kind", "dissipation"].contains(&cells[1].trim_matches('`')));
        if !numeric {
            continue;
        }
        let row = line;
        for name in cells[1].split(',').map(|k| k.trim().trim_matches('`')) {
            let key = if section.is_empty() {
                name.to_string()
            } else {
                format!("{section}.{name}")
            };
            for v in ["-1", "0", "nan", "inf"] {
                let set = format!("{key}={v}");
                let r = tsph::case::load_str(&text, &base, std::slice::from_ref(&set));
                tried += 1;
                match r {
                    Err(e) => assert!(
                        e.contains(&key)
                            || e.contains(name)
                            || (!section.is_empty() && e.contains(&section)),
                        "{set}: the error does not name the key: {e}"
                    ),
                    Ok(_) => {
                        let documented = match v {
                            "0" => ["0:", "(0", "≥ 0", ">= 0", "[0", "0-based"]
                                .iter()
                                .any(|p| row.contains(p)),
                            "inf" => row.contains("`inf`"),
                            _ => false,
                        };
                        assert!(
                            documented,
                            "{set} is accepted but its meaning is not documented in: {row}"
                        );
                    }
                }
            }
        }
    }
    assert!(
        tried > 80,
        "only {tried} values tried: has the table layout changed?"
    );
}

/// Every shipped reference file is the byte-for-byte copy its checksum in
/// `reference/SHA256SUMS` says (the sums are those of the project's reference collection, see
/// `reference/SOURCE-README.md`), and every data file under `reference/` is listed there.
#[test]
fn reference_files_match_their_checksums() {
    let dir = root().join("reference");
    let sums = std::fs::read_to_string(dir.join("SHA256SUMS")).unwrap();
    let mut listed = Vec::new();
    for line in sums.lines().filter(|l| !l.trim().is_empty()) {
        let (sum, file) = line.split_once("  ").unwrap();
        let got = tsph::io::checkpoint::file_sha256(&dir.join(file)).unwrap();
        assert_eq!(got, sum, "reference/{file} differs from its checksum");
        listed.push(file.to_string());
    }
    for sub in ["tgv3d", "channel/mkm1999"] {
        for e in std::fs::read_dir(dir.join(sub)).unwrap() {
            let name = format!("{sub}/{}", e.unwrap().file_name().to_string_lossy());
            assert!(
                listed.contains(&name),
                "reference/{name} is not in SHA256SUMS"
            );
        }
    }
}
