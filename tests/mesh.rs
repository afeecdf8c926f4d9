//! Meshing: area is conserved exactly, patches contain their elements, sizes are honoured,
//! and no cracks (T-junctions) appear between neighbouring triangles.

mod common;

use std::collections::HashMap;

use glam::DVec3;
use hemibake::geometry::{longest_edge, triangle_area};
use hemibake::mesh::{subdivide, subdivide_refined, Mesh, MeshError, MeshParams, Refinement};
use hemibake::scene::{Material, Scene, Surface, Triangle};
use hemibake::scenes;
use proptest::prelude::*;

/// Bisection only adds midpoints, so areas agree up to a few ulps per level.
const AREA_REL: f64 = 1e-12;
const SLACK: f64 = 1.0 + 1e-9;

fn cornell() -> Scene {
    common::load(&scenes::cornell_box().to_glb()).unwrap()
}

fn params(element_size: f64, patch_size: f64) -> MeshParams {
    MeshParams::resolve(Some(element_size), Some(patch_size), 1.0).unwrap()
}

/// A scene of raw triangles on one surface (the importer's output, without a file).
fn soup(tris: &[[DVec3; 3]]) -> Scene {
    Scene {
        triangles: tris
            .iter()
            .enumerate()
            .map(|(i, &vertices)| Triangle {
                vertices,
                surface: 0,
                index: i as u32,
            })
            .collect(),
        surfaces: vec![Surface {
            node: 0,
            node_name: "soup".into(),
            mesh: 0,
            primitive: 0,
            material: 0,
            mirrored: false,
        }],
        materials: vec![Material::gltf_default()],
        ..Default::default()
    }
}

/// How many faces use each undirected edge (by welded vertex index).
fn edge_uses(mesh: &Mesh) -> HashMap<(u32, u32), usize> {
    let mut uses = HashMap::new();
    for f in &mesh.faces {
        for k in 0..3 {
            let (a, b) = (f.vertices[k], f.vertices[(k + 1) % 3]);
            *uses.entry((a.min(b), a.max(b))).or_insert(0) += 1;
        }
    }
    uses
}

fn assert_closed(mesh: &Mesh, what: &str) {
    let open: Vec<_> = edge_uses(mesh)
        .into_iter()
        .filter(|&(_, n)| n != 2)
        .collect();
    assert!(
        open.is_empty(),
        "{what}: {} edges not shared by exactly two faces",
        open.len()
    );
}

#[test]
fn area_is_conserved_at_every_level() {
    let scene = cornell();
    for (es, ps) in [
        (0.1, 0.4),
        (0.03, 0.12),
        (0.011, 0.0),
        (0.0, 0.0),
        (0.05, 0.05),
    ] {
        let mesh = subdivide(&scene, &params(es, ps)).unwrap();
        let total = scene.area();
        assert!((mesh.area() - total).abs() <= AREA_REL * total, "es {es}");
        let mut per_triangle = vec![0.0; scene.triangles.len()];
        for f in &mesh.faces {
            per_triangle[f.triangle as usize] += f.area;
        }
        for e in &mesh.elements {
            let sum: f64 = e.faces().map(|f| mesh.faces[f].area).sum();
            assert!(
                (sum - e.area).abs() <= AREA_REL * e.area,
                "es {es}: element area"
            );
        }
        for p in &mesh.patches {
            let sum: f64 = p.elements().map(|i| mesh.elements[i].area).sum();
            assert!(
                (sum - p.area).abs() <= AREA_REL * p.area,
                "es {es}: patch area"
            );
        }
        for (t, a) in scene.triangles.iter().zip(per_triangle) {
            let want = triangle_area(&t.vertices);
            assert!(
                (a - want).abs() <= AREA_REL * want,
                "es {es}: triangle area"
            );
        }
    }
}

