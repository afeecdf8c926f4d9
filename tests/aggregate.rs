//! Form factors per glTF node (`aggregate=node`) and the safetensors encoding: the streamed
//! aggregation equals the aggregation of the element matrix, rows and reciprocity hold at
//! surface level, and the safetensors file reads back with the `safetensors` crate.

mod common;

use common::load;
use hemibake::bake::{form_factor_bytes, FfData};
use hemibake::params::{RawParams, SolveParams};
use hemibake::scene::Scene;
use hemibake::scenes;
use hemibake::solver::{form_factors, surface_form_factors, NodeGroups};
use hemibake::visibility::Aggregated;
use safetensors::{Dtype, SafeTensors};

fn params(scene: &Scene, pairs: &[(&str, &str)]) -> SolveParams {
    RawParams::from_pairs(pairs.iter().copied())
        .unwrap()
        .validate(scene.bounds().diagonal())
        .unwrap()
}

#[test]
fn streamed_aggregation_equals_the_aggregated_element_matrix() {
    let scene = load(&scenes::cornell_box().to_glb()).unwrap();
    let p = params(
        &scene,
        &[
            ("resolution", "64"),
            ("element_size", "0.1"),
            ("aggregate", "node"),
        ],
    );
    let streamed = surface_form_factors(&scene, &p, &|_, _| {}).unwrap();
    let full = form_factors(&scene, &p, &|_, _| {}).unwrap();
    assert_eq!(full.mesh.elements.len(), streamed.mesh.elements.len());
    let nodes = NodeGroups::new(&scene, &full.mesh);
    assert_eq!(nodes, streamed.nodes);
    let names: Vec<&str> = nodes.nodes.iter().map(|n| n.1.as_str()).collect();
    assert_eq!(
        names,
        [
            "floor",
            "ceiling",
            "light",
            "back_wall",
            "left_wall",
            "right_wall",
            "short_block",
            "tall_block"
        ]
    );
    let reference =
        Aggregated::from_matrix(&full.mesh, &nodes.group, nodes.nodes.len(), &full.matrix);
    let agg = &streamed.aggregated;
    assert_eq!(agg.areas, reference.areas);
    assert_eq!(agg.elements, reference.elements);
    assert_eq!(agg.elements.iter().sum::<usize>(), full.mesh.elements.len());
    for (a, b) in agg.matrix.iter().zip(&reference.matrix) {
        assert!((a - b).abs() <= 1e-12, "{a} vs {b}");
    }
    // The open box: no row reaches 1, the light sees nothing of itself.
    for g in 0..agg.groups {
        let row: f64 = agg.row(g).iter().sum();
        assert!(row > 0.3 && row < 1.0, "row {g} sums to {row}");
    }
    assert_eq!(agg.get(2, 2), 0.0);
}

/// The closed Cornell box with each face cut into `grid × grid` quads, every triangle one
/// element, at resolution `n`: the worst |row sum − expected| and the worst reciprocity
/// error |A_a F_ab − A_b F_ba| / min(A_a, A_b) over node pairs.
fn closure_and_reciprocity(grid: usize, n: &str) -> (f64, f64) {
    let spec = scenes::closed_cornell_box().gridded(|_, _| (grid, grid));
    let scene = load(&spec.to_glb()).unwrap();
    let p = params(
        &scene,
        &[
            ("resolution", n),
            ("element_size", "0"),
            ("aggregate", "node"),
        ],
    );
    let ff = surface_form_factors(&scene, &p, &|_, _| {}).unwrap();
    let (agg, nodes) = (&ff.aggregated, &ff.nodes);
    let hidden = scenes::floor_fraction_under_blocks(&scene, &ff.mesh);
    assert!(hidden > 0.05 && hidden < 0.25, "{hidden}");
    let (mut worst_row, mut worst_reciprocity): (f64, f64) = (0.0, 0.0);
    for a in 0..agg.groups {
        let expected = if nodes.nodes[a].1 == "floor" {
            1.0 - hidden
        } else {
            1.0
        };
        let row: f64 = agg.row(a).iter().sum();
        worst_row = worst_row.max((row - expected).abs());
        for b in 0..agg.groups {
            let (ab, ba) = (agg.areas[a] * agg.get(a, b), agg.areas[b] * agg.get(b, a));
            let scale = agg.areas[a].min(agg.areas[b]);
            worst_reciprocity = worst_reciprocity.max((ab - ba).abs() / scale);
        }
    }
    println!("grid {grid}, N = {n}: |row − expected| ≤ {worst_row:.2e}, reciprocity ≤ {worst_reciprocity:.2e}");
    (worst_row, worst_reciprocity)
}

