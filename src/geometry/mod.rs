//! Geometry in f64: triangles, bounding boxes, convex clipping, the closed-form form factor
//! from a point to a polygon, and closed-form factors between rectangles.

mod bounds;
mod clip;
pub mod configuration;
mod form_factor;
mod triangle;

pub use bounds::Aabb;
pub use clip::clip;
pub use form_factor::{point_to_outline, point_to_polygon};
pub use triangle::{
    closest_point, longest_edge, triangle_area, triangle_centroid, triangle_normal,
    DEGENERATE_AREA_RATIO,
};
