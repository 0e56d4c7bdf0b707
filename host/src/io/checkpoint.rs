//! Checkpoints: the complete state of a run, for exact restart.
//!
//! Layout (little endian): `TSPHCKP1`, header length (u64), header (JSON: provenance, effective
//! case, closure identity, step, time, counters, the energy rows so far), then named arrays
//! (name length u32, name, element kind u8, count u64, data), then `TSPHEND!` and the SHA-256 of
//! everything before it. The reader treats the file as untrusted: the checksum is verified first,
//! and every length is checked against the bytes that remain before anything is allocated.
//! Files are written to `checkpoint.tsph.partial`, synced and renamed over `checkpoint.tsph`, so a
//! kill at any instant leaves the previous checkpoint intact.

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::io::Write;
use std::path::Path;

const MAGIC: &[u8; 8] = b"TSPHCKP1";
const END: &[u8; 8] = b"TSPHEND!";
/// File name of the latest checkpoint in a run's output folder.
pub const FILE: &str = "checkpoint.tsph";
/// Largest header accepted (bytes).
const MAX_HEADER: u64 = 256 << 20;

/// An array section.
#[derive(Clone, Debug, PartialEq)]
pub enum Array {
    /// f64 values.
    F64(Vec<f64>),
    /// u64 values.
    U64(Vec<u64>),
}

/// What a checkpoint holds besides the arrays.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Header {
    /// Provenance of the writer (tsph version, commit, rustc, SDK).
    pub provenance: serde_json::Value,
    /// The effective case (overrides applied) as TOML.
    pub case_toml: String,
    /// The closure: name, version, library, sha256, sdk_version, params (null: none).
    pub closure: serde_json::Value,
    /// Dimension.
    pub dim: u32,
    /// Particles.
    pub n: u64,
    /// Steps taken.
    pub step: u64,
    /// Time.
    pub t: f64,
    /// Counters and run state needed to continue exactly.
    pub state: serde_json::Value,
}

fn sha256(bytes: &[u8]) -> [u8; 32] {
    Sha256::digest(bytes).into()
}

/// Hex SHA-256 of a file (None if unreadable).
pub fn file_sha256(path: &Path) -> Option<String> {
    let bytes = std::fs::read(path).ok()?;
    Some(hex(&sha256(&bytes)))
}

/// Hex of bytes.
pub fn hex(b: &[u8]) -> String {
    b.iter().map(|x| format!("{x:02x}")).collect()
}

/// Serialises a checkpoint.
pub fn encode(header: &Header, arrays: &[(&str, Array)]) -> Result<Vec<u8>, String> {
    let h = serde_json::to_vec(header).map_err(|e| e.to_string())?;
    let mut out =
        Vec::with_capacity(h.len() + arrays.iter().map(|a| 32 + 8 * len(&a.1)).sum::<usize>() + 64);
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&(h.len() as u64).to_le_bytes());
    out.extend_from_slice(&h);
    for (name, a) in arrays {
        out.extend_from_slice(&(name.len() as u32).to_le_bytes());
        out.extend_from_slice(name.as_bytes());
        match a {
            Array::F64(v) => {
                out.push(0);
                out.extend_from_slice(&(v.len() as u64).to_le_bytes());
                for x in v {
                    out.extend_from_slice(&x.to_le_bytes());
                }
            }
            Array::U64(v) => {
                out.push(1);
                out.extend_from_slice(&(v.len() as u64).to_le_bytes());
                for x in v {
                    out.extend_from_slice(&x.to_le_bytes());
                }
            }
        }
    }
    out.extend_from_slice(END);
    let digest = sha256(&out);
    out.extend_from_slice(&digest);
    Ok(out)
}

fn len(a: &Array) -> usize {
    match a {
        Array::F64(v) => v.len(),
        Array::U64(v) => v.len(),
    }
}

/// Writes `dir/checkpoint.tsph` atomically (temp file, fsync, rename, fsync of the folder).
pub fn write(dir: &Path, header: &Header, arrays: &[(&str, Array)]) -> Result<(), String> {
    let bytes = encode(header, arrays)?;
    let path = dir.join(FILE);
    let tmp = dir.join(format!("{FILE}.partial"));
    let r = (|| -> std::io::Result<()> {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(&bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, &path)?;
        if let Ok(d) = std::fs::File::open(dir) {
            let _ = d.sync_all();
        }
        Ok(())
    })();
    r.map_err(|e| format!("cannot write checkpoint {}: {e}", path.display()))
}

