//! The Cornell box.
//!
//! Geometry: the measured data published by the Cornell University Program of Computer
//! Graphics ("Cornell Box Data"), in millimetres, converted here to metres. Colours: the RGB
//! reflectances that common renderer test scenes (pbrt, Mitsuba) derive from the published
//! spectral data — white (0.725, 0.71, 0.68), red (0.63, 0.065, 0.05), green (0.14, 0.45,
//! 0.091); the light's radiance (17, 12, 4) comes from the same scenes.
//!
//! One change: the published ceiling is a full quad with the light lying on it (coplanar,
//! overlapping). Here the ceiling is cut into the eight rectangles around the light, so the
//! light fills a hole instead of z-fighting with the ceiling, and every piece shares whole
//! edges with its neighbours.

use super::spec::{Facing, SceneSpec};

const WHITE: [f64; 3] = [0.725, 0.71, 0.68];
const RED: [f64; 3] = [0.63, 0.065, 0.05];
const GREEN: [f64; 3] = [0.14, 0.45, 0.091];
const LIGHT_REFLECTANCE: [f64; 3] = [0.78, 0.78, 0.78];
const LIGHT_RADIANCE: [f64; 3] = [17.0, 12.0, 4.0];

/// Ceiling height and the light's extent in x and z (mm).
const H: f64 = 548.8;
const LIGHT_X: [f64; 2] = [213.0, 343.0];
const LIGHT_Z: [f64; 2] = [227.0, 332.0];

/// The Cornell box in metres: nodes `floor`, `ceiling`, `light`, `back_wall`, `left_wall`
/// (red), `right_wall` (green), `short_block`, `tall_block`; open at the front (z = 0).
pub fn cornell_box() -> SceneSpec {
    let mut s = SceneSpec::default();
    let white = s.material("white", WHITE, [0.0; 3]);
    let red = s.material("red", RED, [0.0; 3]);
    let green = s.material("green", GREEN, [0.0; 3]);
    let light = s.material("light", LIGHT_REFLECTANCE, LIGHT_RADIANCE);
    let inside = Facing::Toward([278.0, 274.4, 279.6]);
    let floor = [
        [552.8, 0.0, 0.0],
        [0.0, 0.0, 0.0],
        [0.0, 0.0, 559.2],
        [549.6, 0.0, 559.2],
    ];
    s.quads("floor", &[floor], white, inside);
    s.quads("ceiling", &ceiling_around_light(), white, inside);
    let [x0, x1] = LIGHT_X;
    let [z0, z1] = LIGHT_Z;
    s.quads(
        "light",
        &[[[x1, H, z0], [x1, H, z1], [x0, H, z1], [x0, H, z0]]],
        light,
        inside,
    );
    let back = [
        [549.6, 0.0, 559.2],
        [0.0, 0.0, 559.2],
        [0.0, H, 559.2],
        [556.0, H, 559.2],
    ];
    s.quads("back_wall", &[back], white, inside);
    let left = [
        [552.8, 0.0, 0.0],
        [549.6, 0.0, 559.2],
        [556.0, H, 559.2],
        [556.0, H, 0.0],
    ];
    s.quads("left_wall", &[left], red, inside);
    let right = [
        [0.0, 0.0, 559.2],
        [0.0, 0.0, 0.0],
        [0.0, H, 0.0],
        [0.0, H, 559.2],
    ];
    s.quads("right_wall", &[right], green, inside);
    let short = [[130.0, 65.0], [82.0, 225.0], [240.0, 272.0], [290.0, 114.0]];
    s.quads(
        "short_block",
        &block(short, 165.0),
        white,
        Facing::AwayFrom([186.0, 82.5, 169.0]),
    );
    let tall = [
        [423.0, 247.0],
        [265.0, 296.0],
        [314.0, 456.0],
        [472.0, 406.0],
    ];
    s.quads(
        "tall_block",
        &block(tall, 330.0),
        white,
        Facing::AwayFrom([368.5, 165.0, 351.25]),
    );
    s.scaled(0.001)
}

