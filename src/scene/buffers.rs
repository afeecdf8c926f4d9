//! Resolving buffer data: the GLB binary chunk, base64 `data:` URIs, and (for the command
//! line only) files beside the `.gltf` (`files.rs`).

use base64::Engine;
use gltf::json::Root;

use super::{Files, ImportError};

/// Decoded bytes of every buffer, by buffer index.
pub struct Buffers(pub Vec<Vec<u8>>);

/// Refuses any image or buffer URI that is not a `data:` URI and that `files` does not allow
/// (with [`Files::None`]: every one), and any upload part no URI refers to, before anything
/// is decoded. Images are only checked: textures are not read yet.
pub fn check_external_uris(root: &Root, files: &Files) -> Result<(), ImportError> {
    let buffers = root.buffers.iter().map(|b| b.uri.as_deref());
    let images = root.images.iter().map(|i| i.uri.as_deref());
    let named = buffers
        .enumerate()
        .map(|(i, u)| (format!("buffers[{i}]"), u))
        .chain(images.enumerate().map(|(i, u)| (format!("images[{i}]"), u)));
    for (at, uri) in named.clone() {
        if let Some(uri) = uri.filter(|u| !u.starts_with("data:")) {
            if at.starts_with("images") {
                files.check(&at, uri)?;
            } else {
                files.check_buffer(&at, uri)?;
            }
        }
    }
    // An upload's every part stands for a file the document names.
    if let Some(name) = files.unreferenced(named.filter_map(|(_, u)| u)).first() {
        return Err(ImportError::invalid(
            format!("upload part {name:?}"),
            "no buffer or image uri of the .gltf refers to it",
        ));
    }
    Ok(())
}

/// Decodes every buffer. `bin` is the GLB binary chunk, which only `buffers[0]` may use;
/// files are read, and the `fallback` buffers (`EXT_meshopt_compression`'s placeholders,
/// which its decoded views fill) allocated, within `room` bytes in all.
pub fn load(
    root: &Root,
    bin: Option<&[u8]>,
    files: &Files,
    mut room: usize,
    fallback: &[usize],
) -> Result<Buffers, ImportError> {
    let mut out = Vec::with_capacity(root.buffers.len());
    for (i, buffer) in root.buffers.iter().enumerate() {
        let at = format!("buffers[{i}]");
        let declared = buffer.byte_length.0;
        let data = match (buffer.uri.as_deref(), i, bin) {
            (None, _, _) if fallback.contains(&i) => {
                let size = usize::try_from(declared).unwrap_or(usize::MAX);
                if size > room {
                    return Err(ImportError::invalid(
                        at,
                        format!(
                            "its decompressed byteLength ({declared}) is more than the upload \
                             may hold ({room} bytes left of the upload limit)"
                        ),
                    ));
                }
                room -= size;
                vec![0; size]
            }
            (Some(uri), _, _) if uri.starts_with("data:") => decode_data_uri(&at, uri)?,
            (Some(uri), _, _) => {
                let data = files.read(&at, uri, room)?;
                room -= data.len();
                data
            }
            (None, 0, Some(bin)) => bin.to_vec(),
            (None, 0, None) => {
                return Err(ImportError::invalid(
                    at,
                    "has no uri and the file has no GLB binary chunk",
                ))
            }
            (None, _, _) => {
                return Err(ImportError::invalid(
                    at,
                    "has no uri; only buffers[0] may refer to the GLB binary chunk",
                ))
            }
        };
        if (data.len() as u64) < declared {
            return Err(ImportError::invalid(
                at,
                format!(
                    "byteLength is {declared} but its data has {} bytes",
                    data.len()
                ),
            ));
        }
        out.push(data);
    }
    Ok(Buffers(out))
}

pub(super) fn decode_data_uri(at: &str, uri: &str) -> Result<Vec<u8>, ImportError> {
    let rest = &uri["data:".len()..];
    let (header, payload) = rest
        .split_once(',')
        .ok_or_else(|| ImportError::invalid(at, "data: URI has no ',' before its data"))?;
    if !header.ends_with(";base64") {
        return Err(ImportError::invalid(at, "data: URI is not base64-encoded"));
    }
    base64::engine::general_purpose::STANDARD
        .decode(payload.trim_end())
        .map_err(|e| ImportError::invalid(at, format!("data: URI is not valid base64: {e}")))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decodes_base64_data_uris() {
        let d = decode_data_uri("buffers[0]", "data:application/octet-stream;base64,AQID").unwrap();
        assert_eq!(d, vec![1, 2, 3]);
    }

    #[test]
    fn refuses_malformed_data_uris_by_name() {
        let e = decode_data_uri("buffers[1]", "data:application/octet-stream,abc").unwrap_err();
        assert_eq!(e.to_string(), "buffers[1]: data: URI is not base64-encoded");
        let e = decode_data_uri("buffers[1]", "data:;base64,@@@").unwrap_err();
        assert!(e
            .to_string()
            .starts_with("buffers[1]: data: URI is not valid base64"));
    }
}
