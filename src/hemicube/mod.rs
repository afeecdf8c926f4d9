//! The hemicube: a frame at a point, five faces of pixels, delta form factor tables, and the
//! clipping, projection and scan conversion that every visibility method shares.
//!
//! Resolution N: the top face has N × N pixels, each side face N columns × N/2 rows (the
//! half above the base plane). Coverage has one rule for all methods: a pixel is covered when
//! its centre is inside the projected polygon, with the top-left rule for centres exactly on
//! an edge, so polygons that share an edge never both cover a pixel.

mod delta;
mod face;
mod frame;
mod project;
mod raster;

pub use delta::{DeltaTable, RowFit, FIT_FROM};
pub use face::{Face, FACES};
pub use frame::{Frame, GENERIC_TURN};
pub use project::{face_of, holds_centre, PixelRect, Projector, Side, Span};
