//! `KHR_draco_mesh_compression`: files written by glTF-Transform 4.5.1 (npm
//! `@gltf-transform/cli`, `gltf-transform draco IN OUT [--method edgebreaker|sequential]`)
//! import to exactly the triangles that Google's own Draco decoder gives for them (the same
//! files decoded by `gltf-transform copy`, which uses it: `NAME.decoded.glb`), and to their
//! originals' triangles within Draco's quantization. The fixtures in tests/data/draco were
//! made from `hemibake::scenes`' Cornell box and its hall at density 1.

mod common;

use common::{close, load, twin_triangles};
use hemibake::scene::Scene;

fn read(name: &str) -> Vec<u8> {
    let path = format!("tests/data/draco/{name}");
    std::fs::read(&path).unwrap_or_else(|e| panic!("{path}: {e}"))
}

/// The same triangles in the same order, corner for corner, within `tol`.
fn same_triangles(name: &str, a: &Scene, b: &Scene, tol: f64) {
    assert_eq!(
        a.triangles.len(),
        b.triangles.len(),
        "{name}: triangle count"
    );
    for (s, t) in a.triangles.iter().zip(&b.triangles) {
        assert!(
            (0..3).all(|k| close(s.vertices[k], t.vertices[k], tol)),
            "{name}: {:?} against {:?}",
            s.vertices,
            t.vertices
        );
    }
}

/// A fixture's name and the scene it was packed from.
type Fixture = (&'static str, fn() -> Vec<u8>);

const FILES: &[Fixture] = &[
    ("cornell_box", || hemibake::scenes::cornell_box().to_glb()),
    ("hall.edgebreaker", || hemibake::scenes::hall(1).to_glb()),
    ("hall.sequential", || hemibake::scenes::hall(1).to_glb()),
];

#[test]
fn draco_files_decode_as_the_reference_decoder_decodes_them() {
    for (name, original) in FILES {
        let packed = read(&format!("{name}.glb"));
        let json = std::str::from_utf8(common::glb_chunks(&packed).0).unwrap();
        assert!(json.contains("KHR_draco_mesh_compression"), "{name}");
        let ours = load(&packed).unwrap_or_else(|e| panic!("{name}: {e}"));
        let reference = load(&read(&format!("{name}.decoded.glb"))).unwrap();
        same_triangles(name, &ours, &reference, 0.0);
        // And the geometry it was made from, within 14-bit quantization of each mesh.
        let original = load(&original()).unwrap();
        let tol = original.bounds().diagonal() * 2f64.powi(-12);
        twin_triangles(name, &original, &ours, tol);
    }
}

#[test]
fn a_draco_stream_that_does_not_decode_is_refused_by_name() {
    let mut bytes = read("cornell_box.glb");
    // The first Draco bitstream starts with the magic "DRACO"; break it.
    let at = bytes.windows(5).position(|w| w == b"DRACO").unwrap();
    bytes[at] = b'X';
    let e = load(&bytes).unwrap_err().to_string();
    assert!(
        e.contains("primitives[0].extensions.KHR_draco_mesh_compression"),
        "{e}"
    );
    assert!(e.contains("does not decode"), "{e}");
}

#[test]
fn decoded_geometry_beyond_the_upload_limit_is_refused_before_decoding() {
    let bytes = read("hall.edgebreaker.glb");
    let limits = hemibake::scene::ImportLimits {
        max_bytes: bytes.len() + 1000,
        ..Default::default()
    };
    let e = hemibake::scene::import(&bytes, &limits)
        .unwrap_err()
        .to_string();
    assert!(e.contains("more than the upload may hold"), "{e}");
}

/// A textured Draco asset (Khronos' TextureCoordinateTest, made dielectric, packed by
/// glTF-Transform): its texture coordinates are decoded with its positions, so each
/// triangle's textured look is the one Google's decoder gives (its `gltf-transform copy`,
/// triangle for triangle), and each node's mean look that of the uncompressed original
/// within the 12-bit quantization of the coordinates.
#[test]
fn texture_coordinates_decode_with_the_geometry() {
    let path = "tests/data/khronos/draco/TextureCoordinateTest.dielectric";
    let packed = load(&std::fs::read(format!("{path}.glb")).unwrap()).unwrap();
    let decoded = load(&std::fs::read(format!("{path}.decoded.glb")).unwrap()).unwrap();
    assert!(
        packed.warnings.iter().all(|w| !w.contains("TEXCOORD")),
        "{:?}",
        packed.warnings
    );
    same_triangles("TextureCoordinateTest", &packed, &decoded, 0.0);
    let look = |s: &Scene, t: usize| s.look(t, &s.triangles[t].vertices).0;
    for t in 0..packed.triangles.len() {
        let (a, b) = (look(&packed, t), look(&decoded, t));
        for c in 0..3 {
            assert!((a[c] - b[c]).abs() < 1e-9, "triangle {t}: {a:?} vs {b:?}");
        }
    }
    let original = {
        let bytes = std::fs::read("tests/data/khronos/TextureCoordinateTest.gltf").unwrap();
        let mut doc: serde_json::Value = serde_json::from_slice(&bytes).unwrap();
        for m in doc["materials"].as_array_mut().unwrap() {
            m["pbrMetallicRoughness"]["metallicFactor"] = serde_json::json!(0.0);
        }
        load(&serde_json::to_vec(&doc).unwrap()).unwrap()
    };
    let node_look = |s: &Scene, name: &str| {
        let (mut sum, mut area) = ([0.0; 3], 0.0);
        for (t, tri) in s.triangles.iter().enumerate() {
            if s.surfaces[tri.surface as usize].node_name == name {
                let a = hemibake::geometry::triangle_area(&tri.vertices);
                let l = look(s, t);
                for c in 0..3 {
                    sum[c] += a * l[c];
                }
                area += a;
            }
        }
        sum.map(|x| x / area)
    };
    let mut textured = 0;
    for node in [
        "TopLeftNode",
        "TopRightNode",
        "BottomLeftNode",
        "BottomRightNode",
    ] {
        let (a, b) = (node_look(&packed, node), node_look(&original, node));
        for c in 0..3 {
            assert!(
                (a[c] - b[c]).abs() <= 0.005 * b[c].max(0.01),
                "{node}: {a:?} vs the original's {b:?}"
            );
        }
        textured += usize::from(b.iter().any(|&x| x > 0.0));
    }
    assert_eq!(textured, 4);
}
