//! Canonical scenes: the Cornell box and the configurations whose form factors have closed
//! forms, built in code so tests and benchmarks have real glTF inputs.

mod analytic;
mod cornell;
mod level;
mod spec;

pub use analytic::{
    blocked_parallel_squares, closed_cube, element_under_disk, lamp_over_black_floor,
    parallel_squares, perpendicular_squares,
};
pub use cornell::{
    closed_cornell_box, closed_cornell_box_gridded, cornell_box, floor_fraction_under_blocks,
    under_blocks,
};
pub use level::{building, crate_by_pillar, hall, slab_through_wall};
pub use spec::{Facing, LightSpec, MaterialSpec, SceneSpec, SurfaceSpec};

/// The scale benchmarks' levels at the densities of `examples/scale.rs` (about 1.3k, 20k, 80k
/// and 260k triangles for the hall), with their file names; not among [`all`], which CI bakes
/// at default settings.
pub fn levels() -> Vec<(String, SceneSpec)> {
    let mut out: Vec<(String, SceneSpec)> = [1, 4, 8, 16]
        .map(|d| (format!("hall_d{d}"), hall(d)))
        .into();
    out.push(("building_4x4".into(), building(4, 2)));
    out
}

/// Every canonical scene with the file name the example generator gives it.
pub fn all() -> Vec<(&'static str, SceneSpec)> {
    vec![
        ("cornell_box", cornell_box()),
        ("parallel_squares", parallel_squares(1.0)),
        ("perpendicular_squares", perpendicular_squares()),
        ("closed_cube", closed_cube(0.5, 1.0)),
        (
            "blocked_parallel_squares",
            blocked_parallel_squares(1.0, 0.5),
        ),
        (
            "element_under_disk",
            element_under_disk(0.01, 0.5, 1.0, 256),
        ),
    ]
}
