//! Real glTF files from the Khronos sample set (tests/data/khronos, attribution in its
//! LICENSES.md) import to the same world-space triangles as the gltf crate's own reader.

mod common;

use common::{close, load, reference_triangles};
use hemibake::geometry::{triangle_area, triangle_normal};

const FILES: &[&str] = &[
    "AnimatedTriangle.gltf",
    "Box.gltf",
    "BoxVertexColors.gltf",
    "Cameras.gltf",
    "MultipleScenes.gltf",
    "OrientationTest.gltf",
    "SimpleMeshes.gltf",
    "SimpleMorph.gltf",
    "SimpleSparseAccessor.gltf",
    "TextureCoordinateTest.gltf",
    "Triangle.gltf",
    "TriangleWithoutIndices.gltf",
];

fn read(name: &str) -> Vec<u8> {
    std::fs::read(format!("tests/data/khronos/{name}")).unwrap()
}

#[test]
fn every_sample_matches_the_reference_reader() {
    for name in FILES {
        let bytes = read(name);
        let scene = load(&bytes).unwrap_or_else(|e| panic!("{name}: {e}"));
        // The reference keeps degenerate triangles; compare with those we kept.
        let reference: Vec<_> = reference_triangles(&bytes)
            .into_iter()
            .filter(|t| triangle_normal(t).is_some())
            .collect();
        assert_eq!(
            scene.triangles.len(),
            reference.len(),
            "{name}: triangle count"
        );
        let area: f64 = reference.iter().map(triangle_area).sum();
        let rel = (scene.area() - area).abs() / area;
        // The reference reads transforms as f32, hemibake as f64: they differ by f32 rounding.
        assert!(rel <= 1e-6, "{name}: area differs by {rel:e} relative");
        // The same triangles, corner for corner, up to the f32 rounding of the reference's
        // transforms (traversal orders may differ, so match each to an unused equal one).
        let tol = 1e-5 * scene.bounds().diagonal();
        let mut used = vec![false; reference.len()];
        for t in &scene.triangles {
            let hit = (0..reference.len())
                .find(|&j| !used[j] && (0..3).all(|k| close(t.vertices[k], reference[j][k], tol)));
            let j = hit.unwrap_or_else(|| panic!("{name}: {:?} has no reference twin", t.vertices));
            used[j] = true;
        }
    }
}

#[test]
fn box_has_twelve_outward_triangles() {
    let scene = load(&read("Box.gltf")).unwrap();
    assert_eq!(scene.triangles.len(), 12);
    assert!((scene.area() - 6.0).abs() < 1e-9);
    let c = scene.bounds();
    let centre = (c.min + c.max) / 2.0;
    for t in &scene.triangles {
        let n = triangle_normal(&t.vertices).unwrap();
        assert!(
            n.dot(t.vertices[0] - centre) > 0.0,
            "Box.gltf faces outward"
        );
    }
}

#[test]
fn the_default_scene_is_the_one_imported() {
    // MultipleScenes.gltf names scenes[1] as its default; it holds a different node set.
    let scene = load(&read("MultipleScenes.gltf")).unwrap();
    let j: serde_json::Value = serde_json::from_slice(&read("MultipleScenes.gltf")).unwrap();
    assert_eq!(j["scene"], 1);
    let roots: Vec<usize> = j["scenes"][1]["nodes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| n.as_u64().unwrap() as usize)
        .collect();
    let imported: Vec<usize> = scene.nodes.iter().map(|n| n.index).collect();
    assert_eq!(imported, roots);
    assert!(scene
        .warnings
        .iter()
        .any(|w| w.contains("scenes[1] is imported")));
}

#[test]
fn instanced_meshes_become_separate_surfaces() {
    // SimpleMeshes.gltf places one mesh with two nodes, one translated.
    let scene = load(&read("SimpleMeshes.gltf")).unwrap();
    assert_eq!(scene.surfaces.len(), 2);
    assert_eq!(scene.surfaces[0].mesh, scene.surfaces[1].mesh);
    let a = scene.triangles[0].vertices[0];
    let b = scene.triangles[1].vertices[0];
    assert!(!close(a, b, 1e-6));
}
