//! Outputs of a solve: the form-factor (and later radiosity) JSON documents of API.md.

mod json;

pub use json::{element_records, write_form_factor_json, ElementRecord, FormFactorDocument, Stats};
