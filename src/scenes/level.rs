//! Game-level scenes for the scale benchmarks: a hall (floor, walls, a roof with an opening
//! under a sky panel, two rows of columns, a gallery, crates, a tessellated statue on a
//! plinth, a sun) and a building of rooms joined by doorways, where most of the geometry is
//! hidden from most shooters. `density` tessellates the same shapes finer: triangles grow as
//! density², about 1k at 1, 16k at 4, 64k at 8 and 260k at 16 for the hall.

use std::f64::consts::TAU;

use glam::DVec3;

use super::spec::{Facing, LightSpec, SceneSpec};

/// Metres per grid cell of a flat surface at density 1.
const CELL: f64 = 3.5;

/// A quad's corners, in order around it.
type Quad = [[f64; 3]; 4];

/// An axis-aligned box's faces (all six, or without the bottom), wound to face outward.
fn box_faces(min: DVec3, max: DVec3, bottom: bool) -> Vec<Quad> {
    let [x0, y0, z0] = min.to_array();
    let [x1, y1, z1] = max.to_array();
    let mut q = vec![
        [[x0, y1, z0], [x1, y1, z0], [x1, y1, z1], [x0, y1, z1]],
        [[x0, y0, z0], [x0, y1, z0], [x0, y1, z1], [x0, y0, z1]],
        [[x1, y0, z0], [x1, y1, z0], [x1, y1, z1], [x1, y0, z1]],
        [[x0, y0, z0], [x1, y0, z0], [x1, y1, z0], [x0, y1, z0]],
        [[x0, y0, z1], [x1, y0, z1], [x1, y1, z1], [x0, y1, z1]],
    ];
    if bottom {
        q.push([[x0, y0, z0], [x1, y0, z0], [x1, y0, z1], [x0, y0, z1]]);
    }
    q
}

/// Cuts each quad of every surface into cells of about `CELL / density` metres.
fn grid(s: SceneSpec, density: usize) -> SceneSpec {
    let cell = CELL / density.max(1) as f64;
    s.gridded(move |_, q| {
        let n = |a: DVec3, b: DVec3| ((a.distance(b) / cell).round() as usize).max(1);
        (n(q[0], q[1]), n(q[1], q[2]))
    })
}

/// A capped-free cylinder of radius `r` around the vertical axis at (x, z), from y0 to y1,
/// facing outward: `segments` around, `stacks` up. The prism's corners lie on a circle wider
/// than `r` by (π/n) / sin(π/n), so its perimeter is the circle's at every `segments`: the
/// same lateral area, and (Cauchy: a convex body's mean width is its perimeter / π) the same
/// mean shadow width. A density changes the tessellation of the shape, not how much of it
/// there is to light and to shade with (a hexagon inscribed in the circle has 4.5% less).
fn cylinder(
    s: &mut SceneSpec,
    name: &str,
    at: [f64; 2],
    r: f64,
    y: [f64; 2],
    n: [usize; 2],
    m: usize,
) {
    let (segments, stacks) = (n[0].max(3), n[1].max(1));
    let half = std::f64::consts::PI / segments as f64;
    let r = r * half / half.sin();
    let mut positions = Vec::new();
    for j in 0..=stacks {
        let h = y[0] + (y[1] - y[0]) * j as f64 / stacks as f64;
        for i in 0..segments {
            let a = TAU * i as f64 / segments as f64;
            positions.push([at[0] + r * a.cos(), h, at[1] + r * a.sin()]);
        }
    }
    let mut indices = Vec::new();
    for j in 0..stacks {
        for i in 0..segments {
            let k = |j: usize, i: usize| (j * segments + i % segments) as u32;
            let (a, b, c, d) = (k(j, i), k(j, i + 1), k(j + 1, i + 1), k(j + 1, i));
            // Counter-clockwise seen from outside (+radial).
            indices.extend([a, c, b, a, d, c]);
        }
    }
    s.triangles(name, positions, indices, m);
}

