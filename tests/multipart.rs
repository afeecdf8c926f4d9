//! A `.gltf` with its files beside it, uploaded as one `multipart/form-data` request: a part
//! named `scene` (the .gltf) and one part per file its URIs name, named by the URI. It bakes
//! as the same scene in one .glb does; a missing part, a part nothing names, a part that
//! would leave the folder and any other external URI are refused naming what is wrong.
#![cfg(feature = "server")]

mod common;

use std::time::Duration;

use common::separate;
use common::server::{problem, Server};
use hemibake::scenes;
use hemibake::service::Config;
use reqwest::blocking::multipart::{Form, Part};
use serde_json::Value;

const QUICK: &str = "resolution=32&element_size=0.1";

/// Posts `form`, its part names sent as written (as curl and browsers send them).
fn upload(server: &Server, form: Form, query: &str) -> reqwest::blocking::Response {
    server
        .client
        .post(server.url(&format!("/v1/jobs?{query}")))
        .multipart(form.percent_encode_noop())
        .send()
        .unwrap()
}

fn part(bytes: &[u8], file: &str) -> Part {
    Part::bytes(bytes.to_vec()).file_name(file.to_string())
}

/// The baked geometry and colours of a result (the GLB's binary chunk).
fn baked(server: &Server, id: &str) -> Vec<u8> {
    server.wait_for(id, "succeeded", Duration::from_secs(60));
    let glb = server
        .get(&format!("/v1/jobs/{id}/result"))
        .bytes()
        .unwrap();
    common::glb_chunks(&glb).1.to_vec()
}

#[test]
fn a_gltf_with_its_buffer_as_a_part_bakes_as_the_same_glb() {
    let server = Server::start(Config {
        workers: 1,
        ..Config::default()
    });
    let glb = scenes::cornell_box().to_glb();
    let whole = server.submit(glb.clone(), QUICK);
    // Named plainly, and percent-encoded in the .gltf with the part named by the decoded
    // name (what a form's file name is).
    for (uri, name) in [
        ("cornell.bin", "cornell.bin"),
        ("data/cornell%20box.bin", "data/cornell box.bin"),
    ] {
        let (gltf, bin) = separate(&glb, uri);
        let form = Form::new()
            .part("scene", part(&gltf, "cornell.gltf"))
            .part(name.to_string(), part(&bin, name));
        let r = upload(&server, form, QUICK);
        assert_eq!(r.status(), 202, "{uri}: {}", r.text().unwrap_or_default());
        let id = r.json::<Value>().unwrap()["id"]
            .as_str()
            .unwrap()
            .to_string();
        assert_eq!(baked(&server, &id), baked(&server, &whole), "{uri}");
    }
}

#[test]
fn what_a_multipart_upload_lacks_or_adds_is_named() {
    let server = Server::start(Config {
        workers: 1,
        ..Config::default()
    });
    let glb = scenes::cornell_box().to_glb();
    let (gltf, bin) = separate(&glb, "cornell.bin");
    let refused = |form: Form| problem(upload(&server, form, QUICK), 422);
    let detail = |b: &Value| b["detail"].as_str().unwrap().to_string();

    // The file its buffer names is missing.
    let b = refused(Form::new().part("scene", part(&gltf, "c.gltf")));
    assert_eq!(b["element"], "buffers[0]");
    assert!(detail(&b).contains("cornell.bin"), "{b}");
    // A part that nothing names.
    let b = refused(
        Form::new()
            .part("scene", part(&gltf, "c.gltf"))
            .part("cornell.bin", part(&bin, "cornell.bin"))
            .part("notes.txt", part(b"hello", "notes.txt")),
    );
    assert!(detail(&b).contains("notes.txt"), "{b}");
    // No scene part; two scene parts; two parts for one file.
    let b = refused(Form::new().part("cornell.bin", part(&bin, "cornell.bin")));
    assert!(detail(&b).contains("\"scene\""), "{b}");
    let b = refused(
        Form::new()
            .part("scene", part(&gltf, "c.gltf"))
            .part("scene", part(&gltf, "c.gltf")),
    );
    assert!(detail(&b).contains("more than one"), "{b}");
    let b = refused(
        Form::new()
            .part("scene", part(&gltf, "c.gltf"))
            .part("cornell.bin", part(&bin, "cornell.bin"))
            .part("cornell.bin", part(&bin, "cornell.bin")),
    );
    assert!(detail(&b).contains("two parts"), "{b}");
    // URIs that would leave the folder, or name another host, are refused as on the
    // command line, whatever the parts.
    for uri in [
        "../cornell.bin",
        "/etc/passwd",
        "https://example.com/cornell.bin",
    ] {
        let (gltf, bin) = separate(&glb, uri);
        let b = refused(
            Form::new()
                .part("scene", part(&gltf, "c.gltf"))
                .part(uri.to_string(), part(&bin, "cornell.bin")),
        );
        assert_eq!(b["element"], "buffers[0]", "{uri}: {b}");
    }
    // A body that is not multipart at all, under the multipart type.
    let r = server
        .client
        .post(server.url(&format!("/v1/jobs?{QUICK}")))
        .header("content-type", "multipart/form-data; boundary=x")
        .body(glb)
        .send()
        .unwrap();
    problem(r, 422);
    // The .gltf alone (not multipart) still may not name a file.
    let b = problem(server.post(gltf, "model/gltf+json", QUICK), 422);
    assert_eq!(b["element"], "buffers[0]");
}