#[test]
fn a_closed_room_closes_and_is_reciprocal_at_surface_level() {
    // Rows: the delta form factors of a hemicube sum to 1 within 1e-12 and the room is closed,
    // so every row is what the element centres see, to rounding.
    let (row4, recip4) = closure_and_reciprocity(4, "128");
    let (row4_512, recip4_512) = closure_and_reciprocity(4, "512");
    let (row8, recip8) = closure_and_reciprocity(8, "256");
    for row in [row4, row4_512, row8] {
        assert!(row < 1e-9, "row sum off by {row}");
    }
    // Reciprocity is limited by the element size, not the resolution: a hemicube at each
    // element's centre misjudges neighbours across a shared edge (floor and blocks, light and
    // ceiling). Measured 4.1e-2 at 4 × 4 per face (both N), falling with finer elements.
    assert!(recip4 < 0.06 && recip4_512 < 0.06, "{recip4} {recip4_512}");
    assert!(recip8 < 0.75 * recip4, "{recip8} vs {recip4}");
}

fn tensor<'a>(
    st: &'a SafeTensors,
    name: &str,
    dtype: Dtype,
) -> safetensors::tensor::TensorView<'a> {
    let t = st.tensor(name).unwrap();
    assert_eq!(t.dtype(), dtype, "{name}");
    t
}

fn words<const B: usize>(bytes: &[u8]) -> impl Iterator<Item = [u8; B]> + '_ {
    bytes.chunks_exact(B).map(|c| c.try_into().unwrap())
}

#[test]
fn element_safetensors_round_trip() {
    let scene = load(&scenes::perpendicular_squares().to_glb()).unwrap();
    let p = params(
        &scene,
        &[
            ("resolution", "64"),
            ("element_size", "0.25"),
            ("ff_format", "safetensors"),
        ],
    );
    assert!(
        p.form_factors,
        "ff_format=safetensors asks for form factors"
    );
    let ff = form_factors(&scene, &p, &|_, _| {}).unwrap();
    let m = &ff.matrix;
    let bytes = form_factor_bytes(&scene, &p, &ff.mesh, FfData::Elements(m), &ff.stats).unwrap();
    let st = SafeTensors::deserialize(&bytes).unwrap();
    let offsets: Vec<u64> = words(tensor(&st, "row_offsets", Dtype::U64).data())
        .map(u64::from_le_bytes)
        .collect();
    assert_eq!(offsets, m.row_offsets);
    let columns: Vec<u32> = words(tensor(&st, "columns", Dtype::U32).data())
        .map(u32::from_le_bytes)
        .collect();
    assert_eq!(columns, m.columns);
    let values: Vec<f32> = words(tensor(&st, "values", Dtype::F32).data())
        .map(f32::from_le_bytes)
        .collect();
    assert_eq!(
        values,
        m.values.iter().map(|&v| v as f32).collect::<Vec<_>>()
    );
    let areas: Vec<f64> = words(tensor(&st, "areas", Dtype::F64).data())
        .map(f64::from_le_bytes)
        .collect();
    assert_eq!(
        areas,
        ff.mesh.elements.iter().map(|e| e.area).collect::<Vec<_>>()
    );
    assert_eq!(tensor(&st, "row_offsets", Dtype::U64).shape(), [m.rows + 1]);
    let (_, meta) = SafeTensors::read_metadata(&bytes).unwrap();
    let meta = meta.metadata().clone().unwrap();
    assert_eq!(meta["format"], "csr");
    assert_eq!(meta["method"], "bitbuffer");
    assert_eq!(meta["resolution"], "64");
    assert_eq!(meta["rows"], m.rows.to_string());
    let patches: serde_json::Value = serde_json::from_str(&meta["patches"]).unwrap();
    assert_eq!(patches.as_array().unwrap().len(), m.rows);
    assert_eq!(patches[0]["id"], 0);
    assert!(patches[0]["node"].is_string());
}

#[test]
fn surface_safetensors_round_trip() {
    let scene = load(&scenes::closed_cube(0.5, 1.0).to_glb()).unwrap();
    let p = params(
        &scene,
        &[
            ("resolution", "64"),
            ("element_size", "0.25"),
            ("aggregate", "node"),
            ("ff_format", "safetensors"),
        ],
    );
    let ff = surface_form_factors(&scene, &p, &|_, _| {}).unwrap();
    let data = FfData::Surfaces(&ff.nodes, &ff.aggregated);
    let bytes = form_factor_bytes(&scene, &p, &ff.mesh, data, &ff.stats).unwrap();
    let st = SafeTensors::deserialize(&bytes).unwrap();
    let matrix = tensor(&st, "matrix", Dtype::F64);
    assert_eq!(matrix.shape(), [6, 6]);
    let values: Vec<f64> = words(matrix.data()).map(f64::from_le_bytes).collect();
    assert_eq!(values, ff.aggregated.matrix);
    // Opposite faces of the unit cube: 0.19982 (Howell C-11, d = 1).
    assert!((ff.aggregated.get(0, 1) - 0.19982).abs() < 2e-3);
    let (_, meta) = SafeTensors::read_metadata(&bytes).unwrap();
    let meta = meta.metadata().clone().unwrap();
    assert_eq!(meta["aggregate"], "node");
    let surfaces: serde_json::Value = serde_json::from_str(&meta["surfaces"]).unwrap();
    assert_eq!(surfaces[0]["node"], "x0");
    assert_eq!(surfaces[0]["elements"], ff.aggregated.elements[0]);
}

