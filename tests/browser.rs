//! The web page at `/`: its files as served (always), and the page driven in a real browser
//! (Debian's chromium through playwright-core, `tests/browser/page.mjs`) when the machine has
//! chromium, node and the npm package installed. `.ci/run` installs them and sets
//! `HEMIBAKE_BROWSER_TEST=1`, which turns a missing piece into a failure instead of a skip.
#![cfg(feature = "server")]

mod common;

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use common::server::{problem, Server};
use hemibake::scenes;
use hemibake::service::{asset_names, Config};

fn config() -> Config {
    Config {
        workers: 2,
        queue: 8,
        ..Config::default()
    }
}

/// The `src="/ui/…"` and `href="/ui/…"` references of a page.
fn references(html: &str) -> Vec<String> {
    let mut found = Vec::new();
    for attr in ["src=\"", "href=\""] {
        let mut rest = html;
        while let Some(at) = rest.find(attr) {
            rest = &rest[at + attr.len()..];
            let end = rest.find('"').unwrap();
            found.push(rest[..end].to_string());
            rest = &rest[end..];
        }
    }
    found
}

#[test]
fn the_page_and_its_files_are_served_from_this_origin_alone() {
    let server = Server::start(config());
    let get = |path: &str| server.client.get(server.url(path)).send().unwrap();

    let page = get("/");
    assert_eq!(page.status(), 200);
    let header = |r: &reqwest::blocking::Response, name: &str| {
        r.headers()[name].to_str().unwrap().to_string()
    };
    assert_eq!(header(&page, "content-type"), "text/html; charset=utf-8");
    let policy = header(&page, "content-security-policy");
    for directive in [
        "default-src 'none'",
        "script-src 'self'",
        "connect-src 'self'",
    ] {
        assert!(
            policy.contains(directive),
            "{directive} missing in {policy}"
        );
    }
    assert_eq!(header(&page, "x-content-type-options"), "nosniff");
    let html = page.text().unwrap();
    assert!(html.contains("<title>hemibake</title>"));

    // Everything the page refers to is one of the embedded files, and every file is used.
    let refs = references(&html);
    let names: Vec<&str> = asset_names().collect();
    for r in &refs {
        let name = r
            .strip_prefix("/ui/")
            .unwrap_or_else(|| panic!("the page refers to {r}, outside /ui/"));
        assert!(
            names.contains(&name),
            "the page refers to {r}, which is not served"
        );
    }
    // viewer.js is imported by app.js, not named by the page: look in the files too.
    let files: String = names
        .iter()
        .map(|name| get(&format!("/ui/{name}")).text().unwrap())
        .collect();
    for name in &names {
        let used = refs.iter().any(|r| r == &format!("/ui/{name}"))
            || files.contains(&format!("\"./{name}\""));
        assert!(used, "/ui/{name} is served but nothing refers to it");
    }

    for name in names {
        let r = get(&format!("/ui/{name}"));
        assert_eq!(r.status(), 200, "/ui/{name}");
        let expected = match Path::new(name).extension().and_then(|e| e.to_str()) {
            Some("js") => "text/javascript; charset=utf-8",
            Some("css") => "text/css; charset=utf-8",
            Some("svg") => "image/svg+xml",
            other => panic!("/ui/{name}: no content type known for {other:?}"),
        };
        assert_eq!(header(&r, "content-type"), expected, "/ui/{name}");
        assert!(header(&r, "content-security-policy").contains("default-src 'none'"));
        let body = r.text().unwrap();
        assert!(!body.is_empty(), "/ui/{name} is empty");
        // Nothing is fetched from another host: no absolute URL but the SVG namespace name.
        let stripped = body.replace("http://www.w3.org/2000/svg", "");
        for scheme in ["http://", "https://", "//cdn", "//fonts"] {
            assert!(
                !stripped.contains(scheme),
                "/ui/{name} names another host ({scheme})"
            );
        }
    }
    let stripped = html.replace("http://www.w3.org/2000/svg", "");
    assert!(!stripped.contains("http://") && !stripped.contains("https://"));

    let body = problem(get("/ui/nothing.js"), 404);
    assert!(body["detail"].as_str().unwrap().contains("/ui/nothing.js"));
    let body = problem(get("/ui/..%2Fsrc%2Fmain.rs"), 404);
    assert_eq!(body["type"], "urn:hemibake:problem:not-found");
}

/// What the browser test needs, or why it cannot run here.
fn browser_setup() -> Result<(PathBuf, PathBuf), String> {
    let chromium = PathBuf::from(
        std::env::var("HEMIBAKE_CHROMIUM").unwrap_or_else(|_| "/usr/bin/chromium".into()),
    );
    if !chromium.exists() {
        return Err(format!("no chromium at {}", chromium.display()));
    }
    match Command::new("node").arg("--version").output() {
        Ok(out) if out.status.success() => {}
        _ => return Err("no node on PATH".into()),
    }
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/browser");
    if !dir.join("node_modules/playwright-core").exists() {
        return Err(format!(
            "playwright-core is not installed (cd {} && npm install)",
            dir.display()
        ));
    }
    Ok((chromium, dir))
}

