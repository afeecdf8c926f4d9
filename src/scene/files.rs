//! Files beside a `.gltf`: what the command line reads for a buffer or image whose URI is a
//! relative path (Blender's "glTF Separate" export writes `Box.gltf` + `Box0.bin`). A URI is
//! percent-decoded and must name a file inside the `.gltf`'s own folder: a scheme (`http:`,
//! `file:`), an absolute path, or anything that leaves the folder (`..`, or a symlink that
//! points out of it) is refused with the element named. The service never reads files: it
//! imports with [`Files::None`], or, for a multipart upload, with [`Files::Parts`]: the
//! upload's own parts, each named by the URI it stands for, under the same refusals.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use super::ImportError;

/// Where URIs other than `data:` may be read from.
#[derive(Clone, Debug, Default)]
pub enum Files {
    /// Nowhere: every such URI is refused (the service, and uploads in general).
    #[default]
    None,
    /// The folder of the `.gltf` (canonical: symlinks resolved).
    Folder(PathBuf),
    /// The parts of an upload, by the (percent-decoded) URI each stands for. Every part must
    /// be referenced ([`Files::unreferenced`]).
    Parts(BTreeMap<String, Vec<u8>>),
}

impl Files {
    /// The parts of an upload, each named by the URI it stands for (percent-encoded or not);
    /// two parts for one file are refused.
    pub fn parts(named: Vec<(String, Vec<u8>)>) -> Result<Files, String> {
        let mut parts = BTreeMap::new();
        for (name, bytes) in named {
            let key = percent_decode(&name).unwrap_or_else(|| name.clone());
            if parts.insert(key, bytes).is_some() {
                return Err(format!("two parts stand for the file {name:?}"));
            }
        }
        Ok(Files::Parts(parts))
    }

    /// The folder `dir`, resolved to its canonical path.
    pub fn folder(dir: &Path) -> std::io::Result<Files> {
        Ok(Files::Folder(dir.canonicalize()?))
    }

    /// Checks an image URI before anything is read: refused as
    /// [`path`](Self::path) refuses, but a file that is missing is no error.
    pub fn check(&self, at: &str, uri: &str) -> Result<(), ImportError> {
        let found = match self {
            Files::Parts(_) => self.part(at, uri).map(drop),
            _ => self.path(at, uri).map(drop),
        };
        match found {
            Err(ImportError::Invalid { .. }) => Ok(()),
            other => other,
        }
    }

    /// The relative file name `uri` stands for, percent-decoded: a scheme, an absolute path,
    /// or a `..` component is refused naming `at`.
    fn relative_name(&self, at: &str, uri: &str) -> Result<String, ImportError> {
        let shown: String = uri.chars().take(200).collect();
        let refuse = |why: &str| ImportError::UnsafeUri {
            at: at.to_string(),
            uri: shown.clone(),
            why: why.to_string(),
        };
        if matches!(self, Files::None) {
            return Err(ImportError::ExternalUri {
                at: at.to_string(),
                uri: shown.clone(),
            });
        }
        let before_slash = uri.split('/').next().unwrap_or("");
        if before_slash.contains(':') {
            return Err(refuse("a URI with a scheme names no file beside the .gltf"));
        }
        let decoded =
            percent_decode(uri).ok_or_else(|| refuse("it is not valid percent-encoded UTF-8"))?;
        if decoded.starts_with('/') || decoded.starts_with('\\') || decoded.contains('\0') {
            return Err(refuse("an absolute path is not read"));
        }
        // Refused before the file system is asked, so that a missing file cannot hide it.
        if decoded.split(['/', '\\']).any(|c| c == "..") {
            return Err(refuse("it leaves the .gltf's folder"));
        }
        Ok(decoded)
    }

    /// The upload part `uri` stands for.
    fn part(&self, at: &str, uri: &str) -> Result<&[u8], ImportError> {
        let name = self.relative_name(at, uri)?;
        let Files::Parts(parts) = self else {
            return Err(ImportError::invalid(at, "not a multipart upload"));
        };
        parts.get(&name).map(Vec::as_slice).ok_or_else(|| {
            ImportError::invalid(
                at,
                format!("the upload has no part named {name:?} (the file its uri names)"),
            )
        })
    }

