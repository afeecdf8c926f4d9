//! The meshed scene: patches that shoot, elements that receive, faces that are seen.

use glam::DVec3;

use super::MeshParams;

/// Patches and elements over welded vertices. A double-sided surface has both faces as
/// patches and elements: each back face follows its front, wound the other way.
///
/// An element is one face (a triangle of the subdivision of a coarse input triangle) or a
/// **cluster** of faces: input triangles smaller than the element size, grouped (see
/// `mesh::cluster`). A patch is one triangle of the coarse subdivision, or a cluster of
/// elements. Either way its elements are contiguous, and so are the faces of an element.
#[derive(Clone, Debug)]
pub struct Mesh {
    /// Welded vertex positions: equal positions share one index.
    pub positions: Vec<DVec3>,
    pub patches: Vec<Patch>,
    /// Elements, grouped by patch: patch `p`'s elements are `p.elements()`.
    pub elements: Vec<Element>,
    /// Faces, grouped by element: element `e`'s faces are `e.faces()`.
    pub faces: Vec<Face>,
    /// The closed loops that bound elements and patches (their outlines, for closed-form
    /// factors), as ranges of `loop_points`.
    pub loops: Vec<Span>,
    pub loop_points: Vec<DVec3>,
    /// Per scene triangle, the glTF node that places it: which object a face is of, where
    /// contact meshing makes two objects share an edge (a slab's end flush with a wall, the
    /// wall cut along it), for the closed shells (`visibility::closed`), which are each
    /// of one object.
    pub objects: Vec<u32>,
    /// The edges of faces that lie on a contact line, as welded vertex pairs, lower first:
    /// light is not averaged across them ([`Mesh::contact_sectors`]).
    pub contact_edges: std::collections::HashSet<[u32; 2]>,
    /// The sizes the mesh was made with.
    pub params: MeshParams,
}

/// A range `first..first + count` of some list.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Span {
    pub first: u32,
    pub count: u32,
}

impl Span {
    pub fn range(self) -> std::ops::Range<usize> {
        self.first as usize..(self.first + self.count) as usize
    }
}

/// One triangle that is seen: a leaf of the subdivision, or a whole input triangle inside a
/// cluster.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Face {
    /// Indices into [`Mesh::positions`], wound like the source triangle (reversed on a back
    /// face).
    pub vertices: [u32; 3],
    /// Index into the scene's triangles.
    pub triangle: u32,
    pub area: f64,
    pub centroid: DVec3,
    /// Unit normal of the face as its element sees it.
    pub normal: DVec3,
    /// The leaf of the element subdivision (or the clustering unit) the face is, or was cut
    /// from by the closure of a refinement: what a [`super::Refinement`] marks.
    pub leaf: super::Leaf,
}

/// A receiving element: one face, or a cluster of faces of one surface.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Element {
    /// Index into [`Mesh::faces`] of the first of its faces.
    pub first_face: u32,
    pub face_count: u32,
    /// Index into [`Mesh::patches`].
    pub patch: u32,
    /// Index into the scene's triangles (of its first face: every face of an element belongs
    /// to one surface, so one material).
    pub triangle: u32,
    pub area: f64,
    /// The area-weighted centroid (off the surface where a cluster is curved).
    pub centroid: DVec3,
    /// The unit normal of the face this element is (the source triangle's, or its negation
    /// for the back face of a double-sided surface); for a cluster the normalised
    /// area-weighted mean of its faces' normals.
    pub normal: DVec3,
    /// A point on the element: its centroid for one face; for a cluster the point of its
    /// faces nearest its centroid (the centroid itself on a flat convex cluster), where a
    /// shooting hemicube is placed.
    pub anchor: DVec3,
    /// The unit normal of the face the anchor lies on (of the first such, on an edge).
    pub anchor_normal: DVec3,
    /// The element's outline: a range of [`Mesh::loops`].
    pub outline: Span,
    /// Whether its faces lie in one plane (see [`FLAT`]): then closed forms through its
    /// outline are exact; a curved cluster seen partly from behind is not what its outline
    /// says.
    pub flat: bool,
    /// The other face of a double-sided element (front ↔ back), if any.
    pub twin: Option<u32>,
}

impl Element {
    pub fn faces(&self) -> std::ops::Range<usize> {
        self.first_face as usize..(self.first_face + self.face_count) as usize
    }
}

/// A shooting patch: a triangle of the coarse subdivision, or a cluster; the union of its
/// elements.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Patch {
    /// The patch's corners when it is one triangle (hemicube samples are spread over it);
    /// `None` for a cluster, whose samples lie on its faces.
    pub corners: Option<[DVec3; 3]>,
    /// Index into the scene's triangles (of its first face).
    pub triangle: u32,
    /// First element of this patch in [`Mesh::elements`].
    pub first_element: u32,
    pub element_count: u32,
    pub area: f64,
    pub centroid: DVec3,
    pub normal: DVec3,
    /// See [`Element::anchor`].
    pub anchor: DVec3,
    pub anchor_normal: DVec3,
    /// The patch's outline: a range of [`Mesh::loops`].
    pub outline: Span,
    /// Whether its faces lie in one plane (see [`Element::flat`]).
    pub flat: bool,
}

