//! Geometric primitives in f64: triangles and bounding boxes.

mod bounds;
mod triangle;

pub use bounds::Aabb;
pub use triangle::{
    longest_edge, triangle_area, triangle_centroid, triangle_normal, DEGENERATE_AREA_RATIO,
};