#[test]
fn patches_own_contiguous_elements_of_their_triangle() {
    let scene = cornell();
    let mesh = subdivide(&scene, &params(0.04, 0.15)).unwrap();
    let mut next = 0;
    for (pi, p) in mesh.patches.iter().enumerate() {
        assert_eq!(p.first_element as usize, next);
        assert!(p.element_count >= 1);
        next += p.element_count as usize;
        for i in p.elements() {
            let e = &mesh.elements[i];
            assert_eq!(e.patch as usize, pi);
            let Some([a, b, c]) = p.corners else {
                // A cluster: its elements' faces are of the patch's surface.
                let surface = |t: u32| scene.triangles[t as usize].surface;
                assert!(e
                    .faces()
                    .all(|f| surface(mesh.faces[f].triangle) == surface(p.triangle)));
                continue;
            };
            assert_eq!(e.triangle, p.triangle);
            // The element's centroid lies inside the patch (barycentric coordinates ≥ 0).
            let n = (b - a).cross(c - a);
            let lam = [(b, c), (c, a), (a, b)]
                .map(|(u, v)| (v - u).cross(e.centroid - u).dot(n) / n.length_squared());
            assert!(lam.iter().all(|&l| l > -1e-12), "{lam:?}");
            assert!((lam.iter().sum::<f64>() - 1.0).abs() < 1e-9);
        }
    }
    assert_eq!(next, mesh.elements.len());
}

#[test]
fn sizes_bound_the_longest_edges() {
    let scene = cornell();
    let (es, ps) = (0.03, 0.1);
    // Bisection alone: contact meshing cuts the floor's patches along the blocks' footprints
    // into pieces as small as a footprint's corner makes them (tests/contact.rs).
    let mesh = subdivide(
        &scene,
        &MeshParams {
            contacts: false,
            ..params(es, ps)
        },
    )
    .unwrap();
    // The Cornell box's triangles are all larger than the patches: nothing is clustered.
    assert_eq!(mesh.faces.len(), mesh.elements.len());
    for f in 0..mesh.faces.len() {
        assert!(longest_edge(&mesh.face_corners(f)) <= es * SLACK);
    }
    for p in &mesh.patches {
        assert!(longest_edge(&p.corners.unwrap()) <= ps * SLACK);
    }
    // Bisection halves: no element is needlessly small (its longest edge > size / 2).
    let smallest = (0..mesh.faces.len())
        .map(|f| longest_edge(&mesh.face_corners(f)))
        .fold(f64::INFINITY, f64::min);
    assert!(smallest > es / 2.0 / 2f64.sqrt(), "{smallest}");
}

#[test]
fn zero_sizes_mean_no_subdivision() {
    let scene = cornell();
    let mesh = subdivide(&scene, &params(0.0, 0.3)).unwrap();
    assert_eq!(mesh.elements.len(), scene.triangles.len());
    assert_eq!(mesh.patches.len(), scene.triangles.len());
    let mesh = subdivide(&scene, &params(0.05, 0.0)).unwrap();
    assert_eq!(mesh.patches.len(), mesh.elements.len());
    assert!(mesh.patches.iter().all(|p| p.element_count == 1));
}

#[test]
fn too_many_elements_is_an_error_not_an_allocation() {
    let scene = cornell();
    let mut p = params(0.001, 0.0);
    p.max_elements = 1000;
    match subdivide(&scene, &p).unwrap_err() {
        MeshError::TooMany {
            name: "element_size",
            value,
            limit: 1000,
            estimated,
            ..
        } => {
            assert_eq!(value, 0.001);
            // The box's 1.92 m² at leaves of about 0.001² / 3 m² is some 5e6.
            assert!((1e6..2e7).contains(&estimated), "{estimated}");
        }
        e => panic!("{e:?}"),
    }
}

/// Regression (issue 13): `patch_size=5e-324` bisected until the process was killed.
#[test]
fn sizes_far_below_the_scene_are_refused_at_once() {
    let scene = cornell();
    for (es, ps) in [(1e-300, 0.0), (5e-324, 0.0), (5e-324, 5e-324)] {
        let e = subdivide(&scene, &params(es, ps)).unwrap_err();
        assert!(matches!(e, MeshError::TooMany { .. }), "{e:?}");
    }
}

