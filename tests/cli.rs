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

#[path = "common/mod.rs"]
mod common;

#[test]
fn form_factors_writes_the_api_json() {
    let dir = scratch("ff");
    let input = dir.join("parallel.glb");
    std::fs::write(&input, scenes::parallel_squares(1.0).to_glb()).unwrap();
    let output = dir.join("ff.json");
    let o = hemibake(&[
        "form-factors",
        input.to_str().unwrap(),
        "-o",
        output.to_str().unwrap(),
        "--method",
        "zbuffer",
        "--resolution",
        "128",
        "--element-size",
        "0.25",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let doc: serde_json::Value = serde_json::from_slice(&std::fs::read(&output).unwrap()).unwrap();
    let validator = common::schema_validator("solution");
    common::assert_valid(&validator, &doc);
    // The validator does reject what breaks the contract.
    let mut broken = doc.clone();
    broken["method"] = serde_json::json!("painter");
    assert!(!validator.is_valid(&broken));
    let mut broken = doc.clone();
    broken["stats"]["hemicube_bytes"] = serde_json::json!(-1);
    assert!(!validator.is_valid(&broken), "the stats $ref resolves");
    assert_eq!(doc["method"], "zbuffer");
    assert_eq!(doc["resolution"], 128);
    let patches = doc["patches"].as_array().unwrap();
    let ff = &doc["form_factors"];
    assert_eq!(ff["rows"].as_u64().unwrap() as usize, patches.len());
    let offsets = ff["row_offsets"].as_array().unwrap();
    assert_eq!(offsets.len(), patches.len() + 1);
    // Area-weighted F(source → receiver) from the file alone: C-11 gives 0.19982.
    let (mut num, mut den) = (0.0, 0.0);
    let columns = ff["columns"].as_array().unwrap();
    let values = ff["values"].as_array().unwrap();
    for (i, p) in patches.iter().enumerate() {
        if p["node"] != "source" {
            continue;
        }
        let a = p["area"].as_f64().unwrap();
        den += a;
        for k in offsets[i].as_u64().unwrap()..offsets[i + 1].as_u64().unwrap() {
            let j = columns[k as usize].as_u64().unwrap() as usize;
            assert_eq!(patches[j]["node"], "receiver");
            num += a * values[k as usize].as_f64().unwrap();
        }
    }
    assert!((num / den - 0.19982).abs() < 0.005, "{}", num / den);
    assert_eq!(
        doc["stats"]["elements"].as_u64().unwrap() as usize,
        patches.len()
    );
}

#[test]
fn form_factors_refuses_bad_parameters_by_name() {
    let o = hemibake(&[
        "form-factors",
        "tests/data/khronos/Box.gltf",
        "-o",
        "/dev/null",
        "--resolution",
        "4097",
    ]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("resolution = 4097 is out of range: expected an even integer in 8..=4096"),
        "{err}"
    );
    let o = hemibake(&[
        "form-factors",
        "tests/data/khronos/Box.gltf",
        "-o",
        "/dev/null",
        "--method",
        "raytrace",
    ]);
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn bake_writes_the_glb_and_json_and_says_what_it_ignored() {
    let dir = scratch("bake");
    let input = dir.join("cornell.glb");
    std::fs::write(&input, scenes::cornell_box().to_glb()).unwrap();
    let (glb, json) = (dir.join("out.glb"), dir.join("out.json"));
    let o = hemibake(&[
        "bake",
        input.to_str().unwrap(),
        "-o",
        glb.to_str().unwrap(),
        "--json",
        json.to_str().unwrap(),
        "--element-size",
        "0.1",
        "--resolution",
        "32",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(gltf::Gltf::from_slice(&std::fs::read(&glb).unwrap()).is_ok());
    let doc: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    assert_eq!(doc["surfaces"].as_array().unwrap().len(), 8);
    // --preview draws the bake to a PNG of the size asked; a size out of range exits 2.
    let png = dir.join("preview.png");
    let preview = |size: &str| {
        hemibake(&[
            "bake",
            input.to_str().unwrap(),
            "-o",
            glb.to_str().unwrap(),
            "--quality",
            "draft",
            "--preview",
            png.to_str().unwrap(),
            "--preview-size",
            size,
        ])
    };
    let o = preview("64x48");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let decoder = png::Decoder::new(std::io::Cursor::new(std::fs::read(&png).unwrap()));
    let info = decoder.read_info().unwrap().info().clone();
    assert_eq!((info.width, info.height), (64, 48));
    for bad in ["0x10", "64", "5000x5000"] {
        let o = preview(bad);
        assert_eq!(o.status.code(), Some(2), "{bad}");
        assert!(
            String::from_utf8_lossy(&o.stderr).contains("preview-size"),
            "{bad}"
        );
    }
    // Box.gltf's material is fully metallic by default and nothing emits: both are said.
    let out = dir.join("box.glb");
    let o = hemibake(&[
        "bake",
        "tests/data/khronos/Box.gltf",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("warning: materials[0] is fully metallic"),
        "{err}"
    );
    assert!(err.contains("NoLight"), "{err}");
}

#[test]
fn bake_warns_when_it_stops_short_and_takes_a_preset() {
    let dir = scratch("short");
    let input = dir.join("cube.glb");
    std::fs::write(&input, scenes::closed_cube(0.9, 1.0).to_glb()).unwrap();
    let out = dir.join("out.glb");
    let args = ["bake", input.to_str().unwrap(), "-o", out.to_str().unwrap()];
    let o = hemibake(&[&args[..], &["--element-size", "0.5", "--max-shots", "3"]].concat());
    assert!(o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("warning: not converged: max_shots"), "{err}");
    let o = hemibake(&[&args[..], &["--quality", "draft"]].concat());
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let doc = gltf::Gltf::from_slice(&std::fs::read(&out).unwrap()).unwrap();
    let extras: serde_json::Value =
        serde_json::from_str(doc.as_json().asset.extras.as_ref().unwrap().get()).unwrap();
    let params = &extras["hemibake"]["params"];
    assert_eq!(
        (params["quality"].as_str(), params["resolution"].as_u64()),
        (Some("draft"), Some(64))
    );
    let o = hemibake(&[&args[..], &["--quality", "best"]].concat());
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("quality = best"));
}

/// Regression: `hemibake inspect … | head` panicked ("failed printing to stdout: Broken
/// pipe") when the reader closed the pipe before the report was written.
#[test]
fn inspect_into_a_closed_pipe_is_no_error() {
    let dir = scratch("pipe");
    let glb = dir.join("level.glb");
    std::fs::write(&glb, scenes::hall(4).to_glb()).unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_hemibake"))
        .args(["inspect", glb.to_str().unwrap()])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Close the read end before the child has imported and meshed the level.
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert_eq!(out.status.code(), Some(0), "{stderr}");
}

#[test]
fn relight_of_a_kept_bake_equals_a_fresh_bake_of_the_changed_scene() {
    let dir = scratch("relight");
    let input = dir.join("cornell_box.glb");
    std::fs::write(&input, scenes::cornell_box().to_glb()).unwrap();
    let (kept, relit, json) = (
        dir.join("kept.bin"),
        dir.join("relit.glb"),
        dir.join("relit.json"),
    );
    let path = |p: &PathBuf| p.to_str().unwrap().to_string();
    let run = |args: &[String]| {
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let o = hemibake(&args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    };
    let parent = dir.join("parent.glb");
    run(&[
        "bake".into(),
        path(&input),
        "-o".into(),
        path(&parent),
        "--quality".into(),
        "draft".into(),
        "--keep-transport".into(),
        path(&kept),
    ]);
    run(&[
        "relight".into(),
        path(&kept),
        "-o".into(),
        path(&relit),
        "--json".into(),
        path(&json),
        "--set".into(),
        "materials.light.emission=8,12,17".into(),
        "--set".into(),
        "materials.red.emission=0.5,0,0".into(),
    ]);
    // The same scene with those emissions, baked afresh with the same parameters.
    let mut spec = scenes::cornell_box();
    for m in &mut spec.materials {
        match m.name.as_str() {
            "light" => m.emission = [8.0, 12.0, 17.0],
            "red" => m.emission = [0.5, 0.0, 0.0],
            _ => {}
        }
    }
    let changed = dir.join("changed.glb");
    std::fs::write(&changed, spec.to_glb()).unwrap();
    let fresh = dir.join("fresh.json");
    run(&[
        "bake".into(),
        path(&changed),
        "-o".into(),
        path(&dir.join("fresh.glb")),
        "--json".into(),
        path(&fresh),
        "--quality".into(),
        "draft".into(),
        "--keep-transport".into(),
        path(&dir.join("fresh.bin")),
    ]);
    let read = |p: &PathBuf| -> serde_json::Value {
        serde_json::from_slice(&std::fs::read(p).unwrap()).unwrap()
    };
    let (a, b) = (read(&json), read(&fresh));
    // Within the f32 rounding of the changed file's emissive factors.
    let worst = common::worst_radiosity_difference(&a, &b);
    assert!(worst <= 1e-4, "{worst}");
    assert!(std::fs::read(&relit).unwrap() != std::fs::read(&parent).unwrap());
    // Errors name what is wrong: a name that matches nothing, a negative value, a file that
    // is not a kept bake.
    for (set, want) in [
        ("materials.nothing.emission=1,1,1", "materials.nothing"),
        (
            "materials.light.emission=1,-1,1",
            "materials.light.emission[1]",
        ),
        ("lights.sun.intensity=5", "lights.sun"),
    ] {
        let o = hemibake(&["relight", &path(&kept), "-o", &path(&relit), "--set", set]);
        assert_eq!(o.status.code(), Some(2), "{set}");
        assert!(String::from_utf8_lossy(&o.stderr).contains(want), "{set}");
    }
    let o = hemibake(&["relight", &path(&input), "-o", &path(&relit)]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--keep-transport"));
}

#[test]
fn bake_lightmap_writes_a_lightmapped_file_and_refuses_a_preview() {
    let dir = scratch("lightmap");
    let input = dir.join("cornell_box.glb");
    std::fs::write(&input, scenes::cornell_box().to_glb()).unwrap();
    let (i, out) = (input.to_str().unwrap(), dir.join("baked.glb"));
    let o = out.to_str().unwrap();
    let run = hemibake(&[
        "bake",
        i,
        "-o",
        o,
        "--quality",
        "draft",
        "--lightmap",
        "--lightmap-texels",
        "100",
    ]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let glb = std::fs::read(&out).unwrap();
    assert!(hemibake::bake::lightmap::is_lightmapped(&glb));
    let refused = hemibake(&[
        "bake",
        i,
        "-o",
        o,
        "--lightmap",
        "--preview",
        dir.join("p.png").to_str().unwrap(),
    ]);
    assert_eq!(refused.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&refused.stderr);
    assert!(
        stderr.contains("--preview") && stderr.contains("--lightmap"),
        "{stderr}"
    );
    // lightmap_texels without a lightmap is refused, naming it.
    let refused = hemibake(&["bake", i, "-o", o, "--lightmap-texels", "100"]);
    assert_eq!(refused.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&refused.stderr).contains("lightmap_texels"));
}
