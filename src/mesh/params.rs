//! Meshing sizes, resolved from the solve parameters, and meshing errors.

use thiserror::Error;

/// Why meshing could not proceed.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum MeshError {
    /// A size parameter is not a finite number ≥ 0.
    #[error("{name} = {value} is out of range: expected a finite number ≥ 0 (scene units)")]
    InvalidSize { name: &'static str, value: f64 },
    /// A patch is a group of elements, so it cannot be smaller than one.
    #[error(
        "patch_size = {patch_size:?} is smaller than element_size = {element_size:?}: a patch is a \
         group of elements, so use patch_size ≥ element_size, or patch_size = 0 for patches \
         that are the elements"
    )]
    PatchSmallerThanElement { patch_size: f64, element_size: f64 },
    /// The sizes would make more patches or elements than the limit (counted before anything
    /// is allocated).
    #[error(
        "{name} = {value:?} would make {} {what}, more than the limit of {limit} (counted \
         before meshing); use a larger {name}",
        about(*estimated)
    )]
    TooMany {
        /// The parameter that sets the count: `element_size` or `patch_size`.
        name: &'static str,
        value: f64,
        /// `elements` or `patches`.
        what: &'static str,
        /// The count extrapolated from the area walked when the limit was passed (infinite
        /// when the leaves walked were too small to have an area in f64).
        estimated: f64,
        limit: usize,
    },
}

fn about(estimated: f64) -> String {
    if estimated.is_finite() {
        format!("about {estimated:.2e}")
    } else {
        "unboundedly many".into()
    }
}

/// Sizes that drive subdivision, in scene units.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct MeshParams {
    /// Longest edge of a receiving element; 0 = each input triangle is one element.
    pub element_size: f64,
    /// Longest edge of a shooting patch; 0 = patches are the elements.
    pub patch_size: f64,
    /// Elements at least per glTF node's bounding-box diagonal (`object_elements`): a node
    /// smaller than this many scene element sizes is meshed at its own diagonal / this
    /// (`mesh::surface_scales`); 0 = off.
    pub object_elements: f64,
    /// Most elements meshing may create before it fails.
    pub max_elements: usize,
    /// Whether `patch_size` was given rather than derived from `element_size`: an error about
    /// too many patches names the size the caller chose.
    #[serde(skip)]
    pub patch_size_given: bool,
    /// Whether input triangles smaller than the sizes are clustered (the default); off for
    /// form-factor jobs, whose rows and element records are per triangle.
    #[serde(skip)]
    pub cluster: bool,
    /// Whether, with `element_size = 0`, coplanar triangle pairs forming a convex quad are
    /// one element and one patch (`mesh::pairs`): for node-aggregated form factors, whose
    /// output is per node; off elsewhere, where API.md makes each triangle one element.
    #[serde(skip)]
    pub polygons: bool,
    /// Whether triangles cut into patches are first cut along their contact lines (where
    /// another surface touches or passes through them, `mesh::contact`), so that no patch or
    /// element straddles one (the default); off for form-factor jobs, whose elements are
    /// per triangle, and with `contacts=false`.
    pub contacts: bool,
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
    /// elements), so `patch_size` resolves to 0 too. An explicit `patch_size` below
    /// `element_size` (other than 0) is refused rather than clamped: it names a patch finer
    /// than its elements, which is no layout at all, and silently raising it would solve
    /// something other than what was asked.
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
        let patch_size_given = patch_size.is_some();
        let patch_size = match element_size {
            0.0 => 0.0,
            e => patch_size.unwrap_or(DEFAULT_PATCH_FACTOR * e),
        };
        if patch_size != 0.0 && patch_size < element_size {
            return Err(MeshError::PatchSmallerThanElement {
                patch_size,
                element_size,
            });
        }
        Ok(MeshParams {
            element_size,
            patch_size,
            object_elements: 0.0,
            max_elements: DEFAULT_MAX_ELEMENTS,
            patch_size_given: patch_size_given && patch_size > 0.0,
            cluster: true,
            polygons: false,
            contacts: true,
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

    #[test]
    fn a_patch_finer_than_its_elements_is_refused() {
        let e = MeshParams::resolve(None, Some(5e-324), 8.0).unwrap_err();
        assert_eq!(
            e,
            MeshError::PatchSmallerThanElement {
                patch_size: 5e-324,
                element_size: 0.2
            }
        );
        assert!(e.to_string().starts_with("patch_size = 5e-324 is smaller"));
        // Equal sizes, and 0 (patches are the elements), are layouts.
        assert!(MeshParams::resolve(Some(0.2), Some(0.2), 8.0).is_ok());
        assert!(MeshParams::resolve(Some(0.2), Some(0.0), 8.0).is_ok());
    }
}