/// The ceiling as the 3 × 3 grid of rectangles split at the light's edges, less the middle.
fn ceiling_around_light() -> Vec<[[f64; 3]; 4]> {
    let xs = [0.0, LIGHT_X[0], LIGHT_X[1], 556.0];
    let zs = [0.0, LIGHT_Z[0], LIGHT_Z[1], 559.2];
    let mut quads = Vec::new();
    for i in 0..3 {
        for j in 0..3 {
            if (i, j) != (1, 1) {
                let (a, b, c, d) = (xs[i], xs[i + 1], zs[j], zs[j + 1]);
                quads.push([[a, H, c], [b, H, c], [b, H, d], [a, H, d]]);
            }
        }
    }
    quads
}

/// A block standing on the floor: its top (corners in x, z at `height`) and four sides.
fn block(top: [[f64; 2]; 4], height: f64) -> Vec<[[f64; 3]; 4]> {
    let up = top.map(|[x, z]| [x, height, z]);
    let down = top.map(|[x, z]| [x, 0.0, z]);
    let mut quads = vec![up];
    for i in 0..4 {
        let j = (i + 1) % 4;
        quads.push([down[i], up[i], up[j], down[j]]);
    }
    quads
}

/// The Cornell box closed at the front by a white wall (node `front_wall`), so that every
/// row of its form factors sums to 1.
pub fn closed_cornell_box() -> SceneSpec {
    let mut s = cornell_box();
    let white = 0;
    let front = [
        [552.8, 0.0, 0.0],
        [0.0, 0.0, 0.0],
        [0.0, H, 0.0],
        [556.0, H, 0.0],
    ];
    s.quads(
        "front_wall",
        &[front.map(|p| p.map(|c| c * 0.001))],
        white,
        Facing::Toward([0.278, 0.2744, 0.2796]),
    );
    s
}

/// [`closed_cornell_box`] with every face cut into `grid × grid` quads (the heat-transfer
/// comparison case at 16: 4,112 quads). The ceiling is one face of the room cut around the
/// light: its pieces, and the light, share the cells of the whole ceiling (rounded per piece).
pub fn closed_cornell_box_gridded(grid: usize) -> SceneSpec {
    let cell = 0.556 / grid as f64;
    closed_cornell_box().gridded(|name, q| {
        if name == "ceiling" || name == "light" {
            let along = |a: glam::DVec3, b: glam::DVec3| ((b - a).length() / cell).round() as usize;
            (along(q[0], q[1]), along(q[0], q[3]))
        } else {
            (grid, grid)
        }
    })
}

/// Whether a point lies under one of the Cornell box's blocks (inside a block's top seen from
/// above, edges included): the floor there is inside a solid.
pub fn under_blocks(scene: &crate::scene::Scene) -> impl Fn(glam::DVec3) -> bool {
    use glam::DVec3;
    let tops: Vec<[DVec3; 3]> = scene
        .triangles
        .iter()
        .filter(|t| {
            let [a, b, c] = t.vertices;
            scene.surfaces[t.surface as usize]
                .node_name
                .ends_with("_block")
                && (b - a).cross(c - a).normalize().y > 0.99
        })
        .map(|t| t.vertices)
        .collect();
    move |p: DVec3| {
        tops.iter().any(|&[a, b, c]| {
            let side = |u: DVec3, v: DVec3| (v.x - u.x) * (p.z - u.z) - (v.z - u.z) * (p.x - u.x);
            let s = [side(a, b), side(b, c), side(c, a)];
            s.iter().all(|&x| x >= 0.0) || s.iter().all(|&x| x <= 0.0)
        })
    }
}

/// The Cornell box's floor runs on under the blocks, which have no bottom: a floor element
/// whose centre is under a block sees only the blocks' insides, back faces that absorb and
/// count for nothing. This is the area fraction of such elements among the floor's (node
/// `floor`), so that the floor's row of form factors sums to 1 less it, every other row of
/// the closed box to 1.
pub fn floor_fraction_under_blocks(scene: &crate::scene::Scene, mesh: &crate::mesh::Mesh) -> f64 {
    let node = |surface: u32| scene.surfaces[surface as usize].node_name.as_str();
    let under = under_blocks(scene);
    let (mut hidden, mut floor) = (0.0, 0.0);
    for e in &mesh.elements {
        if node(scene.triangles[e.triangle as usize].surface) == "floor" {
            floor += e.area;
            if under(e.centroid) {
                hidden += e.area;
            }
        }
    }
    if floor > 0.0 {
        hidden / floor
    } else {
        0.0
    }
}
