//! The solve plan (which effects a scene calls for, and the skips they allow) and
//! `KHR_lights_punctual` lights: each skip agrees with `force_full=true`; point, spot and
//! directional lights give the irradiance their conventions say.

mod common;

use common::{load, solve_glb, solve_spec};
use glam::DVec3;
use hemibake::gltf_writer::GltfBuilder;
use hemibake::scenes::{self, Facing, SceneSpec};
use hemibake::solver::StopReason;
use serde_json::{json, Value};

/// Largest relative difference between two radiosity solutions (over channels and elements,
/// relative to the largest value).
fn max_rel_diff(a: &[[f64; 3]], b: &[[f64; 3]]) -> f64 {
    assert_eq!(a.len(), b.len());
    let scale = a.iter().flatten().fold(0.0f64, |m, &v| m.max(v.abs()));
    a.iter()
        .flatten()
        .zip(b.iter().flatten())
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
        / scale
}

fn with_force(
    pairs: &[(&'static str, &'static str)],
    full: bool,
) -> Vec<(&'static str, &'static str)> {
    let mut p = pairs.to_vec();
    p.push(("force_full", if full { "true" } else { "false" }));
    p
}

#[test]
fn the_occlusion_skip_agrees_with_the_hemicube_within_its_aliasing() {
    // The closed cube: nothing can hide anything, so shots are closed forms. The full run
    // draws hemicubes whose visible fraction is exactly 1 for receivers they resolve (≥ 16
    // pixels) and a pixel count over the closed form for smaller ones: aliasing, which the
    // skip does not have. Measured: 1.2e-4 relative at N = 256.
    let spec = scenes::closed_cube(0.5, 1.0);
    let p = [
        ("element_size", "0.25"),
        ("resolution", "256"),
        ("tolerance", "1e-6"),
    ];
    let (_, skip) = solve_spec(&spec, &with_force(&p, false));
    let (_, full) = solve_spec(&spec, &with_force(&p, true));
    assert!(!skip.plan.effects.occlusion && full.plan.effects.occlusion);
    let d = max_rel_diff(&skip.solution.radiosity, &full.solution.radiosity);
    println!("occlusion skip vs full: {d:.2e}");
    assert!(d < 1e-3, "{d}");
}

/// Two facing grey squares with a blocker between: occluded, grey.
fn grey_blocked() -> SceneSpec {
    scenes::blocked_parallel_squares(1.0, 0.5)
}

#[test]
fn the_colour_skip_gives_the_same_radiosity_as_three_channels() {
    let p = [
        ("element_size", "0.1"),
        ("resolution", "64"),
        ("tolerance", "1e-6"),
    ];
    for extra in [None, Some(("form_factors", "true"))] {
        let mut q = p.to_vec();
        q.extend(extra);
        let (_, skip) = solve_spec(&grey_blocked(), &with_force(&q, false));
        let (_, full) = solve_spec(&grey_blocked(), &with_force(&q, true));
        assert!(!skip.plan.effects.colour && full.plan.effects.colour);
        assert!(skip.plan.effects.occlusion);
        // Same arithmetic on channel 0, copied: identical to the last bit.
        assert_eq!(
            skip.solution.radiosity, full.solution.radiosity,
            "{extra:?}"
        );
        assert_eq!(
            skip.solution.irradiance, full.solution.irradiance,
            "{extra:?}"
        );
    }
}

