//! The solve plan: which effects a scene calls for, each with a one-line reason, so that a
//! scene costs what its light transport needs. `force_full` keeps every effect on (for
//! checking that a skip changes nothing).

use glam::DVec3;
use serde::Serialize;

use crate::scene::{LightKind, Scene};

/// Above this many triangles the occlusion test (every triangle against every plane) is not
/// attempted and occlusion is assumed: it would cost more than it can save.
const MAX_TRIANGLES_FOR_CONVEXITY: usize = 20_000;

/// Whether each effect is simulated (API.md's `plan.effects`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, serde::Deserialize)]
pub struct Effects {
    /// Emissive materials light the scene.
    pub area_emitters: bool,
    /// `KHR_lights_punctual` lights light the scene.
    pub punctual_lights: bool,
    /// Light bounces between surfaces (some reflectance is above 0).
    pub interreflection: bool,
    /// Three colour channels are solved; `false`: one grey channel, copied to three.
    pub colour: bool,
    /// Surfaces can hide each other; `false`: no visibility structure, no visibility tests.
    pub occlusion: bool,
    /// Some material is double-sided, so those surfaces receive on both faces.
    pub double_sided: bool,
}

/// The plan of one solve.
#[derive(Clone, Debug, PartialEq, Serialize, serde::Deserialize)]
pub struct Plan {
    pub effects: Effects,
    /// One line per effect: why it is or is not simulated.
    pub notes: Vec<String>,
}

impl Plan {
    /// Nothing lights the scene: the solve returns zero radiosity at once.
    pub fn no_light(&self) -> bool {
        !self.effects.area_emitters && !self.effects.punctual_lights
    }
}

fn grey(c: [f64; 3]) -> bool {
    c[0] == c[1] && c[1] == c[2]
}

/// Analyses `scene`; with `force_full` every skip is off.
pub fn analyse(scene: &Scene, force_full: bool) -> Plan {
    let used: Vec<bool> = {
        let mut used = vec![false; scene.materials.len()];
        for t in &scene.triangles {
            used[scene.surfaces[t.surface as usize].material] = true;
        }
        used
    };
    let materials: Vec<_> = scene
        .materials
        .iter()
        .zip(&used)
        .filter(|(_, &u)| u)
        .map(|(m, _)| m)
        .collect();
    let mut notes = Vec::new();
    let area_emitters = materials.iter().any(|m| m.is_emitter());
    notes.push(if area_emitters {
        let n = materials.iter().filter(|m| m.is_emitter()).count();
        format!("area_emitters: {n} emissive material(s) light the scene")
    } else {
        "area_emitters: no material emits".to_string()
    });
    let punctual_lights = scene
        .lights
        .iter()
        .any(|l| l.intensity.iter().any(|&i| i > 0.0));
    notes.push(if punctual_lights {
        format!(
            "punctual_lights: {} KHR_lights_punctual light(s), shot from their positions",
            scene.lights.len()
        )
    } else if scene.lights.is_empty() {
        "punctual_lights: the scene has none".to_string()
    } else {
        "punctual_lights: every light has zero intensity".to_string()
    });
    if !area_emitters && !punctual_lights {
        notes.push("nothing emits: zero radiosity everywhere, nothing to solve".to_string());
    }

    let reflects = materials
        .iter()
        .any(|m| m.reflectance.iter().any(|&r| r > 0.0));
    let interreflection = reflects || force_full;
    notes.push(match (reflects, force_full) {
        (true, _) => "interreflection: some surfaces reflect light".to_string(),
        (false, true) => "interreflection: forced (every reflectance is 0)".to_string(),
        (false, false) => {
            "interreflection: every reflectance is 0, so direct light only: each source shoots \
             once"
                .to_string()
        }
    });

    if materials
        .iter()
        .any(|m| m.reflectance.iter().any(|&r| r >= 1.0))
    {
        notes.push(
            "interreflection: a material reflects everything (reflectance 1 in a channel):              a room of it absorbs nothing and cannot converge, so the solve stops at max_shots,              the time limit or the shot cap, and says so"
                .to_string(),
        );
    }
    let textures_grey = |m: &crate::scene::Material| {
        m.maps
            .as_deref()
            .is_none_or(|maps| maps.refs().all(|r| scene.textures[r.texture].grey))
    };
    let colors_grey = scene
        .shading
        .colors
        .iter()
        .all(|c| c[0] == c[1] && c[1] == c[2]);
    let all_grey = materials
        .iter()
        .all(|m| grey(m.reflectance) && grey(m.emission) && textures_grey(m))
        && colors_grey
        && scene.lights.iter().all(|l| grey(l.intensity));
    let colour = !all_grey || force_full;
    notes.push(match (all_grey, force_full) {
        (false, _) => "colour: reflectances or emissions differ between channels".to_string(),
        (true, true) => "colour: forced (every material and light is grey)".to_string(),
        (true, false) => {
            "colour: every material and light is grey, so one channel is solved and copied to \
             three"
                .to_string()
        }
    });

    let (hidden, why) = can_hide(scene);
    let occlusion = hidden || force_full;
    notes.push(match (hidden, force_full) {
        (true, _) => format!("occlusion: {why}"),
        (false, true) => format!("occlusion: forced ({why})"),
        (false, false) => format!(
            "occlusion: {why}, so no visibility structure and no visibility tests (with the \
             default analytic transfer, shots are closed forms)"
        ),
    });

    let double = scene
        .materials
        .iter()
        .zip(&used)
        .filter(|(m, &u)| u && m.double_sided)
        .count();
    notes.push(if double > 0 {
        format!(
            "double_sided: {double} material(s) ask for it; those surfaces receive on both faces"
        )
    } else {
        "double_sided: no material asks for it; every surface receives on its front only".into()
    });
    Plan {
        effects: Effects {
            area_emitters,
            punctual_lights,
            interreflection,
            colour,
            occlusion,
            double_sided: double > 0,
        },
        notes,
    }
}

