//! Shared helpers: paths, running cases in-process and through the binary, reading outputs.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Workspace root.
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_path_buf()
}

/// The folder of the built binaries and plugins (target/<profile>).
pub fn bin_dir() -> PathBuf {
    // The test executable lives in target/<profile>/deps.
    let exe = std::env::current_exe().unwrap();
    exe.parent().unwrap().parent().unwrap().to_path_buf()
}

/// Path of the `tsph` binary; panics with the remedy if it is not built, or if it is older
/// than a source file of the host or the SDK: `cargo test` rebuilds the `tsph` library these
/// tests link, not the binary they run, so without the check a host change would be tested
/// on the old binary.
pub fn tsph() -> PathBuf {
    let p = bin_dir().join("tsph");
    assert!(
        p.is_file(),
        "{} not built: run `cargo build --release --workspace` before the tests",
        p.display()
    );
    static FRESH: std::sync::OnceLock<Result<(), String>> = std::sync::OnceLock::new();
    let fresh = FRESH.get_or_init(|| {
        let built = mtime(&p);
        let newest = ["host", "sdk"]
            .iter()
            .flat_map(|d| sources(&root().join(d)))
            .max_by_key(|f| mtime(f));
        match newest {
            Some(f) if mtime(&f) > built => Err(format!(
                "{} is older than {}: run `cargo build --release --workspace` before the tests",
                p.display(),
                f.display()
            )),
            _ => Ok(()),
        }
    });
    if let Err(e) = fresh {
        panic!("{e}");
    }
    p
}

fn mtime(p: &Path) -> std::time::SystemTime {
    std::fs::metadata(p)
        .and_then(|m| m.modified())
        .unwrap_or(std::time::UNIX_EPOCH)
}

/// The `.rs` files and `Cargo.toml` under `dir` (not its build outputs).
fn sources(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let Ok(entries) = std::fs::read_dir(dir) else {
        return out;
    };
    for e in entries.flatten() {
        let path = e.path();
        if path.is_dir() && path.file_name().is_some_and(|n| n != "target") {
            out.extend(sources(&path));
        } else if path.extension().is_some_and(|x| x == "rs")
            || path.file_name().is_some_and(|n| n == "Cargo.toml")
        {
            out.push(path);
        }
    }
    out
}

/// Path of a plugin library in the build folder.
pub fn plugin(name: &str) -> PathBuf {
    let p = bin_dir().join(format!("lib{name}.so"));
    assert!(
        p.is_file(),
        "{} not built: run `cargo build --release --workspace` before the tests",
        p.display()
    );
    p
}

/// A fresh temporary folder for one test.
pub fn tmp(name: &str) -> PathBuf {
    let d = bin_dir().join("test-tmp").join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Runs `tsph` with arguments (and extra environment), from the workspace root.
pub fn tsph_cmd(args: &[&str], env: &[(&str, &str)]) -> Output {
    let mut c = Command::new(tsph());
    c.args(args)
        .current_dir(root())
        .env_remove("TSPH_PLUGIN_PATH");
    for (k, v) in env {
        c.env(k, v);
    }
    c.output().unwrap()
}

/// Runs `tsph ARGS --quiet --plugin-dir <build folder>` (with extra environment).
pub fn tsph_run(args: &[&str], env: &[(&str, &str)]) -> Output {
    let bins = bin_dir();
    let mut a = args.to_vec();
    a.extend_from_slice(&["--quiet", "--plugin-dir", bins.to_str().unwrap()]);
    tsph_cmd(&a, env)
}

/// Case lines loading the GLM closure by its library file name, L_m = Δx.
pub const GLM: &str =
    "[closure]\nlibrary = \"libglm.so\"\n[closure.params]\nmixing_length_dx = 1.0\n";

/// Writes a case file into `dir` and returns its path.
pub fn write_case(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// A small, fast 2D Taylor–Green case (25², t_end 0.1, no snapshots unless asked).
pub fn small_tgv2d(extra: &str) -> String {
    format!(
        "dimension = 2\nresolution = 25\nt_end = 0.1\n[flow]\nkind = \"taylor_green_2d\"\nreynolds = 100.0\nperturbation = 0.1\n\
         [sph]\ndelta_sph = 0.1\nshifting = 0.5\n[output]\nevery = 0.01\nsnapshots = false\n{extra}"
    )
}

/// Reads summary.json.
pub fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

/// Reads a CSV into (header, rows).
pub fn csv(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header = lines
        .next()
        .unwrap()
        .split(',')
        .map(|s| s.to_string())
        .collect();
    let rows = lines
        .map(|l| l.split(',').map(|x| x.parse::<f64>().unwrap()).collect())
        .collect();
    (header, rows)
}

/// Column `name` of a CSV.
pub fn column(path: &Path, name: &str) -> Vec<f64> {
    let (h, rows) = csv(path);
    let k = h
        .iter()
        .position(|c| c == name)
        .unwrap_or_else(|| panic!("no column {name} in {}", path.display()));
    rows.iter().map(|r| r[k]).collect()
}

/// Runs a case in-process with `tsph::run`.
pub fn run_case(
    case: &Path,
    out: &Path,
    sets: &[&str],
    linked: Option<tsph_sdk::abi::ClosureLib_Ref>,
) -> Result<serde_json::Value, String> {
    let opts = tsph::RunOptions {
        out: out.to_path_buf(),
        sets: sets.iter().map(|s| s.to_string()).collect(),
        plugin_dirs: vec![bin_dir()],
        force: true,
        progress: false,
        linked,
        closure_override: None,
    };
    tsph::run(case, &opts)
        .map(|s| s.to_json())
        .map_err(|e| e.to_string())
}

/// Splits one CSV record (RFC 4180: quoted fields, doubled inner quotes).
pub fn csv_record(line: &str) -> Vec<String> {
    let (mut out, mut cur, mut quoted) = (Vec::new(), String::new(), false);
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match (c, quoted) {
            ('"', true) if chars.peek() == Some(&'"') => {
                cur.push('"');
                chars.next();
            }
            ('"', _) => quoted = !quoted,
            (',', false) => out.push(std::mem::take(&mut cur)),
            _ => cur.push(c),
        }
    }
    out.push(cur);
    out
}
