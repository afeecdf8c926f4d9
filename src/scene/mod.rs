//! Scene import: glTF 2.0 (`.glb` or `.gltf` with `data:` URIs) into world-space triangles
//! with radiosity materials, and the validation that names the glTF element at fault.

mod accessor;
mod buffers;
mod cameras;
mod draco;
mod error;
mod files;
mod glb;
mod images;
mod import;
mod lights;
mod material;
mod meshopt;
mod model;
mod nodes;
mod primitive;
mod relight;
mod source;
pub mod texture;

pub use cameras::Camera;
pub use error::ImportError;
pub use files::Files;
pub use import::{import, import_with, ImportLimits};
pub use lights::{Light, LightKind};
pub use model::{Dropped, LocalTransform, Material, NodeInfo, Scene, Shading, Surface, Triangle};
pub(crate) use primitive::assemble;
pub use relight::{apply_changes, ChangeError};
pub use source::Source;
