//! The `hemibake` binary: `inspect` output and exit codes (API.md: 0 success, 2 bad
//! arguments, 3 invalid scene, 1 anything else).

use std::path::PathBuf;
use std::process::{Command, Output};

use hemibake::scenes;

fn hemibake(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_hemibake"))
        .args(args)
        .output()
        .unwrap()
}

/// A scratch folder unique to this test binary and test name.
fn scratch(test: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("hemibake-cli-{}-{test}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn stdout_json(o: &Output) -> serde_json::Value {
    assert!(
        o.status.success(),
        "stderr: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    serde_json::from_slice(&o.stdout).unwrap()
}

#[test]
fn inspect_reports_the_cornell_box() {
    let path = scratch("cornell").join("cornell_box.glb");
    std::fs::write(&path, scenes::cornell_box().to_glb()).unwrap();
    let p = path.to_str().unwrap();
    let j = stdout_json(&hemibake(&[
        "inspect",
        p,
        "--json",
        "--element-size",
        "0.05",
    ]));
    let s = &j["scene"];
    // 5 walls of 2 triangles + 8 ceiling rectangles + the light + 2 blocks of 5 quads.
    assert_eq!(s["triangles"], 2 * (5 + 8 + 1 + 10) - 2);
    assert_eq!(s["surfaces"], 8);
    assert_eq!(s["emitters"], 1);
    assert_eq!(s["dropped"]["total"], 0);
    let light_area = 0.13 * 0.105;
    assert!((s["emitter_area"].as_f64().unwrap() - light_area).abs() < 1e-6);
    assert_eq!(j["mesh"]["element_size"], 0.05);
    assert_eq!(j["mesh"]["patch_size"], 0.2);
    assert!(j["elements"].as_u64().unwrap() > j["patches"].as_u64().unwrap());
    let text = hemibake(&["inspect", p]);
    assert!(text.status.success());
    let text = String::from_utf8(text.stdout).unwrap();
    assert!(text.contains("46 triangles in 8 surfaces"), "{text}");
}

#[test]
fn inspect_reads_a_gltf_with_data_uris() {
    let j = stdout_json(&hemibake(&[
        "inspect",
        "tests/data/khronos/Box.gltf",
        "--json",
    ]));
    assert_eq!(j["scene"]["triangles"], 12);
    // Box.gltf sets a red base colour and leaves metallicFactor at its default of 1: a red
    // metal, which reflects no diffuse light, and the report says so.
    assert_eq!(
        j["scene"]["materials"][0]["reflectance"],
        serde_json::json!([0.0, 0.0, 0.0])
    );
    let warnings = j["scene"]["warnings"].as_array().unwrap();
    assert!(warnings
        .iter()
        .any(|w| w.as_str().unwrap().contains("fully metallic")));
}

#[test]
fn an_invalid_scene_exits_3_naming_the_element() {
    let mut b = hemibake::gltf_writer::GltfBuilder::new("test");
    let pos = b.add_vec3(&[[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]);
    let idx = b.add_indices(&[0, 1, 9]);
    let mesh = b.push(
        "meshes",
        serde_json::json!({"primitives": [{"attributes": {"POSITION": pos}, "indices": idx}]}),
    );
    let n = b.push("nodes", serde_json::json!({"mesh": mesh}));
    b.set_scene(&[n]);
    let path = scratch("invalid").join("bad.glb");
    std::fs::write(&path, b.to_glb()).unwrap();
    let o = hemibake(&["inspect", path.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(3));
    let err = String::from_utf8(o.stderr).unwrap();
    assert!(
        err.contains("meshes[0].primitives[0]: index 9 out of range for 3 vertices"),
        "{err}"
    );
    assert_eq!(err.lines().count(), 1, "one clear sentence: {err}");
}

#[test]
fn bad_arguments_exit_2_and_missing_files_exit_1() {
    let o = hemibake(&[
        "inspect",
        "tests/data/khronos/Box.gltf",
        "--element-size",
        "-1",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("element_size = -1 is out of range"));
    assert_eq!(hemibake(&["inspect"]).status.code(), Some(2));
    assert_eq!(hemibake(&["frobnicate"]).status.code(), Some(2));
    assert_eq!(
        hemibake(&["inspect", "/nonexistent/x.glb"]).status.code(),
        Some(1)
    );
}
