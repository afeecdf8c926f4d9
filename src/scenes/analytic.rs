//! Configurations with closed-form configuration factors (Howell, "A Catalog of Radiation
//! Heat Transfer Configuration Factors"): each surface is its own node, so form factors can
//! be aggregated per surface and compared with the formula.

use super::spec::{Facing, SceneSpec};

const GREY: [f64; 3] = [0.5; 3];

fn unit_square_at(z: f64) -> [[f64; 3]; 4] {
    [[0.0, 0.0, z], [1.0, 0.0, z], [1.0, 1.0, z], [0.0, 1.0, z]]
}

/// A scene holding the unit `source` square in z = 0, emitting 1 and facing `toward`, and a
/// non-emitting grey material for the rest; returns the scene and that material.
fn with_source(toward: [f64; 3]) -> (SceneSpec, usize) {
    let mut s = SceneSpec::default();
    let source = s.material("source", GREY, [1.0; 3]);
    let grey = s.material("grey", GREY, [0.0; 3]);
    s.quads(
        "source",
        &[unit_square_at(0.0)],
        source,
        Facing::Toward(toward),
    );
    (s, grey)
}

/// Two directly opposed unit squares `d` apart: `source` (z = 0, facing +z, emitting 1) and
/// `receiver` (z = d, facing −z). Both reflect 0.5.
pub fn parallel_squares(d: f64) -> SceneSpec {
    let (mut s, grey) = with_source([0.5, 0.5, d]);
    s.quads(
        "receiver",
        &[unit_square_at(d)],
        grey,
        Facing::Toward([0.5, 0.5, 0.0]),
    );
    s
}

/// Occlusion with a closed form: the unit `source` square (z = 0, facing +z, emitting 1), a
/// `blocker` square of side `side` centred above it at z = d/2 (double-sided), and a centred
/// `receiver` square of side 1 + 2·side at z = d (facing −z), large enough that every ray from
/// the source through the blocker lands on it. So by inclusion–exclusion
/// F(source → receiver) = F_unblocked(source → receiver) − F(source → blocker), two
/// parallel-rectangle factors.
pub fn blocked_parallel_squares(d: f64, side: f64) -> SceneSpec {
    let (mut s, grey) = with_source([0.5, 0.5, d]);
    let (lo, hi) = (-side, 1.0 + side);
    let receiver = [[lo, lo, d], [hi, lo, d], [hi, hi, d], [lo, hi, d]];
    s.quads(
        "receiver",
        &[receiver],
        grey,
        Facing::Toward([0.5, 0.5, 0.0]),
    );
    let blocker = s.material("blocker", GREY, [0.0; 3]);
    s.materials[blocker].double_sided = true;
    let (lo, hi, z) = (0.5 - side / 2.0, 0.5 + side / 2.0, d / 2.0);
    let q = [[lo, lo, z], [hi, lo, z], [hi, hi, z], [lo, hi, z]];
    s.quads("blocker", &[q], blocker, Facing::Toward([0.5, 0.5, 0.0]));
    s
}

/// A small `source` square (side `size`, centred at the origin in z = 0, facing +z) under a
/// coaxial `disk` of radius `r` at height `h` facing down, as a fan of `sides` triangles. From
/// a differential element on the axis, F = r² / (h² + r²) (Howell B-13); the polygon's inscribed
/// area differs from the disk's by about (2π/sides)²/6.
pub fn element_under_disk(size: f64, r: f64, h: f64, sides: usize) -> SceneSpec {
    let mut s = SceneSpec::default();
    let source = s.material("source", GREY, [1.0; 3]);
    let grey = s.material("grey", GREY, [0.0; 3]);
    let k = size / 2.0;
    let q = [[-k, -k, 0.0], [k, -k, 0.0], [k, k, 0.0], [-k, k, 0.0]];
    s.quads("source", &[q], source, Facing::Toward([0.0, 0.0, h]));
    let mut positions = vec![[0.0, 0.0, h]];
    let mut indices = Vec::new();
    for i in 0..sides {
        let t = 2.0 * std::f64::consts::PI * i as f64 / sides as f64;
        positions.push([r * t.cos(), r * t.sin(), h]);
        // Wound clockwise seen from above, so the fan faces down (−z).
        indices.extend([0, 1 + ((i + 1) % sides) as u32, 1 + i as u32]);
    }
    s.triangles("disk", positions, indices, grey);
    s
}

/// Two unit squares at right angles with a common edge: `source` in z = 0 (facing +z,
/// emitting 1) and `receiver` in x = 0 (facing +x).
pub fn perpendicular_squares() -> SceneSpec {
    let (mut s, grey) = with_source([0.5, 0.5, 1.0]);
    let wall = [
        [0.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, 1.0, 1.0],
        [0.0, 0.0, 1.0],
    ];
    s.quads("receiver", &[wall], grey, Facing::Toward([1.0, 0.5, 0.5]));
    s
}

/// The closed unit cube seen from inside: six faces (`x0`, `x1`, `y0`, `y1`, `z0`, `z1`),
/// each reflecting `reflectance` and emitting `emission` (grey). With every face the same, the
/// radiosity is `emission / (1 − reflectance)` everywhere.
pub fn closed_cube(reflectance: f64, emission: f64) -> SceneSpec {
    let mut s = SceneSpec::default();
    let m = s.material("wall", [reflectance; 3], [emission; 3]);
    let inside = Facing::Toward([0.5, 0.5, 0.5]);
    for axis in 0..3 {
        for side in 0..2 {
            let mut q = [[0.0; 3]; 4];
            let corners = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
            for (k, [u, v]) in corners.into_iter().enumerate() {
                q[k][axis] = side as f64;
                q[k][(axis + 1) % 3] = u;
                q[k][(axis + 2) % 3] = v;
            }
            let name = format!("{}{side}", ["x", "y", "z"][axis]);
            s.quads(&name, &[q], m, inside);
        }
    }
    s
}

/// A lamp (`lamp`, z = 1, facing down, emitting (1, 0.5, 0.25)) over a black floor (`floor`,
/// z = 0) with a small black card (`card`) between them: nothing reflects, the light is
/// coloured and the card can hide the lamp from parts of the floor (so, of the plan's skips,
/// only `interreflection` applies).
pub fn lamp_over_black_floor() -> SceneSpec {
    let mut s = SceneSpec::default();
    let lamp = s.material("lamp", [0.0; 3], [1.0, 0.5, 0.25]);
    let black = s.material("black", [0.0; 3], [0.0; 3]);
    let sq = |z: f64| [[0.0, 0.0, z], [1.0, 0.0, z], [1.0, 1.0, z], [0.0, 1.0, z]];
    s.quads("lamp", &[sq(1.0)], lamp, Facing::Toward([0.5, 0.5, 0.0]));
    s.quads("floor", &[sq(0.0)], black, Facing::Toward([0.5, 0.5, 1.0]));
    let card = [
        [0.4, 0.4, 0.5],
        [0.6, 0.4, 0.5],
        [0.6, 0.6, 0.5],
        [0.4, 0.6, 0.5],
    ];
    s.quads("card", &[card], black, Facing::Toward([0.5, 0.5, 0.0]));
    s
}
