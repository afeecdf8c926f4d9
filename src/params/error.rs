//! A parameter that is unknown or out of range.

use std::fmt;

use thiserror::Error;

use crate::mesh::MeshError;

/// A bad parameter, named with what is allowed.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ParamError {
    #[error("{name} = {value} is out of range: expected {expected}")]
    OutOfRange {
        name: &'static str,
        value: String,
        expected: &'static str,
    },
    #[error("unknown parameter {0:?}; the parameters are: {known}", known = super::solve::NAMES.join(", "))]
    Unknown(String),
    /// A value in range that this scene cannot afford (too many elements, or more memory
    /// than the server's budget); `why` says by how much.
    #[error("{why}")]
    Refused { name: &'static str, why: String },
    /// The same parameter given twice (which value was meant is not clear).
    #[error("parameter {0} is given more than once")]
    Repeated(String),
}

impl ParamError {
    pub fn new(name: &'static str, value: impl fmt::Display, expected: &'static str) -> Self {
        ParamError::OutOfRange {
            name,
            value: value.to_string(),
            expected,
        }
    }

    /// The parameter at fault.
    pub fn name(&self) -> &str {
        match self {
            ParamError::OutOfRange { name, .. } => name,
            ParamError::Refused { name, .. } => name,
            ParamError::Unknown(name) | ParamError::Repeated(name) => name,
        }
    }
}

impl From<MeshError> for ParamError {
    fn from(e: MeshError) -> Self {
        match e {
            MeshError::InvalidSize { name, value } => {
                ParamError::new(name, value, "a finite number ≥ 0 (scene units)")
            }
            MeshError::PatchSmallerThanElement { .. } => ParamError::Refused {
                name: "patch_size",
                why: e.to_string(),
            },
            MeshError::TooMany { name, .. } => ParamError::Refused {
                name,
                why: e.to_string(),
            },
        }
    }
}
