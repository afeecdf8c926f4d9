//! From a scene and validated parameters to radiosity: progressive refinement (patches
//! shoot, elements receive) or, with `form_factors`, the full element matrix and
//! Gauss–Seidel.

mod adapt;
mod control;
mod direct;
mod form_factors;
mod gather;
mod memory;
mod problem;
mod samples;
#[cfg(test)]
pub(crate) use samples::splitmix;
mod shoot;
mod solution;
mod solve;
mod transport;

pub use control::{Control, Progress, ProgressSnapshot, Stage, StopReason};
pub use direct::{irradiance_from, light_factors, range_window, solid_angle, spot_falloff};
pub use form_factors::{
    form_factors, surface_form_factors, FormFactors, NodeGroups, SurfaceFormFactors,
};
pub use memory::{estimate as estimate_memory, MemoryEstimate};
pub use solution::{Energy, Solution};
pub use solve::{relight, relight_meshed, solve, solve_meshed, Solved};
pub use transport::{Entry, Transport, ENTRY_BYTES};
