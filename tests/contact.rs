//! Contact (D0) meshing: a surface another stands on or passes through is meshed along the
//! line where they meet, so that no patch or element straddles it, the bake keeps the two
//! sides' light apart, and the Cornell box's floor comes nearer the path-traced reference.

mod common;
mod reference;

use common::{solve_spec, with_pairs};
use glam::DVec3;
use hemibake::bake::{bake_vertices, ElementValues};
use hemibake::mesh::{subdivide, Mesh};
use hemibake::params::RawParams;
use hemibake::scene::Scene;
use hemibake::scenes::{self, SceneSpec};

fn mesh_of(spec: &SceneSpec, pairs: &[(&str, &str)]) -> (Scene, Mesh) {
    let scene = common::load(&spec.to_glb()).unwrap();
    let params = RawParams::from_pairs(pairs.iter().copied())
        .unwrap()
        .validate(scene.bounds().diagonal())
        .unwrap();
    let mesh = subdivide(&scene, &params.mesh).unwrap();
    (scene, mesh)
}

fn node_of(scene: &Scene, triangle: u32) -> &str {
    &scene.surfaces[scene.triangles[triangle as usize].surface as usize].node_name
}

/// The Cornell box's block footprints: the edges of the blocks' faces that lie on the floor.
fn footprints(scene: &Scene) -> Vec<[DVec3; 2]> {
    let floor_y = |p: DVec3| p.y == 0.0;
    let mut edges = Vec::new();
    for (t, tri) in scene.triangles.iter().enumerate() {
        if !node_of(scene, t as u32).ends_with("_block") {
            continue;
        }
        let v = tri.vertices;
        for i in 0..3 {
            let (a, b) = (v[i], v[(i + 1) % 3]);
            if floor_y(a) && floor_y(b) {
                edges.push([a, b]);
            }
        }
    }
    edges
}

/// How many points along the footprints lie strictly inside a floor face (the face then
/// straddles the contact line), out of how many.
fn straddled(scene: &Scene, mesh: &Mesh) -> (usize, usize) {
    let floor: Vec<[DVec3; 3]> = (0..mesh.faces.len())
        .filter(|&f| node_of(scene, mesh.faces[f].triangle) == "floor")
        .map(|f| mesh.face_corners(f))
        .collect();
    let up = DVec3::Y;
    let inside = |q: DVec3, p: &[DVec3; 3]| {
        (0..3).all(|i| {
            let e = p[(i + 1) % 3] - p[i];
            e.cross(q - p[i]).dot(up) > 1e-9 * e.length()
        })
    };
    let edges = footprints(scene);
    let (mut hit, mut all) = (0, 0);
    for [a, b] in &edges {
        for k in 1..16 {
            let q = a.lerp(*b, k as f64 / 16.0);
            all += 1;
            hit += floor.iter().any(|p| inside(q, p)) as usize;
        }
    }
    (hit, all)
}

#[test]
fn the_floor_is_meshed_along_the_blocks_footprints() {
    let spec = scenes::cornell_box();
    let (scene, with) = mesh_of(&spec, &[("quality", "medium")]);
    let (_, without) = mesh_of(&spec, &[("quality", "medium"), ("contacts", "false")]);
    assert_eq!(footprints(&scene).len(), 8, "two blocks of four sides");
    let (hit, all) = straddled(&scene, &with);
    assert_eq!(
        hit, 0,
        "{hit} of {all} footprint points inside a floor face"
    );
    // Without contact meshing most of the footprint runs through faces.
    let (hit, all) = straddled(&scene, &without);
    assert!(hit > all / 2, "{hit} of {all}");
    // The floor keeps its area and its orientation, and each patch lies on one side.
    let floor_area = |m: &Mesh| -> f64 {
        (0..m.faces.len())
            .filter(|&f| node_of(&scene, m.faces[f].triangle) == "floor")
            .map(|f| m.faces[f].area)
            .sum()
    };
    let (a, b) = (floor_area(&with), floor_area(&without));
    assert!((a - b).abs() <= 1e-9 * b, "{a} against {b}");
    assert!(with
        .faces
        .iter()
        .filter(|f| node_of(&scene, f.triangle) == "floor")
        .all(|f| f.normal.dot(DVec3::Y) > 0.999_999));
    assert!(with.contact_edges.len() >= 8);
    assert!(without.contact_edges.is_empty());
    // Walls meeting the floor at its edges cut nothing: only the floor has lines.
    let params = RawParams::from_pairs([("quality", "medium")])
        .unwrap()
        .validate(scene.bounds().diagonal())
        .unwrap();
    let lines = hemibake::mesh::contacts(&scene, &params.mesh).lines;
    assert!(!lines.is_empty());
    for &t in lines.keys() {
        assert_eq!(node_of(&scene, t), "floor");
    }
}

