//! Scene triangles → patches → elements → faces.

use std::convert::Infallible;

use glam::DVec3;

use super::bisect::bisect;
use super::cluster::{Adjacency, Grower, Unit};
use super::contact::{self, Contacts};
use super::count::{count_with, layout};
use super::model::{Face, Span};

use super::outline::boundary;
use super::pairs::{quad_partners, NONE};
use super::refine::{conform, refined};
use super::weld::{key, Welder};
use super::{surface_scales, Element, Leaf, Mesh, MeshError, MeshParams, Patch, Refinement};
use crate::geometry::{
    closest_point, longest_edge, triangle_area, triangle_centroid, triangle_normal,
};
use crate::scene::{Scene, Triangle};

/// An input triangle is clustered when its longest edge fits the patch size within this
/// relative slack (the bisection's own: such a triangle would be one patch, uncut).
const FITS: f64 = 1.0 + 1e-9;

/// Meshes every triangle of `scene` at the sizes of `params`. The mesh is counted first
/// ([`count`]): sizes that would pass `params.max_elements` are refused before anything is
/// allocated. The count is of faces, an upper bound on patches and elements once small
/// triangles are clustered.
///
/// A triangle longer than the patch size is cut by bisection into patches and elements, as
/// it always was. With `params.cluster`, the others (smaller than a patch, each cut to the
/// element size if it is larger) are grouped into patches and, within each patch, into
/// elements (`mesh::cluster`): a dense input gets about as many patches and elements as
/// a coarse one of the same area.
pub fn subdivide(scene: &Scene, params: &MeshParams) -> Result<Mesh, MeshError> {
    subdivide_refined(scene, params, &Refinement::default(), params.max_elements)
}

/// [`subdivide`] with the leaves `refinement` marks split once more (adaptive elements, see
/// `mesh::refine`), and every face then closed against the refined vertices so that the mesh
/// has no T-vertex. The patches are those of the unrefined mesh (a refinement marks element
/// leaves only). Meshes twice: once for the refined vertices, once closed against them (the
/// closure adds none). The scene is counted against `params.max_elements` before meshing,
/// as [`subdivide`] counts it (the count is a bound before clustering: at least a patch per
/// input triangle, which a dense level's clusters are far below); a refinement that would
/// make more than `limit` elements is refused.
pub fn subdivide_refined(
    scene: &Scene,
    params: &MeshParams,
    refinement: &Refinement,
    limit: usize,
) -> Result<Mesh, MeshError> {
    let started = std::time::Instant::now();
    let contacts = contacts(scene, params);
    tracing::debug!(
        cut = contacts.lines.len(),
        clustered = contacts.between.len(),
        ms = started.elapsed().as_millis() as u64,
        "triangles with contact lines"
    );
    let counted = count_with(scene, params, &contacts)?;
    if refinement.is_empty() {
        return Ok(build(scene, params, &counted, &contacts, refinement, None));
    }
    let too_many = |elements: usize| MeshError::TooMany {
        name: "element_size",
        value: params.element_size,
        what: "elements once refined",
        estimated: elements as f64,
        limit,
    };
    let open = build(scene, params, &counted, &contacts, refinement, None);
    if open.elements.len() > limit {
        return Err(too_many(open.elements.len()));
    }
    let vertices: std::collections::HashSet<[u64; 3]> =
        open.positions.iter().map(|&p| key(p)).collect();
    drop(open);
    let is_vertex = |p: DVec3| vertices.contains(&key(p));
    let closed = build(
        scene,
        params,
        &counted,
        &contacts,
        refinement,
        Some(&is_vertex),
    );
    // The closure's pieces are elements too.
    if closed.elements.len() > limit {
        return Err(too_many(closed.elements.len()));
    }
    Ok(closed)
}

/// Whether `tri`, on a surface whose patch size is `patch_size`, is clustered (grouped with
/// its neighbours into patches and elements, `mesh::cluster`) rather than cut into patches.
fn clustered(params: &MeshParams, tri: &Triangle, patch_size: f64) -> bool {
    params.cluster && patch_size > 0.0 && longest_edge(&tri.vertices) <= patch_size * FITS
}

