//! Checks an mcap file's records before the `mcap` crate parses them. mcap 0.26 trusts the
//! lengths inside a record: it reserves whatever a corrupt string, map or chunk size claims
//! (gigabytes) before it finds the bytes missing, and the process aborts when the allocation
//! fails. Every top-level record and every record inside a chunk is walked here, each
//! length-prefixed field checked against the bytes that are really there, and a chunk's
//! declared size against what its data decompresses into. A file cut short is given to the
//! reader only up to its last complete record (the reader reports the cut as damage).

/// Largest decompressed chunk accepted, absolute and per compressed byte: a logger chunk is
/// under 1 MB, zstd rarely beats 100:1 on JSON.
const MAX_CHUNK_BYTES: u64 = 1 << 30;
const MAX_CHUNK_RATIO: u64 = 1024;

const CHUNK: u8 = 0x06;

/// The fields of a record, as far as their lengths go (mcap specification, v0).
#[derive(Debug, Clone, Copy)]
enum Field {
    /// A fixed number of bytes.
    Fixed(usize),
    /// u32 length + UTF-8 bytes.
    Str,
    /// u32 length + bytes.
    Bytes32,
    /// u64 length + bytes.
    Bytes64,
    /// u32 byte length + (string, string) entries.
    StrMap,
    /// u32 byte length + entries of this fixed size.
    FixedMap(usize),
}

use Field::{Bytes32, Bytes64, Fixed, FixedMap, Str, StrMap};

/// The variable-length layout of each opcode that has one (records may carry more fields
/// after these: later versions of the format may append).
fn layout(opcode: u8) -> &'static [Field] {
    match opcode {
        0x01 => &[Str, Str],                               // header
        0x03 => &[Fixed(2), Str, Str, Bytes32],            // schema
        0x04 => &[Fixed(4), Str, Str, StrMap],             // channel
        0x07 => &[Fixed(2), FixedMap(16)],                 // message index
        0x08 => &[Fixed(32), FixedMap(10), Fixed(8), Str], // chunk index
        0x09 => &[Fixed(16), Str, Str, Bytes64],           // attachment
        0x0A => &[Fixed(40), Str, Str],                    // attachment index
        0x0B => &[Fixed(42), FixedMap(10)],                // statistics
        0x0C => &[Str, StrMap],                            // metadata
        0x0D => &[Fixed(16), Str],                         // metadata index
        _ => &[], // footer, message, summary offset, data end: fixed or open-ended
    }
}

fn u32_at(b: &[u8], i: usize) -> Option<u32> {
    let s = b.get(i..i.checked_add(4)?)?;
    Some(u32::from_le_bytes([s[0], s[1], s[2], s[3]]))
}

fn u64_at(b: &[u8], i: usize) -> Option<u64> {
    let s = b.get(i..i.checked_add(8)?)?;
    Some(u64::from_le_bytes([
        s[0], s[1], s[2], s[3], s[4], s[5], s[6], s[7],
    ]))
}

/// The end of `len` bytes from `at` within `body`, if they are there.
fn span(body: &[u8], at: usize, len: u64) -> Option<usize> {
    let end = at.checked_add(usize::try_from(len).ok()?)?;
    (end <= body.len()).then_some(end)
}

/// One record's content against its layout.
fn check_fields(opcode: u8, body: &[u8]) -> Result<(), String> {
    let mut at = 0usize;
    for (n, field) in layout(opcode).iter().enumerate() {
        let short = || format!("field {n} of record type {opcode:#04x} runs past the record");
        at = match *field {
            Fixed(k) => span(body, at, k as u64),
            Str | Bytes32 => u32_at(body, at).and_then(|l| span(body, at + 4, u64::from(l))),
            Bytes64 => u64_at(body, at).and_then(|l| span(body, at + 8, l)),
            StrMap | FixedMap(_) => {
                let end = u32_at(body, at).and_then(|l| span(body, at + 4, u64::from(l)));
                let Some(end) = end else {
                    return Err(short());
                };
                let entries = &body[at + 4..end];
                let ok = match *field {
                    FixedMap(k) => entries.len().is_multiple_of(k),
                    _ => string_pairs_tile(entries),
                };
                if !ok {
                    return Err(format!(
                        "the map in field {n} of record type {opcode:#04x} is malformed"
                    ));
                }
                Some(end)
            }
        }
        .ok_or_else(short)?;
    }
    Ok(())
}

/// Whether `b` is a sequence of (string, string) entries, exactly.
fn string_pairs_tile(b: &[u8]) -> bool {
    let mut at = 0usize;
    while at < b.len() {
        for _ in 0..2 {
            match u32_at(b, at).and_then(|l| span(b, at + 4, u64::from(l))) {
                Some(end) => at = end,
                None => return false,
            }
        }
    }
    true
}