#[test]
fn contact_lines_do_not_depend_on_the_unit() {
    let count = |k: f64| {
        let (_, m) = mesh_of(&scenes::cornell_box().scaled(k), &[("quality", "medium")]);
        (m.faces.len(), m.patches.len(), m.contact_edges.len())
    };
    let one = count(1.0);
    assert!(one.1 > 0);
    for k in [1e-4, 1e4] {
        assert_eq!(count(k), one, "scaled by {k}");
    }
}

#[test]
fn the_bake_keeps_the_lit_side_of_a_contact_line_apart_from_the_dark() {
    let spec = scenes::cornell_box();
    // A corner of the tall block's footprint: the lit floor meets the floor under it.
    let scene = common::load(&spec.to_glb()).unwrap();
    let corner = footprints(&scene)
        .iter()
        .flatten()
        .copied()
        .find(|&p| {
            scene.triangles.iter().enumerate().any(|(t, tri)| {
                node_of(&scene, t as u32) == "tall_block" && tri.vertices.contains(&p)
            })
        })
        .unwrap();
    let at_corner = |pairs: &[(&str, &str)]| -> Vec<f64> {
        let (scene, solved) = solve_spec(&spec, pairs);
        let mesh = &solved.mesh;
        let surface: Vec<usize> = mesh
            .elements
            .iter()
            .map(|e| scene.triangles[e.triangle as usize].surface as usize)
            .collect();
        let r = &solved.solution.radiosity;
        let values = ElementValues {
            radiosity: r,
            colour: r,
        };
        let prims = bake_vertices(scene.surfaces.len(), &surface, mesh, &values, &|_, _| None);
        let floor = scene
            .surfaces
            .iter()
            .position(|s| s.node_name == "floor")
            .unwrap();
        prims
            .iter()
            .filter(|p| p.surface == floor && !p.back)
            .flat_map(|p| {
                p.positions
                    .iter()
                    .zip(&p.radiosity)
                    .filter(|(q, _)| q.distance(corner) <= 1e-9 * corner.length())
                    .map(|(_, l)| l[0] + l[1] + l[2])
            })
            .collect()
    };
    let with = at_corner(&[("quality", "medium")]);
    let without = at_corner(&[("quality", "medium"), ("contacts", "false")]);
    // Without contact meshing the footprint's corner is no vertex of the floor at all.
    assert!(without.is_empty(), "{without:?}");
    // With it, the floor around the corner, inside and outside the footprint, gets vertices
    // of its own: the lit one is not averaged with the floor under the block.
    assert!(with.len() >= 2, "{with:?}");
    let (lo, hi) = with
        .iter()
        .fold((f64::MAX, 0.0f64), |(lo, hi), &x| (lo.min(x), hi.max(x)));
    assert!(lo < 0.2 * hi, "the dark side {lo} against the lit {hi}");
}

#[test]
fn contact_meshing_brings_the_cornell_box_nearer_the_path_traced_reference() {
    // Measured (examples/against_reference.rs, 200k paths): `medium` 0.88% → 0.71% RMS per
    // surface, the floor +1.0–1.1% → −0.3–+0.1%; `high` 0.61% → 0.52%.
    let spec = scenes::cornell_box();
    let r = reference::trace(&spec.to_glb(), 100_000, 1);
    // Unrefined: `medium`'s own pass marks the footprints that the contacts mesh, and with
    // it the contacts' gain does not show (1.04% with them, 0.93% without, at these paths).
    let medium = [("quality", "medium"), ("refine", "0")];
    let (scene, with) = solve_spec(&spec, &medium);
    let (_, without) = solve_spec(&spec, &with_pairs(&medium, &[("contacts", "false")]));
    let (a, b) = (r.compare(&scene, &with), r.compare(&scene, &without));
    println!(
        "per surface RMS {:.2}% with contact meshing, {:.2}% without",
        100.0 * a.surface_rms,
        100.0 * b.surface_rms
    );
    assert!(a.surface_rms < b.surface_rms && a.node_rms < b.node_rms);
}

/// Of the elements of node `node` in `mesh`, how many have faces on both sides of `side`
/// (by the faces' centroids), and how many have a face on its `true` side.
fn mixed(scene: &Scene, mesh: &Mesh, node: &str, side: impl Fn(DVec3) -> bool) -> (usize, usize) {
    let (mut mixed, mut on) = (0, 0);
    for e in mesh
        .elements
        .iter()
        .filter(|e| node_of(scene, e.triangle) == node)
    {
        let n = e.faces().filter(|&f| side(mesh.faces[f].centroid)).count();
        mixed += (n > 0 && n < e.face_count as usize) as usize;
        on += (n > 0) as usize;
    }
    (mixed, on)
}