/// The contact lines of `scene` (none without subdivision or with `params.contacts` off;
/// `mesh::contact`): on the triangles `params` cuts into patches what [`subdivide`] and
/// [`super::count`] cut the patches along, on those it clusters what no cluster grows across.
pub fn contacts(scene: &Scene, params: &MeshParams) -> Contacts {
    let (scene_patch, _) = layout(params);
    if !params.contacts || scene_patch == 0.0 {
        return Contacts::default();
    }
    let scales = surface_scales(scene, params);
    let (between, lines) = contact::find(scene).into_iter().partition(|(t, _)| {
        let tri = &scene.triangles[*t as usize];
        clustered(params, tri, scene_patch * scales[tri.surface as usize])
    });
    Contacts { lines, between }
}

/// One meshing pass: `closure`, where given, says which points are vertices of the refined
/// mesh (every face is closed against them).
fn build(
    scene: &Scene,
    params: &MeshParams,
    counted: &super::MeshCount,
    contacts: &Contacts,
    refinement: &Refinement,
    closure: Option<&dyn Fn(DVec3) -> bool>,
) -> Mesh {
    let (scene_patch, scene_element) = layout(params);
    let scales = surface_scales(scene, params);
    let mut b = Builder {
        welder: Welder::with_capacity(counted.vertices as usize),
        mesh: Mesh {
            positions: Vec::new(),
            patches: Vec::with_capacity(counted.patches as usize),
            elements: Vec::with_capacity(counted.elements as usize),
            faces: Vec::with_capacity(counted.elements as usize),
            loops: Vec::new(),
            loop_points: Vec::new(),
            objects: scene
                .triangles
                .iter()
                .map(|t| scene.surfaces[t.surface as usize].node as u32)
                .collect(),
            contact_edges: Default::default(),
            params: *params,
        },
    };
    let partners = if params.polygons && scene_element == 0.0 {
        let vertices: Vec<[u32; 3]> = scene
            .triangles
            .iter()
            .map(|t| t.vertices.map(|p| b.welder.index_of(p)))
            .collect();
        quad_partners(scene, &vertices)
    } else {
        Vec::new()
    };
    let mut small: Vec<Unit> = Vec::new();
    for (ti, tri) in scene.triangles.iter().enumerate() {
        if let Some(&u) = partners.get(ti).filter(|&&u| u != NONE) {
            // A convex quad of two coplanar triangles: one element, one patch, emitted at
            // its first triangle.
            if (u as usize) < ti {
                continue;
            }
            let first_patch = b.mesh.patches.len();
            let first = b.mesh.elements.len();
            for t in [ti, u as usize] {
                let v = scene.triangles[t].vertices;
                let normal = triangle_normal(&v).unwrap_or(DVec3::Z);
                b.face(v, t as u32, normal, Leaf::of(&v, 0));
            }
            b.element(2);
            b.patch(first, None);
            if scene.material_of(tri).double_sided {
                b.back_faces(first_patch);
            }
            continue;
        }
        // The importer keeps only triangles that have a normal.
        let normal = triangle_normal(&tri.vertices).unwrap_or(DVec3::Z);
        let triangle = ti as u32;
        let scale = scales[tri.surface as usize];
        let (patch_size, element_size) = (scene_patch * scale, scene_element * scale);
        if clustered(params, tri, patch_size) {
            let Ok(()) = bisect(tri.vertices, element_size, &mut |v| -> Result<
                _,
                Infallible,
            > {
                refined(v, element_size, 0, refinement, &mut |w, leaf, size| {
                    let mut unit = |x: [DVec3; 3]| {
                        small.push(Unit {
                            corners: x,
                            vertices: x.map(|p| b.welder.index_of(p)),
                            triangle,
                            normal,
                            centroid: triangle_centroid(&x),
                            leaf,
                            size,
                        })
                    };
                    match closure {
                        Some(is_vertex) => conform(w, is_vertex, &mut unit),
                        None => unit(w),
                    }
                });
                Ok(())
            });
            continue;
        }
        let first_patch = b.mesh.patches.len();
        // Infallible: the count above has refused what would pass the limit.
        let mut patch_leaf = |corners: [DVec3; 3]| -> Result<(), Infallible> {
            let first = b.mesh.elements.len();
            let Ok(()) = bisect(corners, element_size, &mut |v| -> Result<_, Infallible> {
                // Each piece of the closure its own element: a single face, which the hemicube
                // resolves and the closed forms reach as the leaves they are.
                refined(v, element_size, 0, refinement, &mut |w, leaf, _| {
                    let mut element = |x: [DVec3; 3]| {
                        b.face(x, triangle, normal, leaf);
                        b.element(1);
                    };
                    match closure {
                        Some(is_vertex) => conform(w, is_vertex, &mut element),
                        None => element(w),
                    }
                });
                Ok(())
            });
            b.patch(first, Some(corners));
            Ok(())
        };
        // Each patch cut along the triangle's contact lines: the pieces are the patches.
        let Ok(()) = bisect(tri.vertices, patch_size, &mut |corners| {
            contacts.cut(triangle, corners, &mut patch_leaf)
        });
        if scene.material_of(tri).double_sided {
            b.back_faces(first_patch);
        }
    }
    if !small.is_empty() {
        b.clusters(scene, contacts, &small, scene_patch, scene_element, &scales);
    }
    let mut mesh = b.mesh;
    mesh.positions = b.welder.positions;
    mesh.contact_edges = contact_edges(scene, &mesh, contacts);
    mesh
}

