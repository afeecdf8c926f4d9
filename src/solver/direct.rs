//! Direct light from `KHR_lights_punctual` lights: the illuminance each element's front
//! receives, with exact point-to-point visibility through the BSP tree (shadow segments from
//! the light to points on the element's faces).
//!
//! Conventions of the extension: point and spot intensity is luminous intensity (candela),
//! so an unoccluded element at distance `d` receives `E = I cos θ / d²` lux; a directional
//! light's intensity is the illuminance (lux) on a surface facing it, `E = I cos θ`. With a
//! `range`, the extension's recommended window `clamp(1 − (d / range)⁴, 0, 1)` multiplies
//! the inverse square. A spot's angular falloff is the extension's: with
//! `s = 1 / max(0.001, cos inner − cos outer)` and `o = −cos outer · s`,
//! `a = clamp(cos φ · s + o, 0, 1)²` for the angle `φ` from the spot's axis.
//!
//! A point or spot light's `cos θ / d²` is averaged over the element exactly: it is the
//! solid angle the element subtends at the light over its area (Van Oosterom and Strackee's
//! formula), so elements close to a light are right however large; the spot falloff and the
//! range window are taken at each face's centre. Visibility is fractional: the lit share of
//! each face, from shadow segments to up to 16 points spread over it (see
//! [`SHADOW_SAMPLES_PER_EDGE`]).

use glam::DVec3;
use rayon::prelude::*;

use super::samples::sample_points;
use crate::geometry::longest_edge;
use crate::mesh::Mesh;
use crate::scene::{Light, LightKind, Scene};
use crate::visibility::VisScene;

/// The solid angle of the triangle `v` seen from `x`, positive when `x` is in front of it
/// (on the side its counter-clockwise winding faces).
pub fn solid_angle(x: DVec3, v: [DVec3; 3]) -> f64 {
    let [a, b, c] = v.map(|p| p - x);
    let (la, lb, lc) = (a.length(), b.length(), c.length());
    let triple = a.dot(b.cross(c));
    let den = la * lb * lc + a.dot(b) * lc + a.dot(c) * lb + b.dot(c) * la;
    // x in front makes the triple product negative (the corners turn clockwise seen from x).
    2.0 * (-triple).atan2(den)
}

/// The extension's angular falloff of a spot light at angle `cos_phi` from its axis.
pub fn spot_falloff(cos_phi: f64, inner: f64, outer: f64) -> f64 {
    let scale = 1.0 / (inner.cos() - outer.cos()).max(0.001);
    let offset = -outer.cos() * scale;
    let a = (cos_phi * scale + offset).clamp(0.0, 1.0);
    a * a
}

/// The extension's range window at distance `d`.
pub fn range_window(d: f64, range: Option<f64>) -> f64 {
    match range {
        None => 1.0,
        Some(r) => (1.0 - (d / r).powi(4)).clamp(0.0, 1.0),
    }
}

/// `Σ_l intensity_l × factor_l` per element, from [`light_factors`] (element-major, one per
/// light): the direct illuminance, for these lights' intensities.
pub fn irradiance_from(lights: &[Light], factors: &[f64], elements: usize) -> Vec<[f64; 3]> {
    if lights.is_empty() {
        return vec![[0.0; 3]; elements];
    }
    factors
        .chunks(lights.len())
        .map(|g| {
            let mut sum = [0.0; 3];
            for (light, &g) in lights.iter().zip(g) {
                if g > 0.0 {
                    for c in 0..3 {
                        sum[c] += light.intensity[c] * g;
                    }
                }
            }
            sum
        })
        .collect()
}