#[test]
fn the_page_works_in_a_real_browser() {
    let (chromium, dir) = match browser_setup() {
        Ok(found) => found,
        Err(why) if std::env::var("HEMIBAKE_BROWSER_TEST").as_deref() == Ok("1") => {
            panic!("HEMIBAKE_BROWSER_TEST=1 but {why}")
        }
        Err(why) => {
            eprintln!("skipped: the browser test ({why}; .ci/run installs it)");
            return;
        }
    };
    let server = Server::start(config());
    // The same page on a server that requires a token.
    const TOKEN: &str = "browser-test-token";
    let guarded = Server::start(Config {
        token: Some(hemibake::service::Token::new(TOKEN).unwrap()),
        ..config()
    });
    let out = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("target/browser");
    let scenes_dir = out.join("scenes");
    std::fs::create_dir_all(&scenes_dir).unwrap();
    let cornell = scenes::cornell_box().to_glb();
    // The same box as a .gltf with its buffer beside it (a multipart upload from the page).
    let (gltf, bin) = common::separate(&cornell, "buffers/cornell%20box.bin");
    std::fs::write(scenes_dir.join("cornell_box.gltf"), gltf).unwrap();
    std::fs::write(scenes_dir.join("cornell box.bin"), bin).unwrap();
    std::fs::write(scenes_dir.join("cornell_box.glb"), cornell).unwrap();
    // Runs for minutes at quality=high: long enough to be seen running and cancelled.
    std::fs::write(scenes_dir.join("long.glb"), scenes::hall(1).to_glb()).unwrap();

    let base = std::ffi::OsStr::new(&server.base);
    let guarded_base = std::ffi::OsStr::new(&guarded.base);
    let stdout = run_script(
        &dir,
        &chromium,
        "page.mjs",
        &[
            base,
            scenes_dir.as_os_str(),
            out.as_os_str(),
            guarded_base,
            TOKEN.as_ref(),
        ],
    );
    assert!(stdout.contains("browser test passed"));
    assert!(out.join("page.png").exists());
}

/// Runs node script `script` of `dir` with `args`, driving `chromium`, and returns what it
/// printed; panics with its output if it fails or takes more than 10 minutes (its own waits
/// are two minutes each).
fn run_script(dir: &Path, chromium: &Path, script: &str, args: &[&std::ffi::OsStr]) -> String {
    let mut child = Command::new("node")
        .arg(dir.join(script))
        .args(args)
        .env("HEMIBAKE_CHROMIUM", chromium)
        .current_dir(dir)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Read both pipes while it runs, so that neither can fill and stall it.
    let drain = |pipe: Option<Box<dyn std::io::Read + Send>>| {
        std::thread::spawn(move || {
            let mut text = String::new();
            if let Some(mut pipe) = pipe {
                let _ = pipe.read_to_string(&mut text);
            }
            text
        })
    };
    let stdout = drain(child.stdout.take().map(|p| Box::new(p) as _));
    let stderr = drain(child.stderr.take().map(|p| Box::new(p) as _));
    let deadline = Instant::now() + Duration::from_secs(600);
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        if Instant::now() > deadline {
            child.kill().unwrap();
            panic!("the browser test did not finish in 10 minutes");
        }
        std::thread::sleep(Duration::from_millis(200));
    };
    let (stdout, stderr) = (stdout.join().unwrap(), stderr.join().unwrap());
    println!("{stdout}");
    assert!(
        status.success(),
        "the browser test failed:\n{stdout}\n{stderr}"
    );
    stdout
}

/// A lightmapped bake of the Cornell box opens in three.js (GLTFLoader with a MOZ_lightmap
/// plugin, `tests/browser/lightmap.mjs`) lit by its lightmaps alone: red wall left, green
/// right, the view dark without them. Writes `target/browser/lightmap.png`.
#[test]
fn a_lightmapped_bake_opens_in_three_js() {
    let (chromium, dir) = match browser_setup() {
        Ok(found) if dir_has_three(&found.1) => found,
        Ok(_) | Err(_) if std::env::var("HEMIBAKE_BROWSER_TEST").as_deref() == Ok("1") => {
            panic!(
                "HEMIBAKE_BROWSER_TEST=1 but chromium, node, playwright-core or three is missing"
            )
        }
        _ => {
            eprintln!("skipped: the three.js lightmap test (.ci/run installs what it needs)");
            return;
        }
    };
    let out = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("target/browser");
    std::fs::create_dir_all(&out).unwrap();
    let (scene, solved) = common::solve_glb(
        &scenes::cornell_box().to_glb(),
        &[("quality", "medium"), ("output", "lightmap")],
    );
    let params =
        hemibake::params::RawParams::from_pairs([("quality", "medium"), ("output", "lightmap")])
            .unwrap()
            .validate(scene.bounds().diagonal())
            .unwrap();
    let glb = hemibake::bake::bake_glb(&scene, &params, &solved);
    let framing = hemibake::bake::preview::framing(
        &glb,
        &scene.cameras,
        hemibake::bake::preview::View::Auto,
        512,
        512,
    )
    .unwrap();
    let glb_path = out.join("cornell_lightmap.glb");
    let framing_path = out.join("cornell_lightmap_framing.json");
    std::fs::write(&glb_path, &glb).unwrap();
    std::fs::write(&framing_path, serde_json::to_vec(&framing).unwrap()).unwrap();
    let stdout = run_script(
        &dir,
        &chromium,
        "lightmap.mjs",
        &[
            glb_path.as_os_str(),
            framing_path.as_os_str(),
            out.as_os_str(),
        ],
    );
    assert!(stdout.contains("ok: the lightmaps light the view"));
    assert!(out.join("lightmap.png").exists());
}

fn dir_has_three(dir: &Path) -> bool {
    dir.join("node_modules/three/build/three.module.js")
        .exists()
}
