//! From a scene and validated parameters to results. So far: the full form-factor matrix.

mod form_factors;

pub use form_factors::{form_factors, FormFactors};