/// A UV sphere of radius `r` about `c`, facing outward: `stacks` from pole to pole, `slices`
/// around. It is scaled about its lowest point (where it stands on what is under it) to the
/// area of the smooth sphere, 4πr², so that, as with [`cylinder`], every tessellation has
/// the same area and (Cauchy: a convex body's mean shadow is a quarter of its area) the same
/// mean shadow; an inscribed 16 × 8 sphere has 3.2% less of both.
fn sphere(s: &mut SceneSpec, name: &str, c: DVec3, r: f64, stacks: usize, slices: usize, m: usize) {
    let (stacks, slices) = (stacks.max(2), slices.max(3));
    let mut unit = Vec::new();
    for j in 0..=stacks {
        let t = std::f64::consts::PI * j as f64 / stacks as f64;
        for i in 0..slices {
            let a = TAU * i as f64 / slices as f64;
            unit.push(DVec3::new(t.sin() * a.cos(), t.cos(), t.sin() * a.sin()));
        }
    }
    let mut indices = Vec::new();
    let k = |j: usize, i: usize| (j * slices + i % slices) as u32;
    for j in 0..stacks {
        for i in 0..slices {
            let (a, b, cc, d) = (k(j, i), k(j, i + 1), k(j + 1, i + 1), k(j + 1, i));
            if j > 0 {
                indices.extend([a, b, d]);
            }
            if j + 1 < stacks {
                indices.extend([b, cc, d]);
            }
        }
    }
    let area: f64 = indices
        .chunks(3)
        .map(|t| {
            let [a, b, c] = [0, 1, 2].map(|k| unit[t[k] as usize]);
            (b - a).cross(c - a).length() / 2.0
        })
        .sum();
    let k = (2.0 * TAU / area).sqrt();
    let bottom = c - DVec3::Y * r;
    let positions = unit
        .iter()
        .map(|&d| (bottom + (d + DVec3::Y) * r * k).to_array())
        .collect();
    s.triangles(name, positions, indices, m);
}

/// A small deterministic generator (SplitMix64), so the scene is the same on every machine.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// The near field of one large shooting patch: an 8 × 8 m floor under an emissive panel of
/// the same size 4 m above it (the sides open), a 0.8 m crate standing at the floor's centre
/// and a 3 m pillar 0.5 m off the crate's +z side. Node names: `floor`, `sky`, `crate`,
/// `pillar`. Meshed with the floor as one patch (`patch_size` ≥ 8√2), the floor's centre,
/// where a hemicube would stand, lies under the crate, and the segment from the crate's
/// foot to the +z side's part of the floor meets the pillar.
pub fn crate_by_pillar() -> SceneSpec {
    let mut s = SceneSpec::default();
    let concrete = s.material("concrete", [0.6, 0.58, 0.55], [0.0; 3]);
    let wood = s.material("wood", [0.55, 0.38, 0.22], [0.0; 3]);
    let sky = s.material("sky", [0.0; 3], [1.0, 1.0, 1.0]);
    let side = 8.0;
    s.quads(
        "floor",
        &[[
            [0.0, 0.0, 0.0],
            [side, 0.0, 0.0],
            [side, 0.0, side],
            [0.0, 0.0, side],
        ]],
        concrete,
        Facing::Toward([4.0, 4.0, 4.0]),
    );
    s.quads(
        "sky",
        &[[
            [0.0, 4.0, 0.0],
            [side, 4.0, 0.0],
            [side, 4.0, side],
            [0.0, 4.0, side],
        ]],
        sky,
        Facing::Toward([4.0, 0.0, 4.0]),
    );
    let (lo, hi) = (DVec3::new(3.6, 0.0, 3.6), DVec3::new(4.4, 0.8, 4.4));
    s.quads(
        "crate",
        &box_faces(lo, hi, false),
        wood,
        Facing::AwayFrom(((lo + hi) / 2.0).to_array()),
    );
    let (lo, hi) = (DVec3::new(3.7, 0.0, 4.9), DVec3::new(4.3, 3.0, 5.5));
    s.quads(
        "pillar",
        &box_faces(lo, hi, false),
        concrete,
        Facing::AwayFrom(((lo + hi) / 2.0).to_array()),
    );
    s
}

/// A closed 4 m room (`room`, facing in), its ceiling (`ceiling`) emitting, with a slab
/// (`slab`, a closed 0.8 m thick box facing out) that runs through its back wall at mid-height
/// and across its whole width, 1 m into the room and 0.2 m out of it: the back and side
/// walls' patches along the slab have parts, and some their centroids, inside it. Every
/// surface reflects 0.5, so a shot's light all arrives somewhere: none can leave the room.
pub fn slab_through_wall() -> SceneSpec {
    let mut s = SceneSpec::default();
    let grey = s.material("grey", [0.5; 3], [0.0; 3]);
    let lamp = s.material("lamp", [0.5; 3], [1.0; 3]);
    let centre = [2.0, 2.0, 2.0];
    let room = box_faces(DVec3::ZERO, DVec3::splat(4.0), true);
    let (ceiling, walls): (Vec<Quad>, Vec<Quad>) = room
        .into_iter()
        .partition(|q| q.iter().all(|c| c[1] == 4.0));
    s.quads("room", &walls, grey, Facing::Toward(centre));
    s.quads("ceiling", &ceiling, lamp, Facing::Toward(centre));
    let (lo, hi) = (DVec3::new(0.0, 1.8, -0.2), DVec3::new(4.0, 2.6, 1.0));
    s.quads(
        "slab",
        &box_faces(lo, hi, true),
        grey,
        Facing::AwayFrom(((lo + hi) / 2.0).to_array()),
    );
    s
}