/// The units around a vertex each is tested against, in [`sides`]: more than meet at a
/// vertex of an ordinary mesh (6 on a regular grid), while the pairs stay linear in the
/// units at the hub of a fan (a UV sphere's pole has as many as it has slices).
const FAN: usize = 16;

/// The regions clusters grow in: the units of one surface joined through shared vertices,
/// except where a contact line lies between two of them ([`Contacts::apart`]), so that the
/// floor under a crate and the floor around it are clustered apart, each unit on the side of
/// its centroid. Two units around a vertex are tested against the lines of every triangle
/// of their surface around it: the segment between their centroids crosses the triangles
/// between them, not only their own. Each unit is tested against the next [`FAN`] of its
/// surface around the vertex (every pair, around a vertex of an ordinary mesh; at the hub of
/// a fan of thousands, a bounded number, its units joined through their rims too). Without
/// lines, a surface's units are one region (as the surface was).
fn sides(units: &[Unit], adjacency: &Adjacency, surface: &[u32], contacts: &Contacts) -> Vec<u32> {
    if contacts.between.is_empty() {
        return surface.to_vec();
    }
    // Union-find, the smaller index the root.
    let mut parent: Vec<u32> = (0..units.len() as u32).collect();
    fn root(parent: &mut [u32], mut u: u32) -> u32 {
        while parent[u as usize] != u {
            let up = parent[parent[u as usize] as usize];
            parent[u as usize] = up;
            u = up;
        }
        u
    }
    // The triangles around the vertex with lines on them, and their surfaces; the units
    // around it by surface.
    let mut lined: Vec<(u32, u32)> = Vec::new();
    let mut by_surface: Vec<(u32, u32)> = Vec::new();
    for v in 0..adjacency.vertices() {
        let around = adjacency.around(v);
        lined.clear();
        lined.extend(
            around
                .iter()
                .map(|&u| (surface[u as usize], units[u as usize].triangle))
                .filter(|(_, t)| contacts.between.contains_key(t)),
        );
        lined.sort_unstable();
        lined.dedup();
        by_surface.clear();
        by_surface.extend(around.iter().map(|&u| (surface[u as usize], u)));
        by_surface.sort_unstable();
        for group in by_surface.chunk_by(|a, b| a.0 == b.0) {
            let on = group[0].0;
            // Only the lines on their own surface: another's (a wall's, where a crate
            // stands against it) lie off this one.
            let lines = || lined.iter().filter(move |l| l.0 == on).map(|l| l.1);
            let free = lines().next().is_none();
            for (k, &(_, u)) in group.iter().enumerate() {
                // Without a line each unit joins the next; with one, the next FAN.
                let next = if free { 1 } else { FAN };
                for &(_, n) in group.iter().skip(k + 1).take(next) {
                    let (a, b) = (&units[u as usize], &units[n as usize]);
                    if !free && contacts.apart(lines(), a.centroid, b.centroid) {
                        continue;
                    }
                    let (a, b) = (root(&mut parent, u), root(&mut parent, n));
                    parent[a.max(b) as usize] = a.min(b);
                }
            }
        }
    }
    (0..units.len() as u32)
        .map(|u| root(&mut parent, u))
        .collect()
}

/// The edges of `mesh`'s faces that lie on a contact line of their source triangle.
fn contact_edges(
    scene: &Scene,
    mesh: &Mesh,
    contacts: &Contacts,
) -> std::collections::HashSet<[u32; 2]> {
    let mut edges = std::collections::HashSet::new();
    if contacts.lines.is_empty() {
        return edges;
    }
    for face in &mesh.faces {
        let Some(lines) = contacts.lines.get(&face.triangle) else {
            continue;
        };
        let tol = Contacts::tolerance(scene, face.triangle);
        for i in 0..3 {
            let (a, b) = (face.vertices[i], face.vertices[(i + 1) % 3]);
            let (p, q) = (mesh.positions[a as usize], mesh.positions[b as usize]);
            if lines.iter().any(|l| l.holds(p, tol) && l.holds(q, tol)) {
                edges.insert([a.min(b), a.max(b)]);
            }
        }
    }
    edges
}

