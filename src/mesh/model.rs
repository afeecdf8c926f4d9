//! The meshed scene: patches that shoot, elements that receive.

use glam::DVec3;

use super::MeshParams;

/// Patches and elements over welded vertices.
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
    /// The source triangle's unit normal.
    pub normal: DVec3,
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

    pub fn area(&self) -> f64 {
        self.elements.iter().map(|e| e.area).sum()
    }
}
