//! Output files: `energy.csv` ([`energy`]), VTK snapshots ([`vtk`]), checkpoints
//! ([`checkpoint`]), `summary.json` ([`summary`]).
//!
//! Every file except the append-only `energy.csv` is written to a temporary name, synced and
//! renamed, so a reader never sees a half-written snapshot or summary. `summary.json` is written
//! last: its presence (with `status`) marks a run as finished.

pub mod checkpoint;
pub mod energy;
pub mod state;
pub mod summary;
pub mod vtk;

use std::fs::File;
use std::io::Write;
use std::path::Path;

/// Writes `bytes` to `path` atomically (temp file, fsync, rename).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), String> {
    let tmp = path.with_extension(format!(
        "{}.partial",
        path.extension().and_then(|e| e.to_str()).unwrap_or("")
    ));
    let r = (|| -> std::io::Result<()> {
        let mut f = File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    r.map_err(|e| format!("cannot write {}: {e}", path.display()))
}