struct Builder {
    welder: Welder,
    mesh: Mesh,
}

impl Builder {
    fn face(&mut self, v: [DVec3; 3], triangle: u32, normal: DVec3, leaf: Leaf) {
        let vertices = v.map(|p| self.welder.index_of(p));
        self.face_at(vertices, v, triangle, normal, leaf);
    }

    fn face_at(
        &mut self,
        vertices: [u32; 3],
        v: [DVec3; 3],
        triangle: u32,
        normal: DVec3,
        leaf: Leaf,
    ) {
        self.mesh.faces.push(Face {
            vertices,
            triangle,
            area: triangle_area(&v),
            centroid: triangle_centroid(&v),
            normal,
            leaf,
        });
    }

    /// The summary and outline of the faces from `first_face` on: the loop of `corners` when
    /// they are one triangle, else the faces' boundary loops.
    fn region(&mut self, first_face: usize, corners: Option<[DVec3; 3]>) -> (Summary, Span) {
        let m = &mut self.mesh;
        let faces = &m.faces[first_face..];
        let summary = Summary::of(faces, &self.welder.positions);
        let outline = match corners {
            Some(c) => {
                m.loops.push(Span {
                    first: m.loop_points.len() as u32,
                    count: 3,
                });
                m.loop_points.extend(c);
                Span {
                    first: m.loops.len() as u32 - 1,
                    count: 1,
                }
            }
            None => {
                let vertices: Vec<[u32; 3]> = faces.iter().map(|f| f.vertices).collect();
                boundary(
                    &vertices,
                    &self.welder.positions,
                    &mut m.loops,
                    &mut m.loop_points,
                )
            }
        };
        (summary, outline)
    }

    /// Makes an element of the last `count` faces, for the patch being built (the next one).
    fn element(&mut self, count: usize) {
        let first = self.mesh.faces.len() - count;
        let (s, outline) = self.region(first, None);
        let m = &mut self.mesh;
        m.elements.push(Element {
            first_face: first as u32,
            face_count: count as u32,
            patch: m.patches.len() as u32,
            triangle: m.faces[first].triangle,
            area: s.area,
            centroid: s.centroid,
            normal: s.normal,
            anchor: s.anchor,
            anchor_normal: s.anchor_normal,
            outline,
            flat: s.flat,
            twin: None,
        });
    }

    /// Makes a patch of the elements from `first` on; `corners` when it is one triangle.
    fn patch(&mut self, first: usize, corners: Option<[DVec3; 3]>) {
        let first_face = self.mesh.elements[first].first_face as usize;
        let (s, outline) = self.region(first_face, corners);
        let m = &mut self.mesh;
        m.patches.push(Patch {
            corners,
            triangle: m.faces[first_face].triangle,
            first_element: first as u32,
            element_count: (m.elements.len() - first) as u32,
            area: s.area,
            centroid: s.centroid,
            normal: s.normal,
            anchor: s.anchor,
            anchor_normal: s.anchor_normal,
            outline,
            flat: s.flat,
        });
    }