/// Parses a checkpoint from untrusted bytes.
pub fn decode(bytes: &[u8]) -> Result<(Header, Vec<(String, Array)>), String> {
    let bad = |why: &str| Err(format!("not a valid tsph checkpoint: {why}"));
    if bytes.len() < 8 + 8 + 8 + 32 || &bytes[..8] != MAGIC {
        return bad("missing TSPHCKP1 signature (truncated or another file)");
    }
    let body = bytes.len() - 32;
    if &bytes[body - 8..body] != END {
        return bad("missing end marker (the file is truncated)");
    }
    if sha256(&bytes[..body]) != bytes[body..] {
        return bad("checksum mismatch (the file is corrupted)");
    }
    let data = &bytes[..body - 8];
    let mut at = 8usize;
    let take = |at: &mut usize, n: u64| -> Result<&[u8], String> {
        let n = usize::try_from(n).map_err(|_| "length overflows".to_string())?;
        if n > data.len() - *at {
            return Err(format!(
                "not a valid tsph checkpoint: a section claims {n} bytes, {} remain",
                data.len() - *at
            ));
        }
        let s = &data[*at..*at + n];
        *at += n;
        Ok(s)
    };
    let hl = u64::from_le_bytes(take(&mut at, 8)?.try_into().unwrap());
    if hl > MAX_HEADER {
        return bad("header length out of range");
    }
    let header: Header = serde_json::from_slice(take(&mut at, hl)?)
        .map_err(|e| format!("not a valid tsph checkpoint: header: {e}"))?;
    let mut arrays = Vec::new();
    while at < data.len() {
        let nl = u32::from_le_bytes(take(&mut at, 4)?.try_into().unwrap()) as u64;
        if nl > 256 {
            return bad("array name too long");
        }
        let name = String::from_utf8(take(&mut at, nl)?.to_vec())
            .map_err(|_| "not a valid tsph checkpoint: array name is not UTF-8".to_string())?;
        let kind = take(&mut at, 1)?[0];
        let count = u64::from_le_bytes(take(&mut at, 8)?.try_into().unwrap());
        let raw = take(
            &mut at,
            count
                .checked_mul(8)
                .ok_or("not a valid tsph checkpoint: count overflows")?,
        )?;
        let a = match kind {
            0 => Array::F64(
                raw.chunks_exact(8)
                    .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
                    .collect(),
            ),
            1 => Array::U64(
                raw.chunks_exact(8)
                    .map(|c| u64::from_le_bytes(c.try_into().unwrap()))
                    .collect(),
            ),
            _ => return bad("unknown array kind"),
        };
        arrays.push((name, a));
    }
    Ok((header, arrays))
}

/// Reads `dir/checkpoint.tsph` (or a checkpoint file given directly).
pub fn read(path: &Path) -> Result<(Header, Vec<(String, Array)>), String> {
    let file = if path.is_dir() {
        path.join(FILE)
    } else {
        path.to_path_buf()
    };
    let bytes = std::fs::read(&file)
        .map_err(|e| format!("cannot read checkpoint {}: {e}", file.display()))?;
    decode(&bytes).map_err(|e| format!("{}: {e}", file.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Vec<u8> {
        let h = Header {
            provenance: serde_json::json!({"tsph": "x"}),
            case_toml: "dimension = 2".into(),
            closure: serde_json::Value::Null,
            dim: 2,
            n: 3,
            step: 7,
            t: 0.5,
            state: serde_json::json!({}),
        };
        encode(
            &h,
            &[
                ("pos", Array::F64(vec![1.0, 2.0, 3.0])),
                ("id", Array::U64(vec![1, 2, 3])),
            ],
        )
        .unwrap()
    }

    #[test]
    fn round_trip() {
        let (h, a) = decode(&sample()).unwrap();
        assert_eq!(h.step, 7);
        assert_eq!(a[0], ("pos".to_string(), Array::F64(vec![1.0, 2.0, 3.0])));
        assert_eq!(a[1], ("id".to_string(), Array::U64(vec![1, 2, 3])));
    }

    /// Every truncation and every single-byte corruption is refused with an error, never a panic.
    #[test]
    fn truncated_or_corrupted_checkpoints_are_refused() {
        let good = sample();
        for cut in 0..good.len() {
            assert!(
                decode(&good[..cut]).is_err(),
                "truncation at {cut} accepted"
            );
        }
        for k in 0..good.len() {
            let mut b = good.clone();
            b[k] ^= 0x5a;
            let e = decode(&b).unwrap_err();
            assert!(e.contains("checkpoint"), "{e}");
        }
    }

    /// A forged file with a valid checksum but absurd lengths is refused before allocating.
    #[test]
    fn forged_lengths_are_checked_before_allocation() {
        let mut b = Vec::new();
        b.extend_from_slice(MAGIC);
        b.extend_from_slice(&u64::MAX.to_le_bytes());
        b.extend_from_slice(END);
        let d = sha256(&b);
        b.extend_from_slice(&d);
        assert!(decode(&b).is_err());
        let mut b = sample();
        // Rewrite the first array's count to 2^60 and re-sign.
        let body = b.len() - 32;
        b.truncate(body);
        let hl = u64::from_le_bytes(b[8..16].try_into().unwrap()) as usize;
        let count_at = 16 + hl + 4 + 3 + 1;
        b[count_at..count_at + 8].copy_from_slice(&(1u64 << 60).to_le_bytes());
        let d = sha256(&b);
        b.extend_from_slice(&d);
        let e = decode(&b).unwrap_err();
        assert!(e.contains("claims"), "{e}");
    }
}