#[test]
fn the_closed_cube_stays_closed_across_nodes() {
    // Six nodes, each face two triangles: shared edges lie in different glTF nodes.
    let scene = common::load(&scenes::closed_cube(0.5, 1.0).to_glb()).unwrap();
    for (es, ps) in [(0.3, 0.6), (0.07, 0.25), (0.13, 0.0)] {
        let mesh = subdivide(&scene, &params(es, ps)).unwrap();
        assert_closed(&mesh, &format!("cube at {es}"));
    }
}

/// An octahedron around the origin with each vertex pushed along its axis by `stretch`.
fn octahedron(stretch: [f64; 6]) -> Vec<[DVec3; 3]> {
    let v = [
        DVec3::X * stretch[0],
        -DVec3::X * stretch[1],
        DVec3::Y * stretch[2],
        -DVec3::Y * stretch[3],
        DVec3::Z * stretch[4],
        -DVec3::Z * stretch[5],
    ];
    let mut tris = Vec::new();
    for &x in &[0, 1] {
        for &y in &[2, 3] {
            for &z in &[4, 5] {
                let mut t = [v[x], v[y], v[z]];
                // Wind outward.
                if (t[1] - t[0]).cross(t[2] - t[0]).dot(t[0] + t[1] + t[2]) < 0.0 {
                    t.swap(1, 2);
                }
                tris.push(t);
            }
        }
    }
    tris
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, rng_seed: proptest::test_runner::RngSeed::Fixed(2), ..ProptestConfig::default() })]

    /// Irregular closed meshes, where neighbouring triangles disagree about which of their
    /// edges is longest, stay closed at any sizes.
    #[test]
    fn irregular_closed_meshes_get_no_cracks(
        stretch in proptest::array::uniform6(0.3f64..3.0),
        es in 0.05f64..0.8,
        patch_factor in prop_oneof![Just(0.0), 1.0f64..5.0],
    ) {
        let scene = soup(&octahedron(stretch));
        let mesh = subdivide(&scene, &params(es, es * patch_factor)).unwrap();
        assert_closed(&mesh, "octahedron");
        let total = scene.area();
        prop_assert!((mesh.area() - total).abs() <= AREA_REL * total);
    }
}

#[test]
fn double_sided_surfaces_get_a_back_face_twin_for_every_element() {
    let scene = common::load(&scenes::blocked_parallel_squares(1.0, 0.5).to_glb()).unwrap();
    let mesh = subdivide(&scene, &params(0.1, 0.3)).unwrap();
    let blocker = |t: u32| {
        scene.surfaces[scene.triangles[t as usize].surface as usize].node_name == "blocker"
    };
    let (mut fronts, mut backs) = (0, 0);
    for (i, e) in mesh.elements.iter().enumerate() {
        match (blocker(e.triangle), e.twin) {
            (false, None) => {}
            (true, Some(t)) => {
                let twin = &mesh.elements[t as usize];
                assert_eq!(twin.twin, Some(i as u32));
                assert_eq!(twin.normal, -e.normal);
                assert_eq!(twin.area, e.area);
                let corners = |e: &hemibake::mesh::Element| {
                    let mut v: Vec<u32> = e.faces().flat_map(|f| mesh.faces[f].vertices).collect();
                    v.sort();
                    v
                };
                assert_eq!(corners(e), corners(twin), "same corners");
                if e.normal.z < 0.0 {
                    fronts += 1
                } else {
                    backs += 1
                }
                // The twin's patch is a back patch holding it.
                assert!(mesh.patches[twin.patch as usize]
                    .elements()
                    .contains(&(t as usize)));
            }
            other => panic!("element {i}: {other:?}"),
        }
    }
    assert!(fronts > 0 && fronts == backs);
    let one_sided_area = scene.area();
    assert!(
        (mesh.area() - one_sided_area - 0.25).abs() < 1e-12,
        "the blocker's back adds its area"
    );
}