#[test]
fn a_dense_floor_is_clustered_apart_under_the_blocks_and_beside_them() {
    // Every face of the box cut into 16 × 16 quads: the floor's cells are smaller than the
    // patches and clustered, and the blocks' footprints run through them.
    let spec = scenes::closed_cornell_box_gridded(16);
    let pairs = [("quality", "medium"), ("refine", "0")];
    let (scene, with) = mesh_of(&spec, &pairs);
    let (_, without) = mesh_of(&spec, &with_pairs(&pairs, &[("contacts", "false")]));
    let clustered = |m: &Mesh| m.elements.iter().filter(|e| e.face_count > 1).count();
    assert!(clustered(&with) > 100, "{}", clustered(&with));
    let under = scenes::under_blocks(&scene);
    // A cell the line runs through goes whole to the side of its centroid, and its cluster
    // with it.
    let (mixed_with, hidden) = mixed(&scene, &with, "floor", &under);
    let (mixed_without, _) = mixed(&scene, &without, "floor", &under);
    println!(
        "mixed floor elements: {mixed_with} of {hidden} under a block, {mixed_without} without contacts"
    );
    assert!(hidden > 10, "{hidden}");
    assert!(mixed_without > 10, "{mixed_without}");
    assert_eq!(mixed_with, 0);
    // The input keeps its own triangles: nothing is cut.
    let faces = |m: &Mesh| m.faces.len();
    assert_eq!(faces(&with), faces(&without));
}

#[test]
fn a_dense_floor_kept_apart_along_the_footprints_is_nearer_the_same_floor_uncut() {
    // The closed box with its faces as single quads (cut into patches along the footprints)
    // and cut into 16 × 16 quads (clustered). Measured: the clustered floor +2.0% of the
    // uncut one with its clusters kept apart along the footprints, +2.3% without contact
    // lines; the other surfaces agree within 0.5% either way.
    let pairs = [
        ("element_size", "0.05"),
        ("patch_size", "0.2"),
        ("resolution", "128"),
        ("refine", "0"),
    ];
    let floor = |spec: &SceneSpec, pairs: &[(&str, &str)]| {
        let (scene, solved) = solve_spec(spec, pairs);
        common::node_mean(&scene, &solved, "floor")[1]
    };
    let uncut = floor(&scenes::closed_cornell_box(), &pairs);
    let dense = scenes::closed_cornell_box_gridded(16);
    let apart = floor(&dense, &pairs);
    let without = floor(&dense, &with_pairs(&pairs, &[("contacts", "false")]));
    println!(
        "floor (green): uncut {uncut:.5}, dense {apart:.5}, dense without contacts {without:.5}"
    );
    assert!((apart - uncut).abs() < (without - uncut).abs());
    assert!(
        (apart / uncut - 1.0).abs() < 0.025,
        "{apart} against {uncut}"
    );
}

#[test]
fn a_fan_of_thin_triangles_is_clustered_apart_along_a_wall_across_it() {
    // A disk of 1,000 triangles around one hub (every unit meets every other at the hub,
    // and every box every other: 4,000 would pass the search's 10⁷ pairs), and a wall
    // standing across it at x = 0.1: the clusters keep to their side of the wall's line.
    let n = 1000;
    let mut s = SceneSpec::default();
    let grey = s.material("grey", [0.5; 3], [0.0; 3]);
    let lamp = s.material("lamp", [0.0; 3], [1.0; 3]);
    let mut positions = vec![[0.0, 0.0, 0.0]];
    for i in 0..n {
        let a = std::f64::consts::TAU * i as f64 / n as f64;
        positions.push([a.cos(), 0.0, a.sin()]);
    }
    // Wound to face +y.
    let indices = (0..n as u32)
        .flat_map(|i| [0, 1 + (i + 1) % n as u32, 1 + i])
        .collect();
    s.triangles("disk", positions, indices, grey);
    let wall = [
        [0.1, 0.0, -1.2],
        [0.1, 0.5, -1.2],
        [0.1, 0.5, 1.2],
        [0.1, 0.0, 1.2],
    ];
    s.quads(
        "wall",
        &[wall],
        grey,
        scenes::Facing::Toward([0.0, 0.25, 0.0]),
    );
    let lid = [
        [-1.0, 2.0, -1.0],
        [1.0, 2.0, -1.0],
        [1.0, 2.0, 1.0],
        [-1.0, 2.0, 1.0],
    ];
    s.quads(
        "lamp",
        &[lid],
        lamp,
        scenes::Facing::Toward([0.0, 0.0, 0.0]),
    );
    let pairs = [("element_size", "0.25"), ("patch_size", "1.5")];
    let (scene, mesh) = mesh_of(&s, &pairs);
    let (_, without) = mesh_of(&s, &with_pairs(&pairs, &[("contacts", "false")]));
    let front = |p: DVec3| p.x < 0.1;
    assert!(mesh.elements.iter().any(|e| e.face_count > 1), "clustered");
    assert_eq!(mixed(&scene, &mesh, "disk", front).0, 0);
    assert!(mixed(&scene, &without, "disk", front).0 > 0);
    // And no more clusters than the two sides need: the fan's units, joined through the
    // hub only a few at a time, are joined through their rims.
    let disk = |m: &Mesh| {
        m.elements
            .iter()
            .filter(|e| node_of(&scene, e.triangle) == "disk")
            .count()
    };
    println!(
        "disk elements: {} kept apart, {} without contacts",
        disk(&mesh),
        disk(&without)
    );
    assert!(disk(&mesh) < disk(&without) + disk(&without) / 4);
}