/// The hall: 30 × 12 × 15 m (x, y up, z), lit by a sky panel over a roof opening and a sun
/// through it. Node names: `floor`, `walls`, `roof`, `shaft`, `sky`, `column_{row}_{i}`,
/// `gallery`, `crate_{k}`, `plinth`, `statue`.
pub fn hall(density: usize) -> SceneSpec {
    let d = density.max(1);
    let mut s = SceneSpec::default();
    let concrete = s.material("concrete", [0.6, 0.58, 0.55], [0.0; 3]);
    let plaster = s.material("plaster", [0.75, 0.73, 0.7], [0.0; 3]);
    let wood = s.material("wood", [0.55, 0.38, 0.22], [0.0; 3]);
    let stone = s.material("stone", [0.5, 0.5, 0.52], [0.0; 3]);
    let sky = s.material("sky", [0.0; 3], [800.0, 900.0, 1100.0]);
    let (w, h, l) = (30.0, 12.0, 15.0);
    let inside = Facing::Toward([w / 2.0, h / 2.0, l / 2.0]);
    s.quads(
        "floor",
        &[[[0.0, 0.0, 0.0], [w, 0.0, 0.0], [w, 0.0, l], [0.0, 0.0, l]]],
        concrete,
        inside,
    );
    let walls = [
        [[0.0, 0.0, 0.0], [w, 0.0, 0.0], [w, h, 0.0], [0.0, h, 0.0]],
        [[0.0, 0.0, l], [w, 0.0, l], [w, h, l], [0.0, h, l]],
        [[0.0, 0.0, 0.0], [0.0, 0.0, l], [0.0, h, l], [0.0, h, 0.0]],
        [[w, 0.0, 0.0], [w, 0.0, l], [w, h, l], [w, h, 0.0]],
    ];
    s.quads("walls", &walls, plaster, inside);
    // The roof around an opening x ∈ [12, 18], z ∈ [5, 10].
    let (ox, oz) = ([12.0, 18.0], [5.0, 10.0]);
    let roof = [
        [[0.0, h, 0.0], [w, h, 0.0], [w, h, oz[0]], [0.0, h, oz[0]]],
        [[0.0, h, oz[1]], [w, h, oz[1]], [w, h, l], [0.0, h, l]],
        [
            [0.0, h, oz[0]],
            [ox[0], h, oz[0]],
            [ox[0], h, oz[1]],
            [0.0, h, oz[1]],
        ],
        [
            [ox[1], h, oz[0]],
            [w, h, oz[0]],
            [w, h, oz[1]],
            [ox[1], h, oz[1]],
        ],
    ];
    s.quads("roof", &roof, plaster, inside);
    let top = h + 1.0;
    let centre = [(ox[0] + ox[1]) / 2.0, h, (oz[0] + oz[1]) / 2.0];
    let shaft = [
        [
            [ox[0], h, oz[0]],
            [ox[1], h, oz[0]],
            [ox[1], top, oz[0]],
            [ox[0], top, oz[0]],
        ],
        [
            [ox[0], h, oz[1]],
            [ox[1], h, oz[1]],
            [ox[1], top, oz[1]],
            [ox[0], top, oz[1]],
        ],
        [
            [ox[0], h, oz[0]],
            [ox[0], h, oz[1]],
            [ox[0], top, oz[1]],
            [ox[0], top, oz[0]],
        ],
        [
            [ox[1], h, oz[0]],
            [ox[1], h, oz[1]],
            [ox[1], top, oz[1]],
            [ox[1], top, oz[0]],
        ],
    ];
    s.quads("shaft", &shaft, plaster, Facing::Toward(centre));
    let panel = [
        [ox[0], top, oz[0]],
        [ox[1], top, oz[0]],
        [ox[1], top, oz[1]],
        [ox[0], top, oz[1]],
    ];
    s.quads(
        "sky",
        &[panel],
        sky,
        Facing::Toward([centre[0], 0.0, centre[2]]),
    );
    // The gallery: a slab along the back wall, 5 m up.
    let gallery = box_faces(DVec3::new(0.0, 5.0, 12.5), DVec3::new(w, 5.4, l), true);
    s.quads(
        "gallery",
        &gallery[..5],
        concrete,
        Facing::AwayFrom([w / 2.0, 5.2, 13.75]),
    );
    s.quads(
        "gallery_under",
        &gallery[5..],
        concrete,
        Facing::AwayFrom([w / 2.0, 5.2, 13.75]),
    );
    // Crates on the floor between the column rows, away from the plinth.
    let mut rng = Rng(7);
    let mut k = 0;
    while k < 24 {
        let size = 0.6 + 0.6 * rng.next();
        let (x, z) = (1.0 + (w - 3.0) * rng.next(), 5.0 + 5.0 * rng.next());
        if (x + size / 2.0 - 15.0).abs() < 2.0 + size {
            continue;
        }
        let min = DVec3::new(x, 0.0, z);
        let c = min + DVec3::splat(size / 2.0);
        let faces = box_faces(min, min + DVec3::splat(size), false);
        s.quads(
            &format!("crate_{k}"),
            &faces,
            wood,
            Facing::AwayFrom(c.to_array()),
        );
        k += 1;
    }
    let mut s = grid(s, d);
    for (row, z) in [(0, 3.5), (1, 11.5)] {
        for i in 0..8 {
            let x = 2.0 + i as f64 * (w - 4.0) / 7.0;
            let n = [6 * d, 2 * d];
            cylinder(
                &mut s,
                &format!("column_{row}_{i}"),
                [x, z],
                0.4,
                [0.0, h],
                n,
                stone,
            );
        }
    }
    let plinth = box_faces(
        DVec3::new(14.25, 0.0, 6.75),
        DVec3::new(15.75, 1.0, 8.25),
        false,
    );
    let mut p = SceneSpec {
        materials: s.materials.clone(),
        ..Default::default()
    };
    p.quads("plinth", &plinth, stone, Facing::AwayFrom([15.0, 0.5, 7.5]));
    s.surfaces.extend(grid(p, d).surfaces);
    sphere(
        &mut s,
        "statue",
        DVec3::new(15.0, 2.0, 7.5),
        1.0,
        8 * d,
        16 * d,
        stone,
    );
    s.lights.push(LightSpec::directional(
        "sun",
        [-0.25, -1.0, 0.15],
        [1.0, 0.95, 0.85],
        20_000.0,
    ));
    s
}

