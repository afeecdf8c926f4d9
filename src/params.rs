//! Solve parameters: raw values as they arrive (query string, CLI) and the validated settings
//! the core works with. Names follow API.md.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::mesh::{MeshError, MeshParams};

/// The hemicube visibility variant (`method`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// Nearest first over the BSP tree, one FREE/OCCUPIED bit per pixel; a polygon's form
    /// factor is summed from the free pixels it covers while it is projected.
    #[default]
    Bitbuffer,
    /// Nearest first over the BSP tree; an element id per pixel, written only where free;
    /// form factors summed after drawing.
    BspFrontToBack,
    /// Painter's order over the BSP tree (farthest first, overwriting); an element id per
    /// pixel; form factors summed after drawing.
    BspBackToFront,
    /// The classical Z-buffer: any order, an element id and a depth per pixel; form factors
    /// summed after drawing.
    Zbuffer,
}

impl Method {
    pub const ALL: [Method; 4] = [
        Method::Bitbuffer,
        Method::BspFrontToBack,
        Method::BspBackToFront,
        Method::Zbuffer,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Method::Bitbuffer => "bitbuffer",
            Method::BspFrontToBack => "bsp-front-to-back",
            Method::BspBackToFront => "bsp-back-to-front",
            Method::Zbuffer => "zbuffer",
        }
    }
}

impl fmt::Display for Method {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Method {
    type Err = ParamError;
    fn from_str(s: &str) -> Result<Self, ParamError> {
        Method::ALL
            .into_iter()
            .find(|m| m.name() == s)
            .ok_or_else(|| {
                ParamError::new(
                    "method",
                    s,
                    "bitbuffer, bsp-front-to-back, bsp-back-to-front or zbuffer",
                )
            })
    }
}

/// A parameter out of range: names the parameter, the value and what is allowed.
#[derive(Debug, Error, Clone, PartialEq)]
#[error("{name} = {value} is out of range: expected {expected}")]
pub struct ParamError {
    pub name: &'static str,
    pub value: String,
    pub expected: &'static str,
}

impl ParamError {
    pub fn new(name: &'static str, value: impl fmt::Display, expected: &'static str) -> Self {
        ParamError {
            name,
            value: value.to_string(),
            expected,
        }
    }
}

impl From<MeshError> for ParamError {
    fn from(e: MeshError) -> Self {
        match e {
            MeshError::InvalidSize { name, value } => {
                ParamError::new(name, value, "a finite number ≥ 0 (scene units)")
            }
            MeshError::TooManyElements { element_size, .. } => ParamError::new(
                "element_size",
                element_size,
                "a size that makes fewer elements than the limit",
            ),
        }
    }
}

/// Smallest and largest hemicube resolution (API.md). 4096 keeps the shared delta form
/// factor tables at 128 MiB and a Z-buffer hemicube at 384 MiB.
pub const MIN_RESOLUTION: u32 = 8;
pub const MAX_RESOLUTION: u32 = 4096;
pub const DEFAULT_RESOLUTION: u32 = 256;

/// Parameters as they arrive, unvalidated. `None` means "the default".
#[derive(Clone, Debug, Default, PartialEq, Deserialize)]
pub struct RawParams {
    pub method: Option<String>,
    pub resolution: Option<i64>,
    pub element_size: Option<f64>,
    pub patch_size: Option<f64>,
}

/// The validated settings of one form-factor computation or solve.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct SolveParams {
    pub method: Method,
    /// Top face N × N pixels, side faces N × N/2; even, 8..=4096.
    pub resolution: u32,
    pub mesh: MeshParams,
}

/// Checks a hemicube resolution: an even integer in 8..=4096.
pub fn check_resolution(n: i64) -> Result<u32, ParamError> {
    if (MIN_RESOLUTION as i64..=MAX_RESOLUTION as i64).contains(&n) && n % 2 == 0 {
        Ok(n as u32)
    } else {
        Err(ParamError::new(
            "resolution",
            n,
            "an even integer in 8..=4096",
        ))
    }
}

impl RawParams {
    /// Validates every value; mesh sizes default from the scene's bounding-box diagonal.
    pub fn validate(&self, bounds_diagonal: f64) -> Result<SolveParams, ParamError> {
        let method = match &self.method {
            Some(m) => m.parse()?,
            None => Method::default(),
        };
        let resolution = check_resolution(self.resolution.unwrap_or(DEFAULT_RESOLUTION as i64))?;
        let mesh = MeshParams::resolve(self.element_size, self.patch_size, bounds_diagonal)?;
        Ok(SolveParams {
            method,
            resolution,
            mesh,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn methods_round_trip_their_api_names() {
        for m in Method::ALL {
            assert_eq!(m.name().parse::<Method>().unwrap(), m);
            assert_eq!(serde_json::to_value(m).unwrap(), m.name());
        }
        let e = "painter".parse::<Method>().unwrap_err().to_string();
        assert!(
            e.starts_with("method = painter is out of range: expected bitbuffer"),
            "{e}"
        );
    }

    #[test]
    fn resolutions_are_even_and_bounded() {
        assert_eq!(check_resolution(8), Ok(8));
        assert_eq!(check_resolution(4096), Ok(4096));
        for bad in [6, 7, 255, 4098, 8192, -8] {
            let e = check_resolution(bad).unwrap_err().to_string();
            assert_eq!(
                e,
                format!("resolution = {bad} is out of range: expected an even integer in 8..=4096")
            );
        }
    }

    #[test]
    fn defaults_apply() {
        let p = RawParams::default().validate(4.0).unwrap();
        assert_eq!(
            (p.method, p.resolution, p.mesh.element_size),
            (Method::Bitbuffer, 256, 0.1)
        );
    }
}