/// The closed unit cube, each face cut into `grid × grid` quads, node factors at N = 256 with
/// `aggregate=node` (quad elements) and, aggregated from element rows, per triangle: the
/// worst error of each against the closed forms (adjacent faces C-14, opposite faces C-11),
/// with the element counts.
fn cube_node_errors(grid: usize) -> ((f64, usize), (f64, usize)) {
    use hemibake::geometry::configuration::{parallel_rectangles, perpendicular_rectangles};
    let spec = scenes::closed_cube(0.5, 1.0).gridded(|_, _| (grid, grid));
    let scene = load(&spec.to_glb()).unwrap();
    let pairs = [
        ("resolution", "256"),
        ("element_size", "0"),
        ("aggregate", "node"),
    ];
    let quads = surface_form_factors(&scene, &params(&scene, &pairs), &|_, _| {}).unwrap();
    // Element rows (aggregate=none) stay one per triangle, as API.md has them.
    let per_triangle = params(&scene, &pairs[..2]);
    assert!(!per_triangle.mesh.polygons);
    let triangles = form_factors(&scene, &per_triangle, &|_, _| {}).unwrap();
    assert_eq!(triangles.mesh.elements.len(), scene.triangles.len());
    let nodes = NodeGroups::new(&scene, &triangles.mesh);
    assert_eq!(nodes.nodes, quads.nodes.nodes);
    let by_triangle = Aggregated::from_matrix(
        &triangles.mesh,
        &nodes.group,
        nodes.nodes.len(),
        &triangles.matrix,
    );
    let (adjacent, opposite) = (
        perpendicular_rectangles(1.0, 1.0, 1.0),
        parallel_rectangles(1.0, 1.0, 1.0),
    );
    let worst = |agg: &Aggregated| {
        let mut worst: f64 = 0.0;
        for a in 0..agg.groups {
            for b in 0..agg.groups {
                let (na, nb) = (&nodes.nodes[a].1, &nodes.nodes[b].1);
                let exact = if a == b {
                    0.0
                } else if na[..1] == nb[..1] {
                    opposite
                } else {
                    adjacent
                };
                worst = worst.max((agg.get(a, b) - exact).abs());
            }
        }
        worst
    };
    (
        (worst(&quads.aggregated), quads.mesh.elements.len()),
        (worst(&by_triangle), triangles.mesh.elements.len()),
    )
}

#[test]
fn quads_are_one_element_each_for_node_form_factors_and_as_right_as_triangles() {
    for grid in [4, 8] {
        let ((quads, nq), (triangles, nt)) = cube_node_errors(grid);
        println!(
            "{grid} × {grid} quads per face: {nq} quad elements within {quads:.1e} of the \
             closed forms, {nt} triangle elements within {triangles:.1e}"
        );
        // Every cell is one element of two faces.
        assert_eq!(nq * 2, nt);
        assert!(quads < 3e-3, "{quads}");
        assert!(quads <= 1.5 * triangles + 2e-4, "{quads} vs {triangles}");
    }
}

/// `aggregate=node` draws each node's faces merged across its elements (`VisScene::grouped`):
/// on the closed Cornell box cut into 16 × 16 quads per face (blocks, the ceiling around the
/// light, the slightly warped left wall, whose triangles are in no common plane), far fewer
/// polygons than elements, and the same node matrix as the element rows aggregated. (A
/// first version gave a face left alone in its plane its plane's normal, within COPLANAR of
/// its own: the warped wall's hemicubes then saw their own faces, 1.2% of the wall's row.)
#[test]
fn grouped_receivers_give_the_aggregated_element_rows() {
    use hemibake::mesh::subdivide;
    use hemibake::visibility::VisScene;
    let spec = scenes::closed_cornell_box_gridded(16);
    let scene = load(&spec.to_glb()).unwrap();
    let p = params(
        &scene,
        &[
            ("resolution", "32"),
            ("element_size", "0"),
            ("aggregate", "node"),
        ],
    );
    let mesh = subdivide(&scene, &p.mesh).unwrap();
    let nodes = NodeGroups::new(&scene, &mesh);
    let grouped = nodes.scene(&mesh);
    let elements = VisScene::new(&mesh, Default::default());
    println!(
        "{} elements: {} polygons per element, {} grouped",
        mesh.elements.len(),
        elements.polygons.len(),
        grouped.polygons.len()
    );
    assert_eq!(grouped.receivers, nodes.nodes.len());
    assert!(grouped.polygons.len() * 3 < elements.polygons.len());
    let streamed = surface_form_factors(&scene, &p, &|_, _| {}).unwrap();
    let full = form_factors(&scene, &p, &|_, _| {}).unwrap();
    let reference =
        Aggregated::from_matrix(&full.mesh, &nodes.group, nodes.nodes.len(), &full.matrix);
    let mut worst: f64 = 0.0;
    for (a, b) in streamed.aggregated.matrix.iter().zip(&reference.matrix) {
        worst = worst.max((a - b).abs());
    }
    println!("worst difference {worst:e}");
    assert!(worst <= 1e-9, "{worst:e}");
}
