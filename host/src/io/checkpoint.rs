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

/// An array section as [`write`] takes it: borrowed from the state, so that a checkpoint of a
/// 10⁷-particle run does not first copy the state (twice, as it did: the arrays, then the
/// encoded bytes, 3 GB at its peak).
#[derive(Clone, Copy, Debug)]
pub enum Section<'a> {
    /// f64 values.
    F64(&'a [f64]),
    /// u64 values.
    U64(&'a [u64]),
    /// u8 values, written as u64 (an [`Array::U64`] when read back).
    U8(&'a [u8]),
}

impl Array {
    /// The section that writes this array back.
    pub fn section(&self) -> Section<'_> {
        match self {
            Array::F64(v) => Section::F64(v),
            Array::U64(v) => Section::U64(v),
        }
    }
}

/// A writer that hashes what passes through it.
struct Hashed<W> {
    w: W,
    h: Sha256,
}

impl<W: Write> Write for Hashed<W> {
    fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
        let n = self.w.write(b)?;
        self.h.update(&b[..n]);
        Ok(n)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.w.flush()
    }
}

/// Writes `v`'s values as little-endian 8-byte words.
fn put<W: Write, T: bytemuck::Pod>(
    w: &mut W,
    v: &[T],
    le: impl Fn(&T) -> [u8; 8],
) -> std::io::Result<()> {
    if cfg!(target_endian = "little") && std::mem::size_of::<T>() == 8 {
        return w.write_all(bytemuck::cast_slice(v));
    }
    v.iter().try_for_each(|x| w.write_all(&le(x)))
}

/// Writes a checkpoint to `w` (see the module's layout), its SHA-256 last.
fn encode_to<W: Write, S: AsRef<str>>(
    w: W,
    header: &Header,
    arrays: &[(S, Section<'_>)],
) -> std::io::Result<W> {
    let h = serde_json::to_vec(header).map_err(std::io::Error::other)?;
    let mut out = Hashed {
        w,
        h: Sha256::new(),
    };
    out.write_all(MAGIC)?;
    out.write_all(&(h.len() as u64).to_le_bytes())?;
    out.write_all(&h)?;
    for (name, a) in arrays {
        let name = name.as_ref();
        out.write_all(&(name.len() as u32).to_le_bytes())?;
        out.write_all(name.as_bytes())?;
        let (kind, count) = match a {
            Section::F64(v) => (0u8, v.len()),
            Section::U64(v) => (1, v.len()),
            Section::U8(v) => (1, v.len()),
        };
        out.write_all(&[kind])?;
        out.write_all(&(count as u64).to_le_bytes())?;
        match a {
            Section::F64(v) => put(&mut out, v, |x| x.to_le_bytes())?,
            Section::U64(v) => put(&mut out, v, |x| x.to_le_bytes())?,
            Section::U8(v) => put(&mut out, v, |&x| (x as u64).to_le_bytes())?,
        }
    }
    out.write_all(END)?;
    let digest: [u8; 32] = out.h.finalize().into();
    let mut w = out.w;
    w.write_all(&digest)?;
    Ok(w)
}

/// Serialises a checkpoint.
pub fn encode<S: AsRef<str>>(
    header: &Header,
    arrays: &[(S, Section<'_>)],
) -> Result<Vec<u8>, String> {
    encode_to(Vec::new(), header, arrays).map_err(|e| e.to_string())
}

/// Writes `dir/checkpoint.tsph` atomically (temp file, fsync, rename, fsync of the folder),
/// streamed from the state's arrays.
pub fn write<S: AsRef<str>>(
    dir: &Path,
    header: &Header,
    arrays: &[(S, Section<'_>)],
) -> Result<(), String> {
    let path = dir.join(FILE);
    let tmp = dir.join(format!("{FILE}.partial"));
    let r = (|| -> std::io::Result<()> {
        let f = std::fs::File::create(&tmp)?;
        let w = encode_to(
            std::io::BufWriter::with_capacity(1 << 20, f),
            header,
            arrays,
        )?;
        let f = w.into_inner().map_err(|e| e.into_error())?;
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
                ("pos", Section::F64(&[1.0, 2.0, 3.0])),
                ("id", Section::U8(&[1, 2, 3])),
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
