//! Solve parameters: raw values as they arrive (query string, CLI), all as text, and the
//! validated settings the core works with. Names follow API.md.

mod error;
mod method;
mod quality;
mod solve;

pub use error::ParamError;
pub use method::Method;
pub use quality::{Preset, Quality};
pub use solve::{
    check_resolution, Aggregate, Exposure, FfFormat, Output, RawParams, SolveParams, Transfer,
    MAX_RESOLUTION, MIN_RESOLUTION, NAMES,
};