/// A Blender-style asset (`.gltf` + `.bin` + `.png`, textured) bakes through a multipart upload
/// and from the command line (files beside the `.gltf`) to the same result as its `.glb`, and
/// its texture is read (a bake without the image differs).
#[test]
fn a_textured_gltf_with_its_bin_and_png_bakes_as_its_glb_by_upload_and_from_the_cli() {
    let server = Server::start(Config {
        workers: 1,
        ..Config::default()
    });
    let doc = common::glowing_texture_test();
    let glb = common::embedded_to_glb(&doc);
    let (gltf, files) =
        common::embedded_to_separate(&doc, "tct.bin", |k| format!("textures/tct {k}.png"));
    let whole = server.submit(glb.clone(), QUICK);
    let mut form = Form::new().part("scene", part(&gltf, "tct.gltf"));
    for (name, bytes) in &files {
        form = form.part(name.clone(), part(bytes, name));
    }
    let r = upload(&server, form, QUICK);
    assert_eq!(r.status(), 202, "{}", r.text().unwrap_or_default());
    let id = r.json::<Value>().unwrap()["id"]
        .as_str()
        .unwrap()
        .to_string();
    let by_upload = baked(&server, &id);
    assert_eq!(by_upload, baked(&server, &whole));
    // Without its image the same asset bakes otherwise: the texture was read.
    let mut plain = doc.clone();
    plain["materials"]
        .as_array_mut()
        .unwrap()
        .iter_mut()
        .for_each(|m| {
            let o = m.as_object_mut().unwrap();
            o.remove("emissiveTexture");
            o["pbrMetallicRoughness"]
                .as_object_mut()
                .unwrap()
                .remove("baseColorTexture");
        });
    let untextured = server.submit(common::embedded_to_glb(&plain), QUICK);
    assert_ne!(baked(&server, &untextured), by_upload);

    // The command line, reading the files beside the .gltf.
    let dir = std::env::temp_dir().join(format!("hemibake-textured-{}", std::process::id()));
    std::fs::create_dir_all(dir.join("textures")).unwrap();
    std::fs::write(dir.join("tct.gltf"), &gltf).unwrap();
    for (name, bytes) in &files {
        std::fs::write(dir.join(name), bytes).unwrap();
    }
    std::fs::write(dir.join("tct.glb"), &glb).unwrap();
    let bake = |input: &str, output: &str| {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_hemibake"))
            .current_dir(&dir)
            .args([
                "bake",
                input,
                "-o",
                output,
                "--resolution",
                "32",
                "--element-size",
                "0.1",
            ])
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let glb = std::fs::read(dir.join(output)).unwrap();
        common::glb_chunks(&glb).1.to_vec()
    };
    let from_files = bake("tct.gltf", "a.glb");
    assert_eq!(from_files, bake("tct.glb", "b.glb"));
    assert_eq!(from_files, by_upload);
    let _ = std::fs::remove_dir_all(&dir);
}

/// A server with a small memory budget still takes a textured asset (its texture limits shrink
/// to fit the budget instead of refusing every upload that names an image), and refuses,
/// naming the image, one whose header claims more texels than that budget decodes.
#[test]
fn texture_limits_follow_the_memory_budget() {
    let server = Server::start(Config {
        workers: 1,
        memory_budget_bytes: 256 << 20,
        ..Config::default()
    });
    let doc = common::glowing_texture_test();
    let id = server.submit(common::embedded_to_glb(&doc), QUICK);
    server.wait_for(&id, "succeeded", Duration::from_secs(60));
    // 2000 × 2000 texels (2^22) is more than a quarter of 256 MiB decodes at 23 bytes each.
    let mut big = doc.clone();
    let png = {
        use base64::Engine;
        let uri = doc["images"][0]["uri"].as_str().unwrap();
        let mut png = base64::engine::general_purpose::STANDARD
            .decode(uri.split_once(',').unwrap().1)
            .unwrap();
        png[16..20].copy_from_slice(&2000u32.to_be_bytes());
        png[20..24].copy_from_slice(&2000u32.to_be_bytes());
        let crc = common::crc32(&png[12..29]);
        png[29..33].copy_from_slice(&crc.to_be_bytes());
        base64::engine::general_purpose::STANDARD.encode(png)
    };
    big["images"][0]["uri"] = serde_json::json!(format!("data:image/png;base64,{png}"));
    let r = server.post(common::embedded_to_glb(&big), "model/gltf-binary", QUICK);
    let body = problem(r, 422);
    let detail = body["detail"].as_str().unwrap();
    assert!(detail.contains("images[0]: 2000 × 2000 texels"), "{detail}");
}