#[test]
fn a_small_node_is_meshed_at_its_own_diagonal_over_object_elements() {
    let scene = common::load(&scenes::hall(1).to_glb()).unwrap();
    let element = scene.bounds().diagonal() / 20.0;
    let at = |k: f64| MeshParams {
        object_elements: k,
        ..MeshParams::resolve(Some(element), None, 1.0).unwrap()
    };
    let node_of = |mesh: &Mesh, f: usize| {
        let t = &scene.triangles[mesh.faces[f].triangle as usize];
        scene.surfaces[t.surface as usize].node_name.clone()
    };
    // Each node's bounding-box diagonal.
    let mut diagonals: HashMap<String, (DVec3, DVec3)> = HashMap::new();
    for t in &scene.triangles {
        let name = scene.surfaces[t.surface as usize].node_name.clone();
        let b = diagonals
            .entry(name)
            .or_insert((DVec3::INFINITY, DVec3::NEG_INFINITY));
        for v in t.vertices {
            (b.0, b.1) = (b.0.min(v), b.1.max(v));
        }
    }
    let coarse = subdivide(&scene, &at(0.0)).unwrap();
    let fine = subdivide(&scene, &at(6.0)).unwrap();
    let counted = hemibake::mesh::count(&scene, &at(6.0)).unwrap();
    assert!(counted.elements >= fine.elements.len() as u64);
    assert!(fine.elements.len() > coarse.elements.len());
    let mut crates = 0;
    for f in 0..fine.faces.len() {
        let name = node_of(&fine, f);
        let (lo, hi) = diagonals[&name];
        let wanted = (lo.distance(hi) / 6.0).max(element / hemibake::mesh::MAX_REFINEMENT);
        let edge = longest_edge(&fine.face_corners(f));
        // Every face is within its node's size (or the scene's, whichever is smaller).
        assert!(
            edge <= wanted.min(element) * SLACK,
            "{name}: {edge} > {wanted}"
        );
        if name.starts_with("crate_") {
            crates += 1;
        }
    }
    // A crate (0.6–1.2 m in a 36 m-diagonal hall) had one element per side; now each side
    // has several.
    let coarse_crates = (0..coarse.faces.len())
        .filter(|&f| node_of(&coarse, f).starts_with("crate_"))
        .count();
    assert!(crates >= 4 * coarse_crates, "{crates} vs {coarse_crates}");
    // Nodes as large as the scene's element size × 6 keep their mesh.
    let walls = |m: &Mesh| {
        (0..m.faces.len())
            .filter(|&f| node_of(m, f) == "walls")
            .count()
    };
    assert_eq!(walls(&fine), walls(&coarse));
}

/// The faces of `mesh`, each as the bits of its three corner positions (a face's identity
/// across two meshings).
fn corner_bits(mesh: &Mesh, f: usize) -> [[u64; 3]; 3] {
    mesh.face_corners(f)
        .map(|p| p.to_array().map(|x| (x + 0.0).to_bits()))
}