    /// Checks a buffer's URI: its part (an upload), or its file inside the folder.
    pub fn check_buffer(&self, at: &str, uri: &str) -> Result<(), ImportError> {
        match self {
            Files::Parts(_) => self.part(at, uri).map(drop),
            _ => self.path(at, uri).map(drop),
        }
    }

    /// The parts of an upload that no URI of the document refers to (`uris`: the URIs of
    /// its buffers and images), by name.
    pub fn unreferenced<'a>(&self, uris: impl Iterator<Item = &'a str>) -> Vec<String> {
        let Files::Parts(parts) = self else {
            return Vec::new();
        };
        let used: std::collections::BTreeSet<String> = uris.filter_map(percent_decode).collect();
        parts
            .keys()
            .filter(|k| !used.contains(*k))
            .cloned()
            .collect()
    }

    /// The file `uri` names, checked to lie inside the folder; `at` names the element.
    pub fn path(&self, at: &str, uri: &str) -> Result<PathBuf, ImportError> {
        let decoded = self.relative_name(at, uri)?;
        let Files::Folder(root) = self else {
            return Err(ImportError::invalid(at, "not read from a folder"));
        };
        let shown: String = uri.chars().take(200).collect();
        let refuse = |why: &str| ImportError::UnsafeUri {
            at: at.to_string(),
            uri: shown.clone(),
            why: why.to_string(),
        };
        let path = root.join(&decoded);
        let real = path.canonicalize().map_err(|e| {
            ImportError::invalid(at, format!("cannot read {} beside the .gltf: {e}", decoded))
        })?;
        if !real.starts_with(root) {
            return Err(refuse("it leaves the .gltf's folder"));
        }
        if !real.is_file() {
            return Err(ImportError::invalid(at, format!("{decoded} is not a file")));
        }
        Ok(real)
    }

    /// Reads the file (or part) `uri` names, refusing it when it is larger than `room` bytes.
    pub fn read(&self, at: &str, uri: &str, room: usize) -> Result<Vec<u8>, ImportError> {
        if let Files::Parts(_) = self {
            let part = self.part(at, uri)?;
            if part.len() > room {
                return Err(ImportError::TooLarge {
                    size: part.len(),
                    limit: room,
                });
            }
            return Ok(part.to_vec());
        }
        let path = self.path(at, uri)?;
        let io = |e: std::io::Error| ImportError::invalid(at, format!("cannot read {uri}: {e}"));
        let size = std::fs::metadata(&path).map_err(io)?.len();
        if size > room as u64 {
            return Err(ImportError::TooLarge {
                size: size as usize,
                limit: room,
            });
        }
        std::fs::read(&path).map_err(io)
    }
}

/// `%XX` escapes decoded (RFC 3986); `None` for a malformed escape or bytes that are not
/// UTF-8.
fn percent_decode(s: &str) -> Option<String> {
    let bytes = s.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%' {
            let hex = s.get(i + 1..i + 3)?;
            out.push(u8::from_str_radix(hex, 16).ok()?);
            i += 3;
        } else {
            out.push(bytes[i]);
            i += 1;
        }
    }
    String::from_utf8(out).ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percent_escapes_decode() {
        assert_eq!(percent_decode("Box%200.bin").as_deref(), Some("Box 0.bin"));
        assert_eq!(percent_decode("%2e%2e/x").as_deref(), Some("../x"));
        assert_eq!(percent_decode("bad%2"), None);
        assert_eq!(percent_decode("bad%zz"), None);
        assert_eq!(percent_decode("%ff"), None);
    }

    #[test]
    fn without_a_folder_every_uri_is_refused() {
        let e = Files::None.path("buffers[0]", "Box0.bin").unwrap_err();
        assert!(matches!(e, ImportError::ExternalUri { .. }));
    }
}
