//! The hemicube visibility method.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use super::ParamError;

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
}