    /// Clusters the small triangles' units into patches and elements (see `mesh::cluster`):
    /// patches at the scene's patch size times each unit's surface's scale, elements at each
    /// unit's own size (the same, halved by each refinement), only units of one refinement
    /// depth together (a coarser seed would take the finer units back in).
    fn clusters(
        &mut self,
        scene: &Scene,
        contacts: &Contacts,
        units: &[Unit],
        patch_size: f64,
        element_size: f64,
        scales: &[f64],
    ) {
        let adjacency = Adjacency::new(units, self.welder.positions.len());
        let surface: Vec<u32> = units
            .iter()
            .map(|u| scene.triangles[u.triangle as usize].surface)
            .collect();
        let scale: Vec<f64> = surface.iter().map(|&s| scales[s as usize]).collect();
        let side = sides(units, &adjacency, &surface, contacts);
        let all: Vec<u32> = (0..units.len() as u32).collect();
        let patches =
            Grower::new(units, &adjacency).grow(&all, &side, |u| patch_size * scale[u as usize]);
        let mut in_patch = vec![0u32; units.len()];
        for (k, p) in patches.iter().enumerate() {
            for &u in p {
                in_patch[u as usize] = k as u32;
            }
        }
        // Regions of element growth: one patch and one depth (≤ MAX_LEVELS < 8).
        let region: Vec<u32> = units
            .iter()
            .zip(&in_patch)
            .map(|(u, &p)| p * 8 + u.leaf.depth as u32)
            .collect();
        let mut elements = Grower::new(units, &adjacency);
        for members in &patches {
            let first_patch = self.mesh.patches.len();
            let first_element = self.mesh.elements.len();
            let groups = if element_size > 0.0 {
                elements.grow(members, &region, |u| units[u as usize].size)
            } else {
                vec![members.clone()]
            };
            for group in groups {
                for &u in &group {
                    let u = units[u as usize];
                    self.face_at(u.vertices, u.corners, u.triangle, u.normal, u.leaf);
                }
                self.element(group.len());
            }
            let single = self.mesh.elements.len() == first_element + 1
                && self.mesh.elements[first_element].face_count == 1;
            let corners = single.then(|| units[members[0] as usize].corners);
            self.patch(first_element, corners);
            let tri = &scene.triangles[units[members[0] as usize].triangle as usize];
            if scene.material_of(tri).double_sided {
                self.back_faces(first_patch);
            }
        }
    }

    /// Gives the patches from `first_patch` on a back face each: the same faces wound the
    /// other way, with the normals negated, element by element linked to their front as
    /// twins. An outline is shared: a contour integral only changes sign with the winding.
    fn back_faces(&mut self, first_patch: usize) {
        let m = &mut self.mesh;
        for p in first_patch..m.patches.len() {
            let front = m.patches[p];
            let first = m.elements.len();
            for i in front.elements() {
                let e = m.elements[i];
                let first_face = m.faces.len();
                for f in e.faces() {
                    let face = m.faces[f];
                    let [a, b, c] = face.vertices;
                    m.faces.push(Face {
                        vertices: [a, c, b],
                        normal: -face.normal,
                        ..face
                    });
                }
                m.elements[i].twin = Some(m.elements.len() as u32);
                m.elements.push(Element {
                    first_face: first_face as u32,
                    patch: m.patches.len() as u32,
                    normal: -e.normal,
                    anchor_normal: -e.anchor_normal,
                    twin: Some(i as u32),
                    ..e
                });
            }
            m.patches.push(Patch {
                corners: front.corners.map(|[a, b, c]| [a, c, b]),
                first_element: first as u32,
                normal: -front.normal,
                anchor_normal: -front.anchor_normal,
                ..front
            });
        }
    }
}

/// Area, centroid, mean normal and anchor of a run of faces.
struct Summary {
    area: f64,
    centroid: DVec3,
    normal: DVec3,
    anchor: DVec3,
    anchor_normal: DVec3,
    flat: bool,
}

impl Summary {
    fn of(faces: &[Face], positions: &[DVec3]) -> Summary {
        if let [f] = faces {
            return Summary {
                area: f.area,
                centroid: f.centroid,
                normal: f.normal,
                anchor: f.centroid,
                anchor_normal: f.normal,
                flat: true,
            };
        }
        let area: f64 = faces.iter().map(|f| f.area).sum();
        let centroid = faces.iter().map(|f| f.centroid * f.area).sum::<DVec3>() / area;
        let mean: DVec3 = faces.iter().map(|f| f.normal * f.area).sum();
        // Within the clustering cone the mean cannot vanish; the first face's normal is the
        // fallback all the same.
        let normal = mean.try_normalize().unwrap_or(faces[0].normal);
        // The point of the cluster nearest its centroid (the centroid itself where a flat,
        // convex cluster holds it), on the face it lies on.
        let (anchor, anchor_normal) = faces
            .iter()
            .map(|f| {
                let corners = f.vertices.map(|w| positions[w as usize]);
                (closest_point(centroid, &corners), f.normal)
            })
            .min_by(|a, b| {
                a.0.distance_squared(centroid)
                    .total_cmp(&b.0.distance_squared(centroid))
            })
            .expect("a run of faces is not empty");
        Summary {
            area,
            centroid,
            normal,
            anchor,
            anchor_normal,
            flat: faces
                .iter()
                .all(|f| f.normal.dot(normal) >= 1.0 - super::model::FLAT),
        }
    }
}
