//! The README's "Writing a closure" template, built out of tree against `sdk` by path, loads and
//! runs; the same template built against an older SDK is refused with both versions named.

use crate::util::*;
use std::path::Path;
use std::process::Command;

/// The text of the fenced block that follows `<!-- template:NAME -->` in README.md.
fn template(readme: &str, name: &str) -> String {
    let marker = format!("<!-- template:{name} -->");
    let rest = &readme[readme
        .find(&marker)
        .unwrap_or_else(|| panic!("README lacks {marker}"))
        + marker.len()..];
    let start = rest.find("```").unwrap();
    let body = &rest[start..];
    let body = &body[body.find('\n').unwrap() + 1..];
    body[..body.find("```").unwrap()].to_string()
}

fn build(krate: &Path, target: &Path) {
    let o = Command::new(env!("CARGO"))
        .args(["build", "--release", "--offline"])
        .current_dir(krate)
        .env("CARGO_TARGET_DIR", target)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "out-of-tree build failed:\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
}

fn write_crate(dir: &Path, sdk: &Path, readme: &str) {
    std::fs::create_dir_all(dir.join("src")).unwrap();
    let toml = template(readme, "Cargo.toml").replace("../tsph/sdk", sdk.to_str().unwrap());
    std::fs::write(dir.join("Cargo.toml"), toml).unwrap();
    std::fs::write(dir.join("src/lib.rs"), template(readme, "lib.rs")).unwrap();
    // Pin the same dependency versions as the workspace, so the build needs no registry access.
    std::fs::copy(root().join("Cargo.lock"), dir.join("Cargo.lock")).unwrap();
}

#[test]
fn readme_template_builds_out_of_tree_and_runs() {
    let readme = std::fs::read_to_string(root().join("README.md")).unwrap();
    // Outside the workspace, as a third-party author's crate would be.
    let work = std::env::temp_dir().join(format!("tsph-thirdparty-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&work);
    std::fs::create_dir_all(&work).unwrap();
    let target = bin_dir().join("thirdparty-target");
    let krate = work.join("constant_nu_t");
    write_crate(&krate, &root().join("sdk"), &readme);
    build(&krate, &target);
    let lib = target.join("release/libconstant_nu_t.so");
    assert!(lib.is_file());

    // The case lines from the README, with the library next to the case file.
    std::fs::copy(&lib, work.join("libconstant_nu_t.so")).unwrap();
    let lines = template(&readme, "case");
    let case = write_case(&work, "c.toml", &small_tgv2d(&lines));
    let out = work.join("out");
    let o = tsph_cmd(
        &[
            "run",
            case.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--quiet",
            "--set",
            "t_end=0.3",
        ],
        &[],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = summary(&out);
    assert_eq!(s["closure"]["name"], "constant_nu_t");
    // ν_t = ν doubles the viscosity: the decay rate, measured against ν alone, doubles (error +1).
    let rate = s["errors"]["decay_rate"].as_f64().unwrap();
    assert!(
        (rate - 1.0).abs() < 0.1,
        "decay-rate error {rate}, expected about +1"
    );

    // An older SDK: copy sdk/, mark it 0.0.9, rebuild the same crate against it.
    let old_sdk = work.join("old-sdk");
    std::fs::create_dir_all(old_sdk.join("src")).unwrap();
    for e in std::fs::read_dir(root().join("sdk/src")).unwrap() {
        let p = e.unwrap().path();
        std::fs::copy(&p, old_sdk.join("src").join(p.file_name().unwrap())).unwrap();
    }
    let ws: toml::Table = std::fs::read_to_string(root().join("Cargo.toml"))
        .unwrap()
        .parse()
        .unwrap();
    let deps = ws["workspace"]["dependencies"].as_table().unwrap();
    let mut manifest = String::from(
        "[package]\nname = \"tsph-sdk\"\nversion = \"0.0.9\"\nedition = \"2021\"\n[dependencies]\n",
    );
    for d in [
        "abi_stable",
        "glam",
        "bytemuck",
        "serde",
        "serde_json",
        "toml",
        "rand",
        "rand_chacha",
    ] {
        manifest.push_str(&format!("{d} = {}\n", deps[d]));
    }
    std::fs::write(old_sdk.join("Cargo.toml"), manifest).unwrap();
    let old = work.join("old_plugin");
    write_crate(&old, &old_sdk, &readme);
    std::fs::remove_file(old.join("Cargo.lock")).unwrap();
    std::fs::copy(root().join("Cargo.lock"), old.join("Cargo.lock")).unwrap();
    let o = Command::new(env!("CARGO"))
        .args(["build", "--release", "--offline"])
        .current_dir(&old)
        .env("CARGO_TARGET_DIR", &target)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "old-SDK build failed:\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    std::fs::create_dir_all(work.join("old")).unwrap();
    std::fs::copy(
        target.join("release/libconstant_nu_t.so"),
        work.join("old/libconstant_nu_t.so"),
    )
    .unwrap();
    let case = write_case(&work.join("old"), "c.toml", &small_tgv2d(&lines));
    let o = tsph_cmd(
        &[
            "run",
            case.to_str().unwrap(),
            "--out",
            work.join("old/out").to_str().unwrap(),
            "--quiet",
        ],
        &[],
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("0.0.9") && err.contains(tsph_sdk::SDK_VERSION) && err.contains("rebuild"),
        "{err}"
    );
    assert!(err.lines().count() <= 2, "{err}");

    // Restarting the first run with the library replaced by the old-SDK build is refused.
    std::fs::copy(
        target.join("release/libconstant_nu_t.so"),
        work.join("libconstant_nu_t.so"),
    )
    .unwrap();
    let o = tsph_cmd(
        &[
            "run",
            "--restart",
            out.to_str().unwrap(),
            "--out",
            work.join("restarted").to_str().unwrap(),
            "--quiet",
        ],
        &[],
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("0.0.9") && err.contains("rebuild"), "{err}");
    let _ = std::fs::remove_dir_all(&work);
}
