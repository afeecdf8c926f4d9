//! `EXT_meshopt_compression`: files written by gltfpack 1.3 (npm `gltfpack`, the tool web
//! pipelines use) import to the triangles of the file they were made from. The fixtures are
//! gltfpack's outputs, made once and committed (see tests/data/khronos/LICENSES.md):
//! `tests/data/khronos/meshopt/NAME.glb` by `gltfpack -i NAME.gltf -o NAME.glb -cc`
//! (quantized positions, octahedral normals, quaternion rotations), `NAME.float.glb` with
//! `-cc -vpf -vnf -vtf` as well (float positions through the exponential filter), and
//! `tests/data/meshopt/cornell_box.noq.glb` by `-cc -noq -kn -km` from `hemibake::scenes`'
//! Cornell box (no quantization: the triangles are exact).

mod common;

use common::{load, twin_triangles};
use hemibake::scene::Scene;

const FILES: &[&str] = &[
    "AnimatedTriangle",
    "Box",
    "BoxVertexColors",
    "Cameras",
    "MultipleScenes",
    "OrientationTest",
    "SimpleMeshes",
    "SimpleMorph",
    "SimpleSparseAccessor",
    "TextureCoordinateTest",
    "Triangle",
    "TriangleWithoutIndices",
];

fn read(path: &str) -> Vec<u8> {
    std::fs::read(path).unwrap_or_else(|e| panic!("{path}: {e}"))
}

fn uses_meshopt(bytes: &[u8]) -> bool {
    let json = common::glb_chunks(bytes).0;
    let text = std::str::from_utf8(json).unwrap();
    text.contains("\"extensionsRequired\"") && text.contains("EXT_meshopt_compression")
}

#[test]
fn gltfpack_files_import_to_the_triangles_of_their_originals() {
    for name in FILES {
        let original = load(&read(&format!("tests/data/khronos/{name}.gltf"))).unwrap();
        for variant in ["", ".float"] {
            let path = format!("tests/data/khronos/meshopt/{name}{variant}.glb");
            let bytes = read(&path);
            assert!(uses_meshopt(&bytes), "{path} is not compressed");
            let packed = load(&bytes).unwrap_or_else(|e| panic!("{path}: {e}"));
            // gltfpack quantizes positions to 14 bits of each mesh's extent (floats keep
            // more): a corner moves by up to 2^-14 of its mesh's diagonal.
            let tol = original.bounds().diagonal() * 2f64.powi(-12);
            twin_triangles(&path, &original, &packed, tol);
        }
    }
}

#[test]
fn an_unquantized_gltfpack_file_is_exact() {
    let original = hemibake::scenes::cornell_box().to_glb();
    let bytes = read("tests/data/meshopt/cornell_box.noq.glb");
    assert!(uses_meshopt(&bytes));
    let (a, b) = (load(&original).unwrap(), load(&bytes).unwrap());
    // f32 in, f32 out: the same corners to the last bit (as f64 from f32).
    twin_triangles("cornell_box.noq.glb", &a, &b, 0.0);
    // The materials are kept (-km), with their names and factors.
    let materials = |s: &Scene| -> Vec<String> {
        let mut m: Vec<String> = s
            .materials
            .iter()
            .map(|m| format!("{:?} {:?}", m.name, m.reflectance))
            .collect();
        m.sort();
        m
    };
    assert_eq!(materials(&a), materials(&b));
}

#[test]
fn a_compressed_view_that_does_not_decode_is_refused_by_name() {
    let mut bytes = read("tests/data/meshopt/cornell_box.glb");
    // Corrupt the first compressed stream's header byte (0xa0 for attributes).
    let (json, bin) = common::glb_chunks(&bytes);
    let at = bytes.len() - bin.len();
    assert!(bin.contains(&0xa0), "{}", json.len());
    let first = at + bin.iter().position(|&b| b == 0xa0).unwrap();
    bytes[first] = 0x00;
    let e = load(&bytes).unwrap_err().to_string();
    assert!(e.contains("EXT_meshopt_compression"), "{e}");
    assert!(e.contains("does not decode"), "{e}");
}

#[test]
fn a_placeholder_larger_than_the_upload_may_hold_is_refused_before_it_is_allocated() {
    let bytes = read("tests/data/meshopt/cornell_box.glb");
    let limits = hemibake::scene::ImportLimits {
        max_bytes: bytes.len() + 100,
        ..Default::default()
    };
    let e = hemibake::scene::import(&bytes, &limits)
        .unwrap_err()
        .to_string();
    assert!(e.contains("decompressed byteLength"), "{e}");
}

#[test]
fn a_compressed_scene_bakes_to_the_light_of_its_original() {
    use hemibake::params::RawParams;
    let solve = |bytes: &[u8]| {
        let scene = load(bytes).unwrap();
        let params = RawParams::from_pairs([("quality", "draft")])
            .unwrap()
            .validate(scene.bounds().diagonal())
            .unwrap();
        let solved = hemibake::solver::solve(&scene, &params, &Default::default()).unwrap();
        // The exitant power per channel, which the order of the triangles cannot change
        // beyond the solve's tolerance.
        let mut power = [0.0; 3];
        for (e, l) in solved.mesh.elements.iter().zip(&solved.solution.radiosity) {
            for c in 0..3 {
                power[c] += e.area * l[c];
            }
        }
        power
    };
    let a = solve(&hemibake::scenes::cornell_box().to_glb());
    let b = solve(&read("tests/data/meshopt/cornell_box.noq.glb"));
    for c in 0..3 {
        assert!((a[c] - b[c]).abs() <= 1e-3 * a[c], "{a:?} vs {b:?}");
    }
}