/// Faces count as one plane when every unit normal is within 1e-9 of the mean (≈ 4.5e-5
/// rad): a tessellated plane up to rounding; any curvature a cluster can have is far more.
pub const FLAT: f64 = 1e-9;

impl Patch {
    pub fn elements(&self) -> std::ops::Range<usize> {
        let first = self.first_element as usize;
        first..first + self.element_count as usize
    }
}

impl Mesh {
    /// Element `i`'s reflectance and emission: its material's factors, or where textures or
    /// vertex colours vary over it, the area-weighted mean of its faces' looks
    /// ([`crate::scene::Scene::look`]).
    pub fn element_look(&self, scene: &crate::scene::Scene, i: usize) -> ([f64; 3], [f64; 3]) {
        let e = &self.elements[i];
        if scene.is_plain(e.triangle as usize) {
            let m = scene.material_of(&scene.triangles[e.triangle as usize]);
            return (m.reflectance, m.emission);
        }
        let mean = self.element_mean(i, |t, piece| {
            let (r, l) = scene.look(t, piece);
            [r[0], r[1], r[2], l[0], l[1], l[2]]
        });
        ([mean[0], mean[1], mean[2]], [mean[3], mean[4], mean[5]])
    }

    /// The area-weighted mean over element `i`'s faces of `f(source triangle, face corners)`.
    pub fn element_mean<const N: usize>(
        &self,
        i: usize,
        f: impl Fn(usize, &[DVec3; 3]) -> [f64; N],
    ) -> [f64; N] {
        let (mut sum, mut area) = ([0.0; N], 0.0);
        for k in self.elements[i].faces() {
            let face = &self.faces[k];
            let v = f(face.triangle as usize, &self.face_corners(k));
            for c in 0..N {
                sum[c] += face.area * v[c];
            }
            area += face.area;
        }
        sum.map(|x| x / area)
    }

    /// The corner positions of face `f`.
    pub fn face_corners(&self, f: usize) -> [DVec3; 3] {
        self.faces[f].vertices.map(|v| self.positions[v as usize])
    }

    /// The faces of element `i`.
    pub fn faces_of(&self, i: usize) -> &[Face] {
        &self.faces[self.elements[i].faces()]
    }

    /// The faces of patch `p` (those of its elements, which are contiguous).
    pub fn patch_faces(&self, p: usize) -> std::ops::Range<usize> {
        let pt = &self.patches[p];
        let first = self.elements[pt.first_element as usize].first_face as usize;
        let last = &self.elements[pt.first_element as usize + pt.element_count as usize - 1];
        first..(last.first_face + last.face_count) as usize
    }

    /// The closed loops of an outline.
    pub fn outline(&self, outline: Span) -> impl Iterator<Item = &[DVec3]> + '_ {
        self.loops[outline.range()]
            .iter()
            .map(|l| &self.loop_points[l.range()])
    }

    /// Total receiving area: both faces of double-sided surfaces count.
    pub fn area(&self) -> f64 {
        self.elements.iter().map(|e| e.area).sum()
    }

    /// The sides of contact lines at their vertices: for each face with a corner on a contact
    /// edge, keyed by (that vertex, the face), the sector of the faces around the vertex it
    /// belongs to, named by the sector's lowest face. Faces around a vertex are one sector
    /// where they are joined, face to face, across edges that do not lie on a contact line:
    /// the lit floor beside a crate is one sector at a corner of its footprint, the floor
    /// under it another. Empty where the mesh has no contact lines.
    pub fn contact_sectors(&self) -> std::collections::HashMap<(u32, u32), u32> {
        let mut out = std::collections::HashMap::new();
        if self.contact_edges.is_empty() {
            return out;
        }
        let on: std::collections::HashSet<u32> =
            self.contact_edges.iter().flatten().copied().collect();
        let mut around: std::collections::HashMap<u32, Vec<u32>> = Default::default();
        for (f, face) in self.faces.iter().enumerate() {
            for &w in face.vertices.iter().filter(|w| on.contains(w)) {
                around.entry(w).or_default().push(f as u32);
            }
        }
        fn root(parent: &mut [usize], mut i: usize) -> usize {
            while parent[i] != i {
                parent[i] = parent[parent[i]];
                i = parent[i];
            }
            i
        }
        for (w, faces) in around {
            let mut parent: Vec<usize> = (0..faces.len()).collect();
            for i in 0..faces.len() {
                let a = self.faces[faces[i] as usize].vertices;
                for j in i + 1..faces.len() {
                    let b = self.faces[faces[j] as usize].vertices;
                    let joined = a.iter().any(|&q| {
                        q != w
                            && b.contains(&q)
                            && !self.contact_edges.contains(&[w.min(q), w.max(q)])
                    });
                    if joined {
                        let (ri, rj) = (root(&mut parent, i), root(&mut parent, j));
                        // The lower root stays: a sector is named by its lowest face.
                        parent[ri.max(rj)] = ri.min(rj);
                    }
                }
            }
            for (i, &f) in faces.iter().enumerate() {
                let r = root(&mut parent, i);
                out.insert((w, f), faces[r]);
            }
        }
        out
    }

    /// Whether element `i` is a single face.
    pub fn is_single(&self, i: usize) -> bool {
        self.elements[i].face_count == 1
    }
}
