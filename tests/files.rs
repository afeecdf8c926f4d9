//! A `.gltf` with its buffer in a file beside it (issue 19's multi-file glTF, for the command
//! line): read from the `.gltf`'s own folder, percent-decoded; a scheme, an absolute path, a
//! `..` or a symlink out of the folder is refused naming the element; the service still reads
//! no file.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use base64::Engine;
use serde_json::Value;

/// The Khronos Box (embedded) split into `name.gltf` and a buffer file `bin` whose URI is
/// `uri`, in `dir`.
fn split_box(dir: &Path, uri: &str, bin: &str) -> PathBuf {
    let text = std::fs::read_to_string("tests/data/khronos/Box.gltf").unwrap();
    let mut doc: Value = serde_json::from_str(&text).unwrap();
    let data = doc["buffers"][0]["uri"].as_str().unwrap().to_string();
    let payload = data.split_once(',').unwrap().1;
    let bytes = base64::engine::general_purpose::STANDARD
        .decode(payload)
        .unwrap();
    std::fs::write(dir.join(bin), bytes).unwrap();
    doc["buffers"][0]["uri"] = Value::from(uri);
    let path = dir.join("Box.gltf");
    std::fs::write(&path, serde_json::to_vec(&doc).unwrap()).unwrap();
    path
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("hemibake-files-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(dir.join("asset")).unwrap();
    dir
}

fn inspect(path: &Path) -> (Option<i32>, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_hemibake"))
        .args(["inspect", path.to_str().unwrap(), "--json"])
        .output()
        .unwrap();
    let text = |b: &[u8]| String::from_utf8_lossy(b).into_owned();
    (out.status.code(), text(&out.stdout), text(&out.stderr))
}

#[test]
fn a_buffer_beside_the_gltf_is_read_percent_decoded() {
    let dir = scratch("beside");
    let path = split_box(&dir.join("asset"), "Box%200.bin", "Box 0.bin");
    let (code, stdout, stderr) = inspect(&path);
    assert_eq!(code, Some(0), "{stderr}");
    let report: Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(report["scene"]["triangles"], 12, "{report}");
    // The same from another working directory, by a relative path.
    let out = Command::new(env!("CARGO_BIN_EXE_hemibake"))
        .current_dir(&dir)
        .args(["inspect", "asset/Box.gltf"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn uris_that_leave_the_folder_are_refused_naming_the_buffer() {
    let dir = scratch("refused");
    std::fs::write(dir.join("outside.bin"), vec![0u8; 648]).unwrap();
    for (uri, words) in [
        ("../outside.bin", "leaves the .gltf's folder"),
        ("%2e%2e/outside.bin", "leaves the .gltf's folder"),
        ("/etc/passwd", "absolute path"),
        ("file:///etc/passwd", "scheme"),
        ("http://127.0.0.1/Box0.bin", "scheme"),
        ("missing.bin", "cannot read missing.bin"),
    ] {
        let path = split_box(&dir.join("asset"), uri, "Box0.bin");
        let (code, _, stderr) = inspect(&path);
        assert_eq!(code, Some(3), "{uri}: {stderr}");
        assert!(
            stderr.contains("buffers[0]") && stderr.contains(words),
            "{uri}: {stderr}"
        );
    }
    #[cfg(unix)]
    {
        std::os::unix::fs::symlink(dir.join("outside.bin"), dir.join("asset/link.bin")).unwrap();
        let path = split_box(&dir.join("asset"), "link.bin", "Box0.bin");
        let (code, _, stderr) = inspect(&path);
        assert_eq!(code, Some(3), "symlink: {stderr}");
        assert!(stderr.contains("leaves the .gltf's folder"), "{stderr}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_library_and_the_service_read_no_file() {
    let dir = scratch("service");
    let path = split_box(&dir.join("asset"), "Box0.bin", "Box0.bin");
    let bytes = std::fs::read(&path).unwrap();
    let e = common::load(&bytes).unwrap_err();
    assert!(
        matches!(e, hemibake::scene::ImportError::ExternalUri { .. }),
        "{e}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// An image file that is missing is no error (a material that uses it gets a warning and its
/// factor alone), but an image URI that leaves the folder is refused like a buffer's.
#[test]
fn image_uris_are_checked_like_buffers() {
    let dir = scratch("images");
    let path = split_box(&dir.join("asset"), "Box0.bin", "Box0.bin");
    for (uri, ok) in [
        ("textures/missing.png", true),
        ("../outside.png", false),
        ("https://x/y.png", false),
    ] {
        let mut doc: Value = serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
        doc["images"] = serde_json::json!([{"uri": uri}]);
        std::fs::write(&path, serde_json::to_vec(&doc).unwrap()).unwrap();
        let (code, _, stderr) = inspect(&path);
        if ok {
            assert_eq!(code, Some(0), "{uri}: {stderr}");
        } else {
            assert_eq!(code, Some(3), "{uri}: {stderr}");
            assert!(stderr.contains("images[0]"), "{uri}: {stderr}");
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}