/// Walks `bytes` (after the magic) as records; `inner` is set inside a chunk, where records
/// must tile the data exactly. Returns where the complete records end, or an error naming
/// the byte offset (from the start of `bytes`) of the first bad record.
fn walk(bytes: &[u8], from: usize, inner: bool) -> Result<usize, String> {
    let mut i = from;
    while i < bytes.len() {
        let (Some(&opcode), Some(len)) = (bytes.get(i), u64_at(bytes, i + 1)) else {
            return if inner {
                Err(format!("a record header at byte {i} is cut short"))
            } else {
                Ok(i) // a truncated file
            };
        };
        let Some(end) = span(bytes, i + 9, len) else {
            return if inner {
                Err(format!("the record at byte {i} runs past the chunk's end"))
            } else {
                Ok(i)
            };
        };
        let body = &bytes[i + 9..end];
        if opcode == CHUNK && !inner {
            check_chunk(body).map_err(|why| format!("the chunk at byte {i} {why}"))?;
        } else {
            check_fields(opcode, body).map_err(|why| format!("at byte {i}: {why}"))?;
        }
        i = end;
    }
    Ok(i)
}

/// Checks every record of an mcap file (the magic already checked); returns the length of
/// the file's complete records (all of it, unless it was cut short).
pub(crate) fn check_records(bytes: &[u8]) -> Result<usize, String> {
    walk(bytes, mcap::MAGIC.len(), false).map_err(|e| format!("{e}: the file is damaged"))
}

/// One chunk record's content: its declared decompressed size is plausible, its zstd data
/// decompresses into exactly that much, and the records inside check out.
fn check_chunk(body: &[u8]) -> Result<(), String> {
    let short = || "is cut short".to_owned();
    // start time, end time, uncompressed size, crc, compression (u32 len + text), records
    // (u64 len + bytes).
    let size = u64_at(body, 16).ok_or_else(short)?;
    let clen = u32_at(body, 28).ok_or_else(short)? as usize;
    let compression = body.get(32..32 + clen).ok_or_else(short)?;
    let rlen = u64_at(body, 32 + clen).ok_or_else(short)?;
    let start = 40 + clen;
    let records = span(body, start, rlen)
        .map(|end| &body[start..end])
        .ok_or_else(short)?;
    let limit = (records.len() as u64)
        .saturating_mul(MAX_CHUNK_RATIO)
        .clamp(1 << 20, MAX_CHUNK_BYTES);
    if size > limit {
        return Err(format!(
            "claims {size} decompressed bytes from {}",
            records.len()
        ));
    }
    let decompressed;
    let inner: &[u8] = match compression {
        b"zstd" => {
            decompressed = zstd::bulk::decompress(records, size as usize)
                .map_err(|e| format!("does not decompress into its declared {size} bytes ({e})"))?;
            &decompressed
        }
        b"" => records,
        other => {
            return Err(format!(
                "uses compression {:?}",
                String::from_utf8_lossy(other)
            ))
        }
    };
    if inner.len() as u64 != size {
        return Err(format!(
            "holds {} bytes, not the declared {size}",
            inner.len()
        ));
    }
    walk(inner, 0, true)
        .map(|_| ())
        .map_err(|why| format!("is damaged inside: {why}"))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn record(opcode: u8, body: &[u8]) -> Vec<u8> {
        let mut r = vec![opcode];
        r.extend_from_slice(&(body.len() as u64).to_le_bytes());
        r.extend_from_slice(body);
        r
    }

    fn string(s: &[u8]) -> Vec<u8> {
        let mut v = (s.len() as u32).to_le_bytes().to_vec();
        v.extend_from_slice(s);
        v
    }

    #[test]
    fn a_string_longer_than_its_record_is_refused_and_a_good_record_passes() {
        // Metadata: name, then a map of one (key, value) entry.
        let entry = [string(b"latent"), string(b"1.0")].concat();
        let good = [
            string(b"dataset"),
            (entry.len() as u32).to_le_bytes().to_vec(),
            entry,
        ]
        .concat();
        let file = [mcap::MAGIC.to_vec(), record(0x0C, &good)].concat();
        assert_eq!(check_records(&file), Ok(file.len()));

        // The same record claiming a 3 GB name: refused, not reserved.
        let mut bad = good.clone();
        bad[..4].copy_from_slice(&3_000_000_000u32.to_le_bytes());
        let file = [mcap::MAGIC.to_vec(), record(0x0C, &bad)].concat();
        let e = check_records(&file).unwrap_err();
        assert!(e.contains(&format!("byte {}", mcap::MAGIC.len())), "{e}");

        // A map entry whose value overruns the map.
        let mut bad = good.clone();
        let value_len_at = 4 + 7 + 4 + 4 + 6;
        bad[value_len_at..value_len_at + 4].copy_from_slice(&99u32.to_le_bytes());
        let file = [mcap::MAGIC.to_vec(), record(0x0C, &bad)].concat();
        assert!(check_records(&file).unwrap_err().contains("map"));
    }

    #[test]
    fn a_file_cut_short_is_read_up_to_its_last_complete_record() {
        let body = [string(b"dataset"), 0u32.to_le_bytes().to_vec()].concat();
        let one = record(0x0C, &body);
        let file = [mcap::MAGIC.to_vec(), one.clone(), one.clone()].concat();
        let first_end = mcap::MAGIC.len() + one.len();
        assert_eq!(check_records(&file[..file.len() - 3]), Ok(first_end));
        // A length that would overflow an addition (u64::MAX): cut there too.
        let mut huge = file.clone();
        huge[first_end + 1..first_end + 9].copy_from_slice(&u64::MAX.to_le_bytes());
        assert_eq!(check_records(&huge), Ok(first_end));
    }
}
