//! The README's results block is what `docs/results/readme_block.py` writes from the files under
//! `docs/results/`: no figure in it is typed by hand. Catches: a README edited without
//! regenerating, or results regenerated without updating the README.

use crate::util::*;

#[test]
fn readme_results_block_matches_docs_results() {
    let o = std::process::Command::new("python3")
        .arg(root().join("docs/results/readme_block.py"))
        .arg("--check")
        .output()
        .expect("python3 is needed to check the README's results block");
    assert!(
        o.status.success(),
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
}
