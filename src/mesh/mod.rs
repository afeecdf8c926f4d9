//! Meshing: each scene triangle is cut into shooting patches, and each patch into receiving
//! elements, by longest-edge bisection.
//!
//! **No cracks, by construction.** Bisection always splits the longest edge at its midpoint
//! and stops when the longest edge fits. An edge on a triangle's boundary is therefore split
//! exactly when its own length exceeds the size, whatever the rest of the triangle looks like,
//! so two triangles that share an edge split it into the same 2^k pieces, at bit-identical
//! midpoints (`(a + b) / 2` is commutative in IEEE arithmetic). Vertices are then welded by
//! exact position, so neighbouring elements share vertex indices and the bake can average
//! radiosity at a vertex without seams. This was chosen over per-edge counts with a uniform
//! grid because it needs no global edge table, keeps element shapes bounded (Rivara's
//! longest-edge bisection never makes angles smaller than half the triangle's smallest), and
//! conforms across primitives and nodes, not only within one indexed mesh.

mod bisect;
mod count;
mod model;
mod params;
mod subdivide;
mod weld;

pub use count::{count, MeshCount};
pub use model::{Element, Mesh, Patch};
pub use params::{MeshError, MeshParams};
pub use subdivide::subdivide;