/// Whether some surface can hide another from a third, and why (or why not). No surface can
/// when every triangle lies on the front side (or in the plane) of every other triangle, on
/// both sides for double-sided ones, and every point or spot light is in front of every
/// plane: the surfaces then bound one convex region, inside which no segment between two
/// surface points (or from a light) crosses a third surface.
fn can_hide(scene: &Scene) -> (bool, String) {
    let n = scene.triangles.len();
    if n > MAX_TRIANGLES_FOR_CONVEXITY {
        return (
            true,
            format!("{n} triangles: more than {MAX_TRIANGLES_FOR_CONVEXITY}, not tested, assumed"),
        );
    }
    if scene
        .lights
        .iter()
        .any(|l| l.kind == LightKind::Directional)
    {
        return (
            true,
            "a directional light shines from outside the scene".to_string(),
        );
    }
    // Points within this distance of a plane count as in it: f64 rounding of world
    // coordinates composed from node transforms, relative to the scene's size.
    let eps = 1e-9 * scene.bounds().diagonal().max(f64::MIN_POSITIVE);
    let planes: Vec<(DVec3, f64, bool)> = scene
        .triangles
        .iter()
        .map(|t| {
            let [a, b, c] = t.vertices;
            let normal = (b - a).cross(c - a).normalize_or_zero();
            let double = scene.material_of(t).double_sided;
            (normal, normal.dot(a), double)
        })
        .collect();
    for (i, &(normal, offset, double)) in planes.iter().enumerate() {
        let behind = |p: DVec3| normal.dot(p) - offset < -eps;
        let ahead = |p: DVec3| normal.dot(p) - offset > eps;
        for (j, t) in scene.triangles.iter().enumerate() {
            if i == j {
                continue;
            }
            if t.vertices
                .iter()
                .any(|&p| behind(p) || (double && ahead(p)))
            {
                let name =
                    |k: usize| &scene.surfaces[scene.triangles[k].surface as usize].node_name;
                return (
                    true,
                    format!(
                        "surfaces can hide each other ({} is not wholly in front of {})",
                        name(j),
                        name(i)
                    ),
                );
            }
        }
        for l in &scene.lights {
            if behind(l.position) {
                return (true, "a light is behind a surface".to_string());
            }
        }
    }
    (
        false,
        "no surface can hide another (they bound one convex region)".to_string(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{import, ImportLimits};
    use crate::scenes;

    fn plan_of(spec: &scenes::SceneSpec) -> Plan {
        analyse(
            &import(&spec.to_glb(), &ImportLimits::default()).unwrap(),
            false,
        )
    }

    #[test]
    fn the_closed_cube_needs_no_visibility_and_one_channel() {
        let p = plan_of(&scenes::closed_cube(0.5, 1.0));
        assert!(!p.effects.occlusion && !p.effects.colour && p.effects.interreflection);
        assert!(p.effects.area_emitters && !p.effects.punctual_lights);
        assert_eq!(p.notes.len(), 6);
    }

    #[test]
    fn the_cornell_box_needs_everything_but_punctual_lights() {
        let p = plan_of(&scenes::cornell_box());
        let e = p.effects;
        assert!(e.occlusion && e.colour && e.interreflection && e.area_emitters);
        assert!(!e.punctual_lights && !e.double_sided);
        assert!(p
            .notes
            .iter()
            .any(|n| n.starts_with("occlusion: surfaces can hide")));
    }

    #[test]
    fn force_full_keeps_every_effect() {
        let scene = import(
            &scenes::closed_cube(0.5, 1.0).to_glb(),
            &ImportLimits::default(),
        )
        .unwrap();
        let p = analyse(&scene, true);
        assert!(p.effects.occlusion && p.effects.colour && p.effects.interreflection);
        assert!(p.notes.iter().any(|n| n.contains("forced")));
    }
}
