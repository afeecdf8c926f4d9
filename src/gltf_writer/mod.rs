//! Writing glTF 2.0: a small builder for JSON + one binary buffer, output as `.glb` or as a
//! `.gltf` with the buffer in a `data:` URI. Used by the canonical scenes and the tests.

mod builder;
mod material;

pub use builder::{glb, GltfBuilder};
pub use material::add_material;
