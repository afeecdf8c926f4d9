//! The GLB container: 12-byte header, a JSON chunk, an optional BIN chunk.
//!
//! Parsed by hand rather than through `gltf::Glb` so that every length field is checked
//! against the bytes actually present, with no arithmetic that can overflow.

use super::ImportError;

const MAGIC: &[u8; 4] = b"glTF";
const CHUNK_JSON: u32 = 0x4E4F_534A;
const CHUNK_BIN: u32 = 0x004E_4942;

/// The two chunks of a GLB file.
pub struct GlbChunks<'a> {
    pub json: &'a [u8],
    pub bin: Option<&'a [u8]>,
}

pub fn is_glb(bytes: &[u8]) -> bool {
    bytes.starts_with(MAGIC)
}

fn read_u32(bytes: &[u8], at: usize) -> Option<u32> {
    let b = bytes.get(at..at.checked_add(4)?)?;
    Some(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
}

fn err(msg: impl Into<String>) -> ImportError {
    ImportError::Glb(msg.into())
}

/// Splits a GLB file into its chunks. Unknown chunk types after the JSON chunk are skipped,
/// as the specification asks.
pub fn split(bytes: &[u8]) -> Result<GlbChunks<'_>, ImportError> {
    if bytes.len() < 12 {
        return Err(err(format!(
            "truncated header: {} of 12 bytes",
            bytes.len()
        )));
    }
    let version = read_u32(bytes, 4).unwrap_or(0);
    if version != 2 {
        return Err(err(format!(
            "version {version} is not supported (only glTF 2.0)"
        )));
    }
    let length = read_u32(bytes, 8).unwrap_or(0) as usize;
    if length > bytes.len() {
        return Err(err(format!(
            "truncated: the header declares {length} bytes, the file has {}",
            bytes.len()
        )));
    }
    if length < 20 {
        return Err(err(format!(
            "the header declares {length} bytes, too few for a JSON chunk"
        )));
    }
    let bytes = &bytes[..length];
    let mut at = 12;
    let mut json = None;
    let mut bin = None;
    while at < bytes.len() {
        let (len, ty) = match (read_u32(bytes, at), read_u32(bytes, at + 4)) {
            (Some(len), Some(ty)) => (len as usize, ty),
            _ => return Err(err(format!("truncated chunk header at byte {at}"))),
        };
        let start = at + 8;
        let end = start
            .checked_add(len)
            .filter(|&e| e <= bytes.len())
            .ok_or_else(|| {
                err(format!(
                    "chunk at byte {at} declares {len} bytes, only {} remain",
                    bytes.len() - start
                ))
            })?;
        let data = &bytes[start..end];
        match (json.is_some(), ty) {
            (false, CHUNK_JSON) => json = Some(data),
            (false, _) => return Err(err("the first chunk is not JSON")),
            (true, CHUNK_BIN) if bin.is_none() => bin = Some(data),
            (true, CHUNK_JSON) => return Err(err("more than one JSON chunk")),
            _ => {}
        }
        at = end;
    }
    let json = json.ok_or_else(|| err("no JSON chunk"))?;
    Ok(GlbChunks { json, bin })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn glb(json: &[u8], bin: Option<&[u8]>) -> Vec<u8> {
        let mut out = b"glTF".to_vec();
        out.extend(2u32.to_le_bytes());
        out.extend(0u32.to_le_bytes());
        out.extend((json.len() as u32).to_le_bytes());
        out.extend(CHUNK_JSON.to_le_bytes());
        out.extend(json);
        if let Some(bin) = bin {
            out.extend((bin.len() as u32).to_le_bytes());
            out.extend(CHUNK_BIN.to_le_bytes());
            out.extend(bin);
        }
        let len = out.len() as u32;
        out[8..12].copy_from_slice(&len.to_le_bytes());
        out
    }

    #[test]
    fn splits_json_and_bin() {
        let bytes = glb(b"{}  ", Some(&[1, 2, 3, 4]));
        let c = split(&bytes).unwrap();
        assert_eq!(c.json, b"{}  ");
        assert_eq!(c.bin, Some(&[1u8, 2, 3, 4][..]));
    }

    #[test]
    fn every_truncation_is_a_clean_error() {
        let bytes = glb(b"{}  ", Some(&[1, 2, 3, 4]));
        for n in 0..bytes.len() {
            assert!(split(&bytes[..n]).is_err(), "prefix of {n} bytes accepted");
        }
    }

    #[test]
    fn lying_chunk_length_is_refused() {
        let mut bytes = glb(b"{}  ", None);
        bytes[12..16].copy_from_slice(&u32::MAX.to_le_bytes());
        let e = split(&bytes).err().unwrap().to_string();
        assert!(e.contains("declares 4294967295 bytes"), "{e}");
    }

    #[test]
    fn wrong_version_is_named() {
        let mut bytes = glb(b"{}  ", None);
        bytes[4] = 1;
        assert!(split(&bytes)
            .err()
            .unwrap()
            .to_string()
            .contains("version 1"));
    }
}
