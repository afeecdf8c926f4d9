//! The crate's top-level error: one variant per core module's error.

use thiserror::Error;

use crate::mesh::MeshError;
use crate::scene::ImportError;

#[derive(Debug, Error, Clone, PartialEq)]
pub enum Error {
    /// The scene file is invalid (a client error: the file must change).
    #[error(transparent)]
    Import(#[from] ImportError),
    /// A meshing parameter is out of range or would make too many elements.
    #[error(transparent)]
    Mesh(#[from] MeshError),
    /// A kept transport does not fit the scene it is to relight.
    #[error("the transport does not fit this scene: {0}")]
    Transport(String),
}
