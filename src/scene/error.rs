//! Why a glTF file could not be imported. Every message names the element at fault.

use thiserror::Error;

/// An import failure. `at` is a glTF JSON path such as `meshes[2].primitives[0]` or
/// `accessors[3]`; `detail` says what is wrong with it.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ImportError {
    /// The file is larger than [`ImportLimits::max_bytes`](super::ImportLimits).
    #[error("file is {size} bytes, more than the limit of {limit} bytes")]
    TooLarge { size: usize, limit: usize },
    /// The GLB container (header or chunks) is malformed or truncated.
    #[error("GLB: {0}")]
    Glb(String),
    /// The JSON does not parse as glTF.
    #[error("glTF JSON: {0}")]
    Json(String),
    /// A reference or required field is invalid (from the structural validation).
    #[error("{at}: {detail}")]
    Invalid { at: String, detail: String },
    /// A URI other than a `data:` URI: the importer never reads files or the network.
    #[error(
        "{at}: external URI \"{uri}\" refused: only data: URIs and the GLB binary chunk are read"
    )]
    ExternalUri { at: String, uri: String },
    /// A relative URI the command line will not read: it has a scheme, is absolute, or leaves
    /// the `.gltf`'s folder.
    #[error("{at}: URI \"{uri}\" refused: {why}")]
    UnsafeUri {
        at: String,
        uri: String,
        why: String,
    },
    /// A required extension this importer cannot honour.
    #[error("extensionsRequired: {0} is not supported")]
    UnsupportedExtension(String),
    /// More triangles than [`ImportLimits::max_triangles`](super::ImportLimits).
    #[error("{at}: the scene would have more than {limit} triangles")]
    TooManyTriangles { at: String, limit: usize },
}

impl ImportError {
    pub(crate) fn invalid(at: impl Into<String>, detail: impl Into<String>) -> Self {
        ImportError::Invalid {
            at: at.into(),
            detail: detail.into(),
        }
    }
}