#[test]
fn the_interreflection_skip_shoots_each_source_once() {
    let p = [
        ("element_size", "0.1"),
        ("patch_size", "0.2"),
        ("resolution", "64"),
        ("tolerance", "1e-9"),
    ];
    let (scene, skip) = solve_spec(&scenes::lamp_over_black_floor(), &with_force(&p, false));
    let (_, full) = solve_spec(&scenes::lamp_over_black_floor(), &with_force(&p, true));
    assert!(!skip.plan.effects.interreflection && full.plan.effects.interreflection);
    assert_eq!(skip.solution.radiosity, full.solution.radiosity);
    let d = max_rel_diff(&skip.solution.irradiance, &full.solution.irradiance);
    assert!(d < 1e-9, "{d}");
    // Each lamp patch shot once, whatever the tolerance; the floor has light but no radiosity.
    let lamp_patches = skip.mesh.patches.iter().filter(|pt| {
        let t = &scene.triangles[pt.triangle as usize];
        scene.material_of(t).is_emitter()
    });
    assert_eq!(skip.solution.shots, lamp_patches.count() as u64);
    let (_, loose) = solve_spec(
        &scenes::lamp_over_black_floor(),
        &[
            ("element_size", "0.1"),
            ("patch_size", "0.2"),
            ("tolerance", "0.5"),
        ],
    );
    assert_eq!(
        loose.solution.shots, skip.solution.shots,
        "the tolerance does not cut it short"
    );
    let floor = common::node_mean(&scene, &skip, "floor");
    assert_eq!(floor, [0.0; 3]);
}

#[test]
fn no_light_means_nothing_to_solve() {
    let (_, s) = solve_spec(&scenes::closed_cube(0.5, 0.0), &[("element_size", "0.5")]);
    assert_eq!(s.solution.stop, Some(StopReason::NoLight));
    assert!(s.plan.no_light());
    assert!(s.plan.notes.iter().any(|n| n.contains("nothing to solve")));
    assert_eq!(s.solution.shots, 0);
}

#[test]
fn double_sided_only_where_the_material_asks() {
    let scene = load(&scenes::blocked_parallel_squares(1.0, 0.5).to_glb()).unwrap();
    let mesh = hemibake::mesh::subdivide(
        &scene,
        &hemibake::mesh::MeshParams::resolve(Some(0.25), None, 1.0).unwrap(),
    )
    .unwrap();
    for e in &mesh.elements {
        let double = scene
            .material_of(&scene.triangles[e.triangle as usize])
            .double_sided;
        assert_eq!(e.twin.is_some(), double);
    }
    assert!(hemibake::plan::analyse(&scene, false).effects.double_sided);
    let cornell = load(&scenes::cornell_box().to_glb()).unwrap();
    assert!(
        !hemibake::plan::analyse(&cornell, false)
            .effects
            .double_sided
    );
}

