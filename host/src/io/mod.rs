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

/// A memory figure of this process from `/proc/self/status` in bytes (`VmHWM`: peak resident
/// set; `VmRSS`: current), where the platform has it.
pub fn process_memory(key: &str) -> Option<u64> {
    proc_kib("/proc/self/status", key)
}

/// This machine's physical memory in bytes (`MemTotal` of `/proc/meminfo`), where the
/// platform has it.
pub fn machine_memory() -> Option<u64> {
    proc_kib("/proc/meminfo", "MemTotal:")
}

/// The `key` line's figure of a `/proc` file written in kB, in bytes.
fn proc_kib(file: &str, key: &str) -> Option<u64> {
    let text = std::fs::read_to_string(file).ok()?;
    let line = text.lines().find(|l| l.starts_with(key))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}