/// A building of `rooms × rooms` rooms of 8 × 3 × 8 m, each a closed box with doorways to its
/// neighbours and a lamp panel on its ceiling, and four crates inside: from inside one room
/// most of the building is hidden behind walls.
pub fn building(rooms: usize, density: usize) -> SceneSpec {
    let d = density.max(1);
    let mut s = SceneSpec::default();
    let plaster = s.material("plaster", [0.7; 3], [0.0; 3]);
    let wood = s.material("wood", [0.55, 0.38, 0.22], [0.0; 3]);
    let lamp = s.material("lamp", [0.0; 3], [50.0, 45.0, 40.0]);
    let (size, height, wall, door) = (8.0, 3.0, 0.2, [1.2, 2.1]);
    let mut rng = Rng(11);
    for rz in 0..rooms {
        for rx in 0..rooms {
            let x0 = rx as f64 * (size + wall);
            let z0 = rz as f64 * (size + wall);
            let (x1, z1) = (x0 + size, z0 + size);
            let c = [x0 + size / 2.0, height / 2.0, z0 + size / 2.0];
            let inside = Facing::Toward(c);
            let name = |what: &str| format!("room_{rx}_{rz}_{what}");
            s.quads(
                &name("floor"),
                &[[[x0, 0.0, z0], [x1, 0.0, z0], [x1, 0.0, z1], [x0, 0.0, z1]]],
                plaster,
                inside,
            );
            s.quads(
                &name("ceiling"),
                &[[
                    [x0, height, z0],
                    [x1, height, z0],
                    [x1, height, z1],
                    [x0, height, z1],
                ]],
                plaster,
                inside,
            );
            // Walls along x (at z0 and z1) and along z (at x0 and x1); a doorway in the middle
            // of each wall that has a neighbour beyond it.
            let mut walls = Vec::new();
            for (along_x, at, neighbour) in [
                (true, z0, rz > 0),
                (true, z1, rz + 1 < rooms),
                (false, x0, rx > 0),
                (false, x1, rx + 1 < rooms),
            ] {
                let (a, b) = if along_x { (x0, x1) } else { (z0, z1) };
                let p = |u: f64, y: f64| if along_x { [u, y, at] } else { [at, y, u] };
                let quad = |u0: f64, u1: f64, y0: f64, y1: f64| {
                    [p(u0, y0), p(u1, y0), p(u1, y1), p(u0, y1)]
                };
                if neighbour {
                    // The doorway between two rooms sits at a place of its own along the wall,
                    // the same from both sides, so that doorways rarely line up.
                    // The wall is keyed by the room on its low side.
                    let (i, j) = match (along_x, at == z0, at == x0) {
                        (true, true, _) => (rx, rz - 1),
                        (false, _, true) => (rx - 1, rz),
                        _ => (rx, rz),
                    };
                    let key = (i * 31 + j * 17 + along_x as usize * 7) as u64;
                    let t = Rng(key).next();
                    let m = a + door[0] + t * (b - a - 2.0 * door[0]);
                    let (d0, d1) = (m - door[0] / 2.0, m + door[0] / 2.0);
                    walls.push(quad(a, d0, 0.0, height));
                    walls.push(quad(d1, b, 0.0, height));
                    walls.push(quad(d0, d1, door[1], height));
                } else {
                    walls.push(quad(a, b, 0.0, height));
                }
            }
            s.quads(&name("walls"), &walls, plaster, inside);
            let l = [
                [c[0] - 1.0, height - 0.01, c[2] - 1.0],
                [c[0] + 1.0, height - 0.01, c[2] - 1.0],
                [c[0] + 1.0, height - 0.01, c[2] + 1.0],
                [c[0] - 1.0, height - 0.01, c[2] + 1.0],
            ];
            s.quads(&name("lamp"), &[l], lamp, Facing::Toward([c[0], 0.0, c[2]]));
            for k in 0..4 {
                let e = 0.5 + 0.5 * rng.next();
                let (x, z) = (
                    x0 + 0.5 + (size - 2.0) * rng.next(),
                    z0 + 0.5 + (size - 2.0) * rng.next(),
                );
                let min = DVec3::new(x, 0.0, z);
                let faces = box_faces(min, min + DVec3::splat(e), false);
                let cc = min + DVec3::splat(e / 2.0);
                s.quads(
                    &name(&format!("crate_{k}")),
                    &faces,
                    wood,
                    Facing::AwayFrom(cc.to_array()),
                );
            }
        }
    }
    grid(s, d)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn triangles(s: &SceneSpec) -> usize {
        s.surfaces.iter().map(|x| x.indices.len() / 3).sum()
    }

    #[test]
    fn density_scales_the_triangles_as_its_square() {
        let t: Vec<usize> = [1, 2, 4].iter().map(|&d| triangles(&hall(d))).collect();
        assert!((800..3000).contains(&t[0]), "{t:?}");
        for k in 1..t.len() {
            let ratio = t[k] as f64 / t[k - 1] as f64;
            assert!((3.0..5.0).contains(&ratio), "{t:?}");
        }
        assert!(triangles(&building(3, 1)) > 9 * 40);
    }

    fn area(s: &SceneSpec, name: &str) -> f64 {
        let surface = s.surfaces.iter().find(|x| x.name == name).unwrap();
        let p = |i: u32| DVec3::from_array(surface.positions[i as usize]);
        surface
            .indices
            .chunks(3)
            .map(|t| (p(t[1]) - p(t[0])).cross(p(t[2]) - p(t[0])).length() / 2.0)
            .sum()
    }

    #[test]
    fn every_density_has_the_smooth_shapes_area_and_the_statue_stands_on_the_plinth() {
        let column = TAU * 0.4 * 12.0;
        let statue = 2.0 * TAU;
        for d in [1, 2, 5] {
            let s = hall(d);
            let a = (area(&s, "column_0_0"), area(&s, "statue"));
            assert!((a.0 / column - 1.0).abs() < 1e-12, "{d}: {a:?}");
            assert!((a.1 / statue - 1.0).abs() < 1e-12, "{d}: {a:?}");
            let statue = s.surfaces.iter().find(|x| x.name == "statue").unwrap();
            let lowest = statue
                .positions
                .iter()
                .map(|p| p[1])
                .fold(f64::MAX, f64::min);
            assert!((lowest - 1.0).abs() < 1e-12, "{d}: {lowest}");
        }
    }
}
