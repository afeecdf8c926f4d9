//! Relighting from a kept transport: a relit solve equals a fresh bake with the same new
//! sources (colour, intensity, a light turned off, a surface turned into an emitter), on
//! the Cornell box and the game level; the transport's file form round-trips and is checked
//! against the scene it is to relight.

mod common;

use common::load;
use hemibake::params::{RawParams, SolveParams};
use hemibake::scene::{apply_changes, Scene};
use hemibake::scenes;
use hemibake::solver::{relight, solve, Control, Solved, Transport};
use serde_json::{json, Value};

fn params(scene: &Scene, pairs: &[(&str, &str)]) -> SolveParams {
    RawParams::from_pairs(pairs.iter().copied())
        .unwrap()
        .validate(scene.bounds().diagonal())
        .unwrap()
}

/// The worst relative difference of element radiance where it exceeds 1e-3 of the brightest
/// (the measure), and how many elements that covers.
fn worst_difference(a: &Solved, b: &Solved) -> (f64, usize) {
    let (ra, rb) = (&a.solution.radiosity, &b.solution.radiosity);
    assert_eq!(ra.len(), rb.len());
    let brightest = rb.iter().flatten().fold(0.0f64, |m, &v| m.max(v));
    let (mut worst, mut counted) = (0.0f64, 0);
    for (x, y) in ra.iter().zip(rb) {
        for c in 0..3 {
            if y[c] > 1e-3 * brightest {
                worst = worst.max((x[c] - y[c]).abs() / y[c]);
                counted += 1;
            }
        }
    }
    (worst, counted)
}

/// Bakes `glb` keeping the transport, then for each change relights it and bakes the changed
/// scene afresh, and checks the two agree to 1e-4.
fn relit_equals_fresh(glb: &[u8], pairs: &[(&str, &str)], changes: &[(&str, Value)]) {
    let scene = load(glb).unwrap();
    let p = params(&scene, pairs);
    assert!(p.keep_transport);
    let parent = solve(&scene, &p, &Control::default()).unwrap();
    let transport = parent.transport.as_ref().expect("a kept transport");
    assert_eq!(transport.patches(), parent.mesh.patches.len());
    // The file form round-trips.
    let bytes = transport.to_bytes();
    assert_eq!(
        bytes.len() as u64,
        transport.bytes() + 36,
        "the header and what is held"
    );
    assert_eq!(&Transport::from_bytes(&bytes).unwrap(), transport);
    for (what, change) in changes {
        let mut changed = scene.clone();
        apply_changes(&mut changed, change).unwrap();
        let relit = relight(&changed, &p, transport, &Control::default()).unwrap();
        let fresh = solve(&changed, &p, &Control::default()).unwrap();
        let (worst, counted) = worst_difference(&relit, &fresh);
        println!("{what}: worst {worst:.1e} over {counted} element channels");
        assert!(worst <= 1e-4, "{what}: {worst}");
        if counted == 0 {
            // Every source turned off: nothing is lit, in either solve.
            let lit = |s: &Solved| s.solution.radiosity.iter().flatten().any(|&v| v != 0.0);
            assert!(!lit(&relit) && !lit(&fresh), "{what}: still lit");
        } else {
            // The change changed something.
            let (moved, _) = worst_difference(&relit, &parent);
            assert!(moved > 1e-3, "{what}: changed nothing");
        }
    }
}

#[test]
fn the_cornell_box_relit_equals_a_fresh_bake() {
    relit_equals_fresh(
        &scenes::cornell_box().to_glb(),
        &[
            ("quality", "draft"),
            ("tolerance", "1e-6"),
            ("keep_transport", "true"),
        ],
        &[
            (
                "colour",
                json!({"materials": {"light": {"emission": [8, 12, 17]}}}),
            ),
            (
                "intensity",
                json!({"materials": {"light": {"emission": [60, 60, 60]}}}),
            ),
            (
                "an emitter",
                json!({"materials": {"white": {"emission": [0.5, 0.5, 0.5]}}}),
            ),
            (
                "off",
                json!({"materials": {"light": {"emission": [0, 0, 0]}}}),
            ),
        ],
    );
}

#[test]
fn the_level_relit_equals_a_fresh_bake() {
    relit_equals_fresh(
        &scenes::hall(1).to_glb(),
        &[
            ("quality", "draft"),
            ("tolerance", "1e-6"),
            ("keep_transport", "true"),
        ],
        &[
            (
                "sun colour",
                json!({"lights": {"sun": {"color": [1, 0.5, 0.2]}}}),
            ),
            (
                "sun intensity",
                json!({"lights": {"0": {"intensity": 60000}}}),
            ),
            (
                "sky off",
                json!({"materials": {"sky": {"emission": [0, 0, 0]}}}),
            ),
            (
                "wood glows",
                json!({"materials": {"wood": {"emission": [5, 2, 1]}}}),
            ),
        ],
    );
}

#[test]
fn a_transport_is_checked_against_the_scene_and_its_file_form() {
    let glb = scenes::cornell_box().to_glb();
    let scene = load(&glb).unwrap();
    let p = params(&scene, &[("quality", "draft"), ("keep_transport", "true")]);
    let solved = solve(&scene, &p, &Control::default()).unwrap();
    let transport = solved.transport.unwrap();
    // Another mesh: refused, saying what differs.
    let finer = params(
        &scene,
        &[("element_size", "0.1"), ("keep_transport", "true")],
    );
    let e = relight(&scene, &finer, &transport, &Control::default())
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.starts_with("the transport does not fit this scene"),
        "{e}"
    );
    // Damaged bytes: refused before anything is allocated.
    let bytes = transport.to_bytes();
    for cut in [0, 7, 8, 30, bytes.len() - 1] {
        assert!(Transport::from_bytes(&bytes[..cut]).is_err(), "{cut}");
    }
    let mut huge = bytes.clone();
    huge[20..28].copy_from_slice(&u64::MAX.to_le_bytes());
    assert!(Transport::from_bytes(&huge).is_err());
    // An entry that names no element, or a source beyond its patch's elements: refused when
    // decoded (so a relight can trust every entry).
    let patches = transport.patches();
    let count = |at: usize| u64::from_le_bytes(bytes[at..at + 8].try_into().unwrap()) as usize;
    let (wholes, fines) = (count(20), count(28));
    assert!(
        wholes > 0 && fines > 0,
        "both kinds of transfer ({wholes}, {fines})"
    );
    let first_whole = 36 + 4 * patches + 16 * (patches + 1);
    let first_fine = first_whole + 8 * wholes;
    for (at, what) in [
        (first_whole, "receiver of a transfer from a patch's mean"),
        (first_fine, "receiver of a transfer from an element"),
        (first_fine + 4, "source"),
    ] {
        let mut bad = bytes.clone();
        bad[at..at + 4].copy_from_slice(&(u32::MAX - 1).to_le_bytes());
        let e = Transport::from_bytes(&bad).unwrap_err();
        assert!(e.contains("entry out of range"), "{what}: {e}");
    }
    // keep_transport is for bakes.
    let e = RawParams::from_pairs([("keep_transport", "true"), ("aggregate", "node")])
        .unwrap()
        .validate(1.0)
        .unwrap_err();
    assert_eq!(e.name(), "keep_transport");
}
