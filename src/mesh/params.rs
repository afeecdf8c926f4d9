//! Meshing sizes, resolved from the solve parameters, and meshing errors.

use thiserror::Error;

/// Why meshing could not proceed.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum MeshError {
    /// A size parameter is not a finite number ≥ 0.
    #[error("{name} = {value} is out of range: expected a finite number ≥ 0 (scene units)")]
    InvalidSize { name: &'static str, value: f64 },
    /// The sizes would make more elements than the limit.
    #[error(
        "element_size = {element_size} would make more than {limit} elements; \
         use a larger element_size"
    )]
    TooManyElements { element_size: f64, limit: usize },
}

/// Sizes that drive subdivision, in scene units.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct MeshParams {
    /// Longest edge of a receiving element; 0 = each input triangle is one element.
    pub element_size: f64,
    /// Longest edge of a shooting patch; 0 = patches are the elements.
    pub patch_size: f64,
    /// Most elements meshing may create before it fails.
    pub max_elements: usize,
}

/// The default limit on elements: far beyond what a hemicube solve can afford, small enough
/// that the element list stays within a few hundred megabytes.
pub const DEFAULT_MAX_ELEMENTS: usize = 4_000_000;

/// Elements per bounding-box diagonal when `element_size` is not given (API.md).
const DEFAULT_ELEMENTS_PER_DIAGONAL: f64 = 40.0;
/// Patch edge per element edge when `patch_size` is not given (API.md).
const DEFAULT_PATCH_FACTOR: f64 = 4.0;

impl MeshParams {
    /// Resolves the defaults of API.md: `element_size` = bounding-box diagonal / 40,
    /// `patch_size` = 4 × `element_size`. With `element_size = 0` there is no subdivision at
    /// all: each triangle is one element and its own patch (a patch cannot be smaller than its
    /// elements), so `patch_size` resolves to 0 too.
    pub fn resolve(
        element_size: Option<f64>,
        patch_size: Option<f64>,
        bounds_diagonal: f64,
    ) -> Result<Self, MeshError> {
        for (name, v) in [("element_size", element_size), ("patch_size", patch_size)] {
            if let Some(value) = v.filter(|v| !(v.is_finite() && *v >= 0.0)) {
                return Err(MeshError::InvalidSize { name, value });
            }
        }
        let element_size = element_size.unwrap_or(bounds_diagonal / DEFAULT_ELEMENTS_PER_DIAGONAL);
        let patch_size = match element_size {
            0.0 => 0.0,
            e => patch_size.unwrap_or(DEFAULT_PATCH_FACTOR * e),
        };
        Ok(MeshParams {
            element_size,
            patch_size,
            max_elements: DEFAULT_MAX_ELEMENTS,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_follow_the_api() {
        let p = MeshParams::resolve(None, None, 8.0).unwrap();
        assert_eq!((p.element_size, p.patch_size), (0.2, 0.8));
        let p = MeshParams::resolve(Some(0.5), None, 8.0).unwrap();
        assert_eq!((p.element_size, p.patch_size), (0.5, 2.0));
        let p = MeshParams::resolve(Some(0.0), Some(3.0), 8.0).unwrap();
        assert_eq!((p.element_size, p.patch_size), (0.0, 0.0));
    }

    #[test]
    fn bad_sizes_name_the_parameter() {
        let e = MeshParams::resolve(Some(-1.0), None, 1.0)
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("element_size = -1 is out of range"), "{e}");
        let e = MeshParams::resolve(None, Some(f64::NAN), 1.0)
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("patch_size = NaN"), "{e}");
    }
}
