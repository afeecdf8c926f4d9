//! The meshed scene: patches that shoot, elements that receive.

use glam::DVec3;

use super::MeshParams;

/// Patches and elements over welded vertices. A double-sided surface has both faces as
/// patches and elements: each back face follows its front, wound the other way.
#[derive(Clone, Debug)]
pub struct Mesh {
    /// Welded vertex positions: equal positions share one index.
    pub positions: Vec<DVec3>,
    pub patches: Vec<Patch>,
    /// Elements, grouped by patch: patch `p`'s elements are `p.elements()`.
    pub elements: Vec<Element>,
    /// The sizes the mesh was made with.
    pub params: MeshParams,
}

/// A receiving element: a triangle of the subdivision.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Element {
    /// Indices into [`Mesh::positions`], wound like the source triangle.
    pub vertices: [u32; 3],
    /// Index into [`Mesh::patches`].
    pub patch: u32,
    /// Index into the scene's triangles.
    pub triangle: u32,
    pub area: f64,
    pub centroid: DVec3,
    /// The unit normal of the face this element is: the source triangle's, or its negation
    /// for the back face of a double-sided surface.
    pub normal: DVec3,
    /// The other face of a double-sided element (front ↔ back), if any.
    pub twin: Option<u32>,
}

/// A shooting patch: a triangle of the coarse subdivision, the union of its elements.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Patch {
    pub corners: [DVec3; 3],
    /// Index into the scene's triangles.
    pub triangle: u32,
    /// First element of this patch in [`Mesh::elements`].
    pub first_element: u32,
    pub element_count: u32,
    pub area: f64,
    pub centroid: DVec3,
    pub normal: DVec3,
}

impl Patch {
    pub fn elements(&self) -> std::ops::Range<usize> {
        let first = self.first_element as usize;
        first..first + self.element_count as usize
    }
}

impl Mesh {
    /// The corner positions of element `i`.
    pub fn element_corners(&self, i: usize) -> [DVec3; 3] {
        self.elements[i]
            .vertices
            .map(|v| self.positions[v as usize])
    }

    /// Total receiving area: both faces of double-sided surfaces count.
    pub fn area(&self) -> f64 {
        self.elements.iter().map(|e| e.area).sum()
    }
}
