//! A Rust client of `hemibake serve`: submit a scene, poll its job, download the bake.
//!
//! ```sh
//! cargo run --release -- serve &
//! cargo run --release --example client -- scene.glb baked.glb resolution=512 element_size=0.02
//! ```
//!
//! The server is `$HEMIBAKE_URL` (default `http://127.0.0.1:8080`). Parameters are
//! `name=value` arguments, as in API.md.

use std::time::Duration;

use reqwest::blocking::Client;
use serde_json::Value;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [input, output, params @ ..] = args.as_slice() else {
        eprintln!("usage: client IN.(glb|gltf) OUT [name=value ...]");
        std::process::exit(2);
    };
    let url = std::env::var("HEMIBAKE_URL").unwrap_or_else(|_| "http://127.0.0.1:8080".into());
    let content_type = if input.ends_with(".gltf") {
        "model/gltf+json"
    } else {
        "model/gltf-binary"
    };
    let client = Client::builder()
        .timeout(Duration::from_secs(600))
        .build()?;
    let query: Vec<(&str, &str)> = params
        .iter()
        .map(|p| p.split_once('=').ok_or(format!("{p}: expected name=value")))
        .collect::<Result<_, _>>()?;
    let response = client
        .post(format!("{url}/v1/jobs"))
        .query(&query)
        .header("content-type", content_type)
        .body(std::fs::read(input)?)
        .send()?;
    if !response.status().is_success() {
        // A problem document: `detail` says what to fix.
        let problem: Value = response.json()?;
        return Err(format!("refused: {}", problem["detail"]).into());
    }
    let location = response.headers()["location"].to_str()?.to_string();
    eprintln!("accepted: {location}");
    let job = loop {
        let job: Value = client.get(format!("{url}{location}")).send()?.json()?;
        match job["status"].as_str().unwrap_or_default() {
            "queued" | "running" => {
                let p = &job["progress"];
                let unshot = p["unshot_fraction"].as_f64().unwrap_or(1.0);
                eprint!("\r{} shots, unshot {unshot:.2e}   ", p["shots"]);
                std::thread::sleep(Duration::from_millis(250));
            }
            "succeeded" => break job,
            other => return Err(format!("job {other}: {}", job["error"]).into()),
        }
    };
    eprintln!();
    let bytes = client
        .get(format!(
            "{url}{}",
            job["links"]["result"].as_str().unwrap_or_default()
        ))
        .send()?
        .error_for_status()?
        .bytes()?;
    std::fs::write(output, &bytes)?;
    eprintln!(
        "{} elements, {} shots, stop {} -> {output}",
        job["stats"]["elements"], job["progress"]["shots"], job["stop"]
    );
    Ok(())
}