/// The test scenes' plans, as `inspect` prints them.
#[test]
fn inspect_prints_the_expected_plans() {
    let cases: [(&str, SceneSpec, [bool; 5]); 5] = [
        // area_emitters, punctual, interreflection, colour, occlusion
        (
            "cornell",
            scenes::cornell_box(),
            [true, false, true, true, true],
        ),
        (
            "cube",
            scenes::closed_cube(0.5, 1.0),
            [true, false, true, false, false],
        ),
        (
            "parallel",
            scenes::parallel_squares(1.0),
            [true, false, true, false, false],
        ),
        (
            "blocked",
            scenes::blocked_parallel_squares(1.0, 0.5),
            [true, false, true, false, true],
        ),
        (
            "black",
            scenes::lamp_over_black_floor(),
            [true, false, false, true, true],
        ),
    ];
    let dir = std::env::temp_dir().join(format!("hemibake-plan-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for (name, spec, want) in cases {
        let path = dir.join(format!("{name}.glb"));
        std::fs::write(&path, spec.to_glb()).unwrap();
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_hemibake"))
            .args(["inspect", "--json"])
            .arg(&path)
            .output()
            .unwrap();
        assert!(out.status.success());
        let report: Value = serde_json::from_slice(&out.stdout).unwrap();
        common::assert_valid(&common::schema_validator("plan"), &report["plan"]);
        let e = &report["plan"]["effects"];
        let got = [
            "area_emitters",
            "punctual_lights",
            "interreflection",
            "colour",
            "occlusion",
        ]
        .map(|k| e[k].as_bool().unwrap());
        assert_eq!(got, want, "{name}: {}", report["plan"]);
        let text = std::process::Command::new(env!("CARGO_BIN_EXE_hemibake"))
            .arg("inspect")
            .arg(&path)
            .output()
            .unwrap();
        let text = String::from_utf8(text.stdout).unwrap();
        for note in report["plan"]["notes"].as_array().unwrap() {
            assert!(text.contains(note.as_str().unwrap()), "{name}: {note}");
        }
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// A white square floor (`size` × `size` at z = 0, facing +z, centred on the origin) with one
/// light of `light` placed by a node with `node` (translation, rotation).
fn lit_floor(size: f64, reflectance: f64, light: Value, node: Value) -> GltfBuilder {
    let mut s = SceneSpec::default();
    let white = s.material("white", [reflectance; 3], [0.0; 3]);
    let h = size / 2.0;
    s.quads(
        "floor",
        &[[[-h, -h, 0.0], [h, -h, 0.0], [h, h, 0.0], [-h, h, 0.0]]],
        white,
        Facing::Toward([0.0, 0.0, 1.0]),
    );
    let mut b = s.builder();
    b.use_extension("KHR_lights_punctual");
    b.json_mut()["extensions"] = json!({"KHR_lights_punctual": {"lights": [light]}});
    let mut node = node;
    node["extensions"] = json!({"KHR_lights_punctual": {"light": 0}});
    let n = b.push("nodes", node);
    b.json_mut()["scenes"][0]["nodes"]
        .as_array_mut()
        .unwrap()
        .push(json!(n));
    b
}

#[test]
fn a_point_light_follows_the_inverse_square_cosine_law() {
    // 100 cd, 1 m above a 4 m floor of reflectance 0.5: E = I h / d³ lux; L = ρ E / π.
    let (i, h) = (100.0, 1.0);
    let b = lit_floor(
        4.0,
        0.5,
        json!({"type": "point", "intensity": i, "color": [1.0, 1.0, 1.0]}),
        json!({"name": "bulb", "translation": [0.0, 0.0, h]}),
    );
    let (scene, solved) = solve_glb(
        &b.to_glb(),
        &[("element_size", "0.05"), ("resolution", "64")],
    );
    assert_eq!(scene.lights.len(), 1);
    assert!(solved.plan.effects.punctual_lights && !solved.plan.effects.area_emitters);
    let mut worst: f64 = 0.0;
    for (e, (irr, l)) in solved.mesh.elements.iter().zip(
        solved
            .solution
            .irradiance
            .iter()
            .zip(&solved.solution.radiosity),
    ) {
        let d = e.centroid - DVec3::new(0.0, 0.0, h);
        let want = i * h / d.length().powi(3);
        worst = worst.max((irr[0] - want).abs() / want);
        assert!((l[0] - 0.5 * irr[0] / std::f64::consts::PI).abs() <= 1e-12 * l[0].max(1e-300));
    }
    println!("point light: worst relative irradiance error {worst:.2e}");
    assert!(worst < 0.01, "{worst}");
}

#[test]
fn a_directional_light_gives_e_cos_theta_and_casts_shadows() {
    // 1000 lux at 60° from the normal: E = 500 lux everywhere unshadowed.
    let angle = std::f64::consts::FRAC_PI_3;
    // The light shines along the node's −Z; rotate −Z about +X by −60°: (0, sin, −cos)…
    // the quaternion (x, y, z, w) for a rotation of θ about X is (sin θ/2, 0, 0, cos θ/2).
    let q = [(-angle / 2.0).sin(), 0.0, 0.0, (-angle / 2.0).cos()];
    let b = lit_floor(
        2.0,
        0.0,
        json!({"type": "directional", "intensity": 1000.0}),
        json!({"rotation": q}),
    );
    let (scene, solved) = solve_glb(&b.to_glb(), &[("element_size", "0.1")]);
    let dir = scene.lights[0].direction;
    assert!((dir.z + angle.cos()).abs() < 1e-12, "{dir}");
    for irr in &solved.solution.irradiance {
        assert!((irr[0] - 1000.0 * angle.cos()).abs() < 1e-9, "{irr:?}");
    }
    assert_eq!(solved.solution.stop, Some(StopReason::Converged));
    // A roof above half the floor shadows it.
    let mut s = SceneSpec::default();
    let m = s.material("white", [0.5; 3], [0.0; 3]);
    s.quads(
        "floor",
        &[[
            [-1.0, -1.0, 0.0],
            [1.0, -1.0, 0.0],
            [1.0, 1.0, 0.0],
            [-1.0, 1.0, 0.0],
        ]],
        m,
        Facing::Toward([0.0, 0.0, 1.0]),
    );
    s.quads(
        "roof",
        &[[
            [-5.0, -5.0, 0.5],
            [0.0, -5.0, 0.5],
            [0.0, 5.0, 0.5],
            [-5.0, 5.0, 0.5],
        ]],
        m,
        Facing::Toward([0.0, 0.0, 0.0]),
    );
    let mut b = s.builder();
    b.use_extension("KHR_lights_punctual");
    b.json_mut()["extensions"] =
        json!({"KHR_lights_punctual": {"lights": [{"type": "directional", "intensity": 1000.0}]}});
    let n = b.push(
        "nodes",
        json!({"extensions": {"KHR_lights_punctual": {"light": 0}}}),
    );
    b.json_mut()["scenes"][0]["nodes"]
        .as_array_mut()
        .unwrap()
        .push(json!(n));
    let (scene, solved) = solve_glb(&b.to_glb(), &[("element_size", "0.1")]);
    assert!(solved.plan.effects.occlusion);
    for (e, irr) in solved.mesh.elements.iter().zip(&solved.solution.irradiance) {
        let node = &scene.surfaces[scene.triangles[e.triangle as usize].surface as usize].node_name;
        if node == "floor" {
            let direct = if e.centroid.x < 0.0 { 0.0 } else { 1000.0 };
            // What the roof's underside reflects adds to the shadowed half only a little.
            assert!((irr[0] - direct).abs() < 0.05 * 1000.0, "{e:?}: {irr:?}");
        }
    }
}

#[test]
fn a_spot_lights_its_cone_and_nothing_beyond() {
    // Pointing straight down from 1 m: inner 20°, outer 30°.
    let (inner, outer) = (20f64.to_radians(), 30f64.to_radians());
    // No rotation: a light shines along its node's −Z, which is already straight down.
    let down = [0.0, 0.0, 0.0, 1.0];
    let b = lit_floor(
        3.0,
        0.0,
        json!({"type": "spot", "intensity": 50.0, "spot": {"innerConeAngle": inner, "outerConeAngle": outer}}),
        json!({"translation": [0.0, 0.0, 1.0], "rotation": down}),
    );
    let (_, solved) = solve_glb(&b.to_glb(), &[("element_size", "0.03")]);
    let (mut inside, mut beyond) = (0, 0);
    for (e, irr) in solved.mesh.elements.iter().zip(&solved.solution.irradiance) {
        let r = (e.centroid.x.powi(2) + e.centroid.y.powi(2)).sqrt();
        let phi = r.atan2(1.0);
        let point = 50.0 / (1.0 + r * r).powf(1.5);
        if phi < inner - 0.01 {
            inside += 1;
            assert!(
                (irr[0] - point).abs() < 0.01 * point,
                "φ = {phi}: {} vs {point}",
                irr[0]
            );
        } else if phi > outer {
            beyond += 1;
            assert_eq!(irr[0], 0.0, "φ = {phi}");
        } else {
            assert!(irr[0] <= point * 1.01);
        }
    }
    assert!(inside > 50 && beyond > 50, "{inside} {beyond}");
}

#[test]
fn bad_lights_are_refused_naming_them() {
    for (light, want) in [
        (
            json!({"type": "point", "intensity": -1.0}),
            "intensity = -1",
        ),
        (json!({"type": "point", "range": 0.0}), "range = 0"),
        (
            json!({"type": "spot", "spot": {"innerConeAngle": 0.5, "outerConeAngle": 0.4}}),
            "cone",
        ),
    ] {
        let b = lit_floor(1.0, 0.5, light, json!({}));
        let e = load(&b.to_glb())
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(
            e.contains("KHR_lights_punctual.lights[0]") && e.contains(want),
            "{e}"
        );
    }
}
