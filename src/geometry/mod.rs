//! Geometry in f64: triangles, bounding boxes, convex clipping, and the closed-form form
//! factor from a point to a polygon.

mod bounds;
mod clip;
mod form_factor;
mod triangle;

pub use bounds::Aabb;
pub use clip::clip;
pub use form_factor::point_to_polygon;
pub use triangle::{
    longest_edge, triangle_area, triangle_centroid, triangle_normal, DEGENERATE_AREA_RATIO,
};
