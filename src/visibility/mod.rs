//! The four hemicube visibility methods of the paper, behind one trait, and the parallel
//! computation of form-factor rows.

mod accum;
mod aggregate;
mod bitbuffer;
mod bsp_back_to_front;
mod bsp_front_to_back;
mod bsp_ids;
mod closed;
mod coverage;
mod idbuffer;
mod merge;
mod pool;
mod rows;
mod scene;
mod zbuffer;

pub use accum::Accum;
pub use aggregate::{aggregate_rows, Aggregated};
pub use bitbuffer::BitBuffer;
pub use pool::Workspaces;
pub use rows::{element_frame, element_rows, FormFactorMatrix};
pub use scene::{Polygon, VisScene, ABSORBED};

use std::sync::Arc;

use crate::hemicube::{DeltaTable, Frame};
use crate::params::Method;

/// One hemicube workspace: computes the form factors from a frame to every receiver.
pub trait Visibility: Send {
    /// Adds `F(frame → j)` into `out` for every receiver `j` the hemicube sees, and with it the
    /// form factor of every pixel `j` covers whether hidden or not (its visible fraction is
    /// the ratio).
    fn form_factors(&mut self, scene: &VisScene, frame: &Frame, out: &mut Accum);
    /// Bytes of this workspace's per-pixel buffers.
    fn hemicube_bytes(&self) -> usize;
}

/// A workspace for `method` at the table's resolution.
pub fn workspace(method: Method, table: Arc<DeltaTable>) -> Box<dyn Visibility> {
    match method {
        Method::Bitbuffer => Box::new(bitbuffer::BitBuffer::new(table)),
        Method::BspFrontToBack => Box::new(bsp_front_to_back::FrontToBack::new(table)),
        Method::BspBackToFront => Box::new(bsp_back_to_front::BackToFront::new(table)),
        Method::Zbuffer => Box::new(zbuffer::ZBuffer::new(table)),
    }
}

/// Pixels of a hemicube at resolution `n`: the top face's N × N and four half faces.
pub fn hemicube_pixels(n: usize) -> usize {
    n * n + 4 * n * (n / 2)
}

/// Bytes of one hemicube's per-pixel buffers for `method` at resolution `n`, without
/// allocating them.
pub fn hemicube_bytes(method: Method, n: usize) -> usize {
    let pixels = hemicube_pixels(n);
    match method {
        Method::Bitbuffer => bitbuffer::words(n) * 8,
        Method::BspFrontToBack | Method::BspBackToFront => pixels * 4,
        Method::Zbuffer => pixels * 8,
    }
}