#[test]
fn a_refinement_halves_what_it_marks_and_leaves_no_t_vertex() {
    let scene = cornell();
    let p = params(0.2, 0.8);
    let mesh = subdivide(&scene, &p).unwrap();
    assert!(mesh.faces.iter().all(|f| f.leaf.depth == 0));
    // Mark every third element's leaves: neighbours of marked and unmarked leaves abound.
    let mut marks = Refinement::default();
    let mut marked_area = 0.0;
    for (i, e) in mesh.elements.iter().enumerate() {
        if i % 3 == 0 {
            for f in e.faces() {
                if marks.mark(mesh.faces[f].leaf) {
                    marked_area += mesh.faces[f].area;
                }
            }
        }
    }
    let refined = subdivide_refined(&scene, &p, &marks, p.max_elements).unwrap();
    assert!(refined.elements.len() > mesh.elements.len() + marks.len());
    assert_eq!(refined.patches.len(), mesh.patches.len(), "patches stay");
    // Area is conserved per input triangle, and the marked leaves' area is now in depth-1
    // faces no larger than half the element size.
    let area_of = |m: &Mesh, t: u32| -> f64 {
        m.faces
            .iter()
            .filter(|f| f.triangle == t)
            .map(|f| f.area)
            .sum()
    };
    for t in 0..scene.triangles.len() as u32 {
        let (a, b) = (area_of(&mesh, t), area_of(&refined, t));
        assert!((a - b).abs() <= AREA_REL * a, "triangle {t}: {a} vs {b}");
    }
    let deep: f64 = refined
        .faces
        .iter()
        .filter(|f| f.leaf.depth == 1)
        .map(|f| f.area)
        .sum();
    assert!((deep - marked_area).abs() <= 1e-9 * marked_area);
    for (f, face) in refined.faces.iter().enumerate() {
        if face.leaf.depth == 1 {
            assert!(longest_edge(&refined.face_corners(f)) <= 0.1 * SLACK);
        }
    }
    // No T-vertex: bisection's hanging vertices sit at edge midpoints, and no edge of the
    // refined mesh has a vertex there; within each input triangle every inner edge is
    // shared by exactly two faces.
    let vertices: std::collections::HashSet<[u64; 3]> = refined
        .positions
        .iter()
        .map(|p| p.to_array().map(|x| (x + 0.0).to_bits()))
        .collect();
    for f in 0..refined.faces.len() {
        let c = refined.face_corners(f);
        for k in 0..3 {
            let m = (c[k] + c[(k + 1) % 3]) * 0.5;
            assert!(
                !vertices.contains(&m.to_array().map(|x| (x + 0.0).to_bits())),
                "face {f} has a vertex in the middle of an edge"
            );
        }
    }
    // The unmarked leaves away from any marked one are the same faces as before.
    let before: std::collections::HashSet<[[u64; 3]; 3]> = (0..mesh.faces.len())
        .map(|f| corner_bits(&mesh, f))
        .collect();
    let kept = (0..refined.faces.len())
        .filter(|&f| before.contains(&corner_bits(&refined, f)))
        .count();
    assert!(kept > 0 && kept < mesh.faces.len());
    // The same marks mesh the same way; marks on the refined leaves go a level deeper.
    assert_eq!(
        subdivide_refined(&scene, &p, &marks, p.max_elements)
            .unwrap()
            .faces,
        refined.faces
    );
    let mut deeper = marks.clone();
    for f in refined
        .faces
        .iter()
        .filter(|f| f.leaf.depth == 1)
        .step_by(5)
    {
        deeper.mark(f.leaf);
    }
    let twice = subdivide_refined(&scene, &p, &deeper, p.max_elements).unwrap();
    assert!(twice.faces.iter().any(|f| f.leaf.depth == 2));
    assert!(twice.elements.len() > refined.elements.len());
}

#[test]
fn a_refinement_of_clustered_triangles_regroups_them_finer() {
    // The closed cube cut fine (each face 8 × 8 quads) is clustered at these sizes.
    let spec = scenes::closed_cube(0.5, 1.0).gridded(|_, _| (8, 8));
    let scene = common::load(&spec.to_glb()).unwrap();
    // Triangles of 0.18 on their longest edge: grouped at 0.3, cut at the refined 0.15.
    let p = params(0.3, 1.0);
    let mesh = subdivide(&scene, &p).unwrap();
    assert!(mesh.elements.iter().any(|e| e.face_count > 1), "clustered");
    let mut marks = Refinement::default();
    for e in mesh.elements.iter().step_by(2) {
        for f in e.faces() {
            marks.mark(mesh.faces[f].leaf);
        }
    }
    let refined = subdivide_refined(&scene, &p, &marks, p.max_elements).unwrap();
    assert!(refined.elements.len() > mesh.elements.len());
    assert!(
        refined.faces.len() > mesh.faces.len(),
        "the marked units were cut"
    );
    assert_closed(&refined, "refined clusters");
    // Elements hold faces of one depth only.
    for e in &refined.elements {
        let depth = refined.faces[e.first_face as usize].leaf.depth;
        assert!(refined.faces[e.faces()]
            .iter()
            .all(|f| f.leaf.depth == depth));
    }
}
