//! Clustering (issue 16): a densely tessellated input gets about as many patches and elements
//! as a coarse one of the same shapes, the same light, and comes back baked on its own
//! triangles.

mod common;

use common::{node_mean, solve_spec};
use hemibake::mesh::subdivide;
use hemibake::params::RawParams;
use hemibake::scenes;

/// The perpendicular squares of C-14 with each square cut into `n × n` cells.
fn squares(n: usize) -> scenes::SceneSpec {
    scenes::perpendicular_squares().gridded(move |_, _| (n, n))
}

const SIZES: [(&str, &str); 2] = [("element_size", "0.1"), ("patch_size", "0.4")];

#[test]
fn a_dense_input_gets_about_as_many_elements_as_a_coarse_one() {
    let mesh = |n: usize| {
        let scene = common::load(&squares(n).to_glb()).unwrap();
        let params = RawParams::from_pairs(SIZES).unwrap().validate(1.0).unwrap();
        (
            scene.triangles.len(),
            subdivide(&scene, &params.mesh).unwrap(),
        )
    };
    let (_, coarse) = mesh(1);
    for n in [16, 64] {
        let (triangles, dense) = mesh(n);
        // Every input triangle is smaller than an element: the faces are the input's own.
        assert_eq!(dense.faces.len(), triangles, "n = {n}");
        let ratio = dense.elements.len() as f64 / coarse.elements.len() as f64;
        assert!(
            (0.5..=2.0).contains(&ratio),
            "n = {n}: {} elements vs {} coarse",
            dense.elements.len(),
            coarse.elements.len()
        );
        assert!(dense.patches.len() * 8 < dense.elements.len(), "n = {n}");
        // Each element is one connected piece of one square, no wider than the size.
        for e in &dense.elements {
            let faces = &dense.faces[e.faces()];
            for f in faces {
                for w in f.vertices {
                    let p = dense.positions[w as usize];
                    assert!(p.distance(faces[0].centroid) <= 0.05 + 1e-12);
                }
                assert!(f.normal.dot(e.normal) > 0.999);
            }
        }
        let area: f64 = dense.elements.iter().map(|e| e.area).sum();
        assert!((area - 2.0).abs() < 1e-12, "{area}");
    }
}

#[test]
fn clustered_and_cut_meshes_give_the_same_light() {
    let p = [
        SIZES[0],
        SIZES[1],
        ("resolution", "128"),
        ("tolerance", "1e-4"),
    ];
    let (coarse_scene, coarse) = solve_spec(&squares(1), &p);
    let (dense_scene, dense) = solve_spec(&squares(48), &p);
    assert!(dense.mesh.faces.len() > 20 * coarse.mesh.faces.len() / 4);
    for node in ["receiver", "source"] {
        let (a, b) = (
            node_mean(&coarse_scene, &coarse, node)[0],
            node_mean(&dense_scene, &dense, node)[0],
        );
        assert!(
            (a - b).abs() <= 0.01 * a,
            "{node}: coarse {a}, 48 × 48 cells {b}"
        );
    }
}

#[test]
fn a_dense_bake_comes_back_on_its_own_triangles() {
    let spec = squares(24);
    let scene = common::load(&spec.to_glb()).unwrap();
    let params = RawParams::from_pairs([SIZES[0], SIZES[1], ("resolution", "64")])
        .unwrap()
        .validate(scene.bounds().diagonal())
        .unwrap();
    let solved = hemibake::solver::solve(&scene, &params, &Default::default()).unwrap();
    let glb = hemibake::bake::bake_glb(&scene, &params, &solved);
    let doc = gltf::Gltf::from_slice(&glb).unwrap();
    let blob = doc.blob.clone().expect("a GLB has its buffer");
    let (mut triangles, mut vertices) = (0, 0);
    for mesh in doc.meshes() {
        for prim in mesh.primitives() {
            let reader = prim.reader(|_| Some(blob.as_slice()));
            triangles += reader.read_indices().unwrap().into_u32().count() / 3;
            vertices += reader.read_positions().unwrap().count();
        }
    }
    assert_eq!(triangles, scene.triangles.len());
    // The input's own vertices (four per grid cell, as `gridded` writes them): nothing
    // re-tessellated, nothing welded.
    assert_eq!(vertices, 2 * 24 * 24 * 4);
}
