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

//!
//! **Clusters.** Triangles smaller than a patch are not cut but grouped (`cluster`): into
//! patches of about the patch size and, within each, elements of about the element size,
//! connected, on one surface, their normals within a cone. A cluster is seen through its own
//! faces (the visibility scene holds every face), and reached in closed form through its
//! outline (`outline`), so patches and elements scale with area, not with triangles.

mod bisect;
mod cluster;
mod contact;
mod count;
mod model;
mod outline;
mod pairs;
mod params;
mod refine;
mod sizes;
mod subdivide;
mod weld;

pub use cluster::{Adjacency, CONE_COS};
pub use contact::{ContactLine, Contacts};
pub use count::{count, MeshCount};
pub use model::{Element, Face, Mesh, Patch, Span};
pub use pairs::{COPLANAR, STRAIGHT};
pub use params::{MeshError, MeshParams};
pub use refine::{Leaf, Refinement, MAX_LEVELS};
pub use sizes::{surface_scales, MAX_REFINEMENT};
pub use subdivide::{contacts, subdivide, subdivide_refined};