/// Each light's geometric factor at each element, shadows included (`E = intensity ×
/// factor`), element-major: `factors[i × lights + l]`; empty without lights. Runs on the
/// current rayon pool. `polygons` is each element's span of polygons in `vis`
/// ([`VisScene::element_spans`]).
pub fn light_factors(
    scene: &Scene,
    mesh: &Mesh,
    vis: &VisScene,
    polygons: &[(u32, u32)],
) -> Vec<f64> {
    let n = mesh.elements.len();
    if scene.lights.is_empty() {
        return Vec::new();
    }
    // Far enough that a directional light's shadow segment leaves the scene.
    let bounds = scene.bounds();
    let far = 4.0 * bounds.diagonal().max(f64::MIN_POSITIVE);
    let spacing = match mesh.params.element_size {
        s if s > 0.0 => s / SHADOW_SAMPLES_PER_EDGE as f64,
        _ => f64::INFINITY,
    };
    let mut factors = vec![0.0; n * scene.lights.len()];
    factors
        .par_chunks_mut(scene.lights.len())
        .enumerate()
        .for_each_init(
            || (Vec::new(), Vec::new()),
            |(stack, points), (i, out)| {
                let e = &mesh.elements[i];
                for (light, slot) in scene.lights.iter().zip(out) {
                    let mut g = 0.0;
                    for f in e.faces() {
                        let face = &mesh.faces[f];
                        let corners = mesh.face_corners(f);
                        let Some((gf, from)) =
                            geometry(light, face.centroid, face.normal, corners, face.area, far)
                        else {
                            continue;
                        };
                        // The lit fraction of the face, from shadow segments to points spread
                        // over it; a segment ends on the face, so the face itself never blocks
                        // it, and the element's own polygons are skipped against rounding
                        // (an element lies within a 26° cone: it cannot shade itself).
                        let side = ((longest_edge(&corners) / spacing).ceil() as usize)
                            .clamp(1, SHADOW_SAMPLES_PER_EDGE);
                        sample_points(&corners, side, points);
                        let (lo, count) = polygons[i];
                        let lit = points
                            .iter()
                            .filter(|&&x| {
                                let from = match light.kind {
                                    LightKind::Directional => x + (from - face.centroid),
                                    _ => from,
                                };
                                !vis.bsp.segment_blocked(
                                    from - vis.centre,
                                    x - vis.centre,
                                    |s| s >= lo && s - lo < count,
                                    stack,
                                )
                            })
                            .count();
                        g += gf * face.area / e.area * lit as f64 / points.len() as f64;
                    }
                    *slot = g;
                }
            },
        );
    factors
}

/// Shadow segments per face edge: up to 4 × 4 = 16 per element-sized face, spaced an
/// element size / 4 apart (a face smaller than that gets one, at its centroid; clustered
/// faces are that small). Tying the spacing to the element size, not to the face, makes a
/// shadow's edge land the same way however finely the input is tessellated.
const SHADOW_SAMPLES_PER_EDGE: usize = 4;

/// The light's geometric factor at the element (`E = intensity × factor`) and the point its
/// shadow segment starts from; `None` when the element's front cannot receive it.
fn geometry(
    light: &Light,
    centroid: DVec3,
    normal: DVec3,
    corners: [DVec3; 3],
    area: f64,
    far: f64,
) -> Option<(f64, DVec3)> {
    match light.kind {
        LightKind::Directional => {
            let toward = -light.direction;
            let cos = normal.dot(toward);
            (cos > 0.0).then(|| (cos, centroid + toward * far))
        }
        LightKind::Point | LightKind::Spot { .. } => {
            let d = centroid - light.position;
            let dist = d.length();
            // `is_nan` too: a NaN distance or mean must not light anything.
            if dist.is_nan() || dist <= 0.0 || area <= 0.0 {
                return None;
            }
            let mean = solid_angle(light.position, corners) / area;
            if mean.is_nan() || mean <= 0.0 {
                return None;
            }
            let falloff = match light.kind {
                LightKind::Spot {
                    inner_cone_angle,
                    outer_cone_angle,
                } => spot_falloff(
                    light.direction.dot(d / dist),
                    inner_cone_angle,
                    outer_cone_angle,
                ),
                _ => 1.0,
            };
            let g = mean * falloff * range_window(dist, light.range);
            (g > 0.0).then_some((g, light.position))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_small_triangle_subtends_its_projected_area_over_d_squared() {
        let h = 10.0;
        let t = [
            DVec3::new(0.0, 0.0, 0.0),
            DVec3::new(0.01, 0.0, 0.0),
            DVec3::new(0.0, 0.01, 0.0),
        ];
        let above = solid_angle(DVec3::new(0.0, 0.0, h), t);
        let want = 0.5e-4 / (h * h);
        assert!((above - want).abs() < 1e-6 * want, "{above} vs {want}");
        assert!(solid_angle(DVec3::new(0.0, 0.0, -h), t) < 0.0);
    }

    #[test]
    fn a_hemisphere_of_triangles_subtends_two_pi() {
        // The big triangle's plane seen from just above its centre: almost a hemisphere.
        let t = [
            DVec3::new(-1e6, -1e6, 0.0),
            DVec3::new(2e6, -1e6, 0.0),
            DVec3::new(-1e6, 2e6, 0.0),
        ];
        let w = solid_angle(DVec3::new(0.0, 0.0, 1e-3), t);
        assert!((w - 2.0 * std::f64::consts::PI).abs() < 1e-6, "{w}");
    }

    #[test]
    fn spot_falloff_follows_the_cone() {
        let (inner, outer) = (0.3, 0.5);
        assert_eq!(spot_falloff(1.0, inner, outer), 1.0);
        assert_eq!(spot_falloff((0.29f64).cos(), inner, outer), 1.0);
        assert_eq!(spot_falloff((0.51f64).cos(), inner, outer), 0.0);
        let mid = spot_falloff((0.4f64).cos(), inner, outer);
        assert!(mid > 0.0 && mid < 1.0);
        assert_eq!(range_window(2.0, Some(2.0)), 0.0);
        assert_eq!(range_window(1.0, None), 1.0);
    }
}
