//! The measurements: form factors on the analytic cases, radiosity in the closed cube, the
//! Cornell box at each preset, and the per-hemicube cost of the four methods.

use std::sync::Arc;
use std::time::Instant;

use hemibake::geometry::configuration::{parallel_offset_rectangles, perpendicular_rectangles};
use hemibake::geometry::point_to_polygon;
use hemibake::hemicube::DeltaTable;
use hemibake::mesh::{subdivide, MeshParams};
use hemibake::params::{Method, Quality, RawParams};
use hemibake::scene::{import, ImportLimits, Scene};
use hemibake::scenes::{self, SceneSpec};
use hemibake::solver::{solve, Solved};
use hemibake::visibility::{
    element_frame, element_rows, hemicube_bytes, workspace, Accum, VisScene, Workspaces,
};

/// User + system CPU seconds of this process (Linux /proc; clock ticks of 1/100 s).
pub fn cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    let f: Vec<&str> = stat.rsplit(')').next()?.split_whitespace().collect();
    let (u, s): (f64, f64) = (f.get(11)?.parse().ok()?, f.get(12)?.parse().ok()?);
    Some((u + s) / 100.0)
}

/// Peak resident memory since the last [`reset_peak`], MiB (Linux /proc).
pub fn peak_mib() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let kib: f64 = status
        .lines()
        .find(|l| l.starts_with("VmHWM:"))?
        .split_whitespace()
        .nth(1)?
        .parse()
        .ok()?;
    Some(kib / 1024.0)
}

pub fn reset_peak() {
    let _ = std::fs::write("/proc/self/clear_refs", "5");
}

fn load(spec: &SceneSpec) -> Scene {
    import(&spec.to_glb(), &ImportLimits::default()).expect("the scene imports")
}

/// One analytic configuration: the scene, and the exact factor from `source` to `receiver`.
pub struct Case {
    pub name: &'static str,
    spec: SceneSpec,
    exact: f64,
    /// Nothing stands between the squares: each element's exact factor is the closed-form
    /// point-to-polygon one.
    unblocked: bool,
}

pub fn cases() -> Vec<Case> {
    let blocked = {
        let (d, s) = (1.0, 0.5);
        let receiver = [-s, 1.0 + s, -s, 1.0 + s];
        let blocker = [0.5 - s / 2.0, 0.5 + s / 2.0, 0.5 - s / 2.0, 0.5 + s / 2.0];
        let unit = [0.0, 1.0, 0.0, 1.0];
        parallel_offset_rectangles(unit, receiver, d)
            - parallel_offset_rectangles(unit, blocker, d / 2.0)
    };
    vec![
        Case {
            name: "parallel squares, d = 1",
            spec: scenes::parallel_squares(1.0),
            exact: parallel_offset_rectangles([0.0, 1.0, 0.0, 1.0], [0.0, 1.0, 0.0, 1.0], 1.0),
            unblocked: true,
        },
        Case {
            name: "perpendicular squares",
            spec: scenes::perpendicular_squares(),
            exact: perpendicular_rectangles(1.0, 1.0, 1.0),
            unblocked: true,
        },
        Case {
            name: "blocked parallel squares",
            spec: scenes::blocked_parallel_squares(1.0, 0.5),
            exact: blocked,
            unblocked: false,
        },
    ]
}

/// One form-factor run.
#[derive(Clone, Debug)]
pub struct FfRun {
    pub method: Method,
    pub n: usize,
    pub element: f64,
    pub rows: usize,
    /// |F(source → receiver) − exact| / exact, aggregated over the source's elements.
    pub aggregate_error: f64,
    /// Max and RMS over the source's elements of |F(i → receiver) − exact point factor|
    /// (unblocked cases only).
    pub element_max: Option<f64>,
    pub element_rms: Option<f64>,
    /// CPU milliseconds per hemicube (all threads' time over the rows).
    pub ms_per_hemicube: f64,
    pub bytes: usize,
    pub peak_mib: Option<f64>,
}

pub fn form_factors(case: &Case, method: Method, n: usize, element: f64) -> FfRun {
    let scene = load(&case.spec);
    let mesh = subdivide(
        &scene,
        &MeshParams::resolve(Some(element), Some(0.0), 1.0).unwrap(),
    )
    .unwrap();
    let vis = VisScene::new(&mesh, Default::default());
    let node = |i: usize| {
        let t = &scene.triangles[mesh.elements[i].triangle as usize];
        scene.surfaces[t.surface as usize].node_name.as_str()
    };
    let receiver: Vec<[glam::DVec3; 3]> = scene
        .triangles
        .iter()
        .filter(|t| scene.surfaces[t.surface as usize].node_name == "receiver")
        .map(|t| t.vertices)
        .collect();
    reset_peak();
    let workspaces = Workspaces::new(method, Arc::new(DeltaTable::new(n)), mesh.elements.len());
    let (cpu0, wall0) = (cpu_seconds(), Instant::now());
    let m = element_rows(&mesh, &vis, &workspaces, &|i| node(i) == "source", &|_| {});
    let cpu = cpu_seconds()
        .zip(cpu0)
        .map(|(b, a)| b - a)
        .unwrap_or(wall0.elapsed().as_secs_f64() * rayon::current_num_threads() as f64);
    let sources: Vec<usize> = (0..mesh.elements.len())
        .filter(|&i| node(i) == "source")
        .collect();
    let (mut weighted, mut area, mut max, mut sq) = (0.0, 0.0, 0.0f64, 0.0);
    let mut scratch = Vec::new();
    for &i in &sources {
        let f: f64 = m
            .row(i)
            .filter(|&(j, _)| node(j) == "receiver")
            .map(|(_, v)| v)
            .sum();
        let e = &mesh.elements[i];
        weighted += e.area * f;
        area += e.area;
        if case.unblocked {
            let exact: f64 = receiver
                .iter()
                .map(|t| point_to_polygon(e.centroid, e.normal, t, &mut scratch))
                .sum();
            max = max.max((f - exact).abs());
            sq += (f - exact).powi(2);
        }
    }
    FfRun {
        method,
        n,
        element,
        rows: sources.len(),
        aggregate_error: (weighted / area - case.exact).abs() / case.exact,
        element_max: case.unblocked.then_some(max),
        element_rms: case.unblocked.then(|| (sq / sources.len() as f64).sqrt()),
        ms_per_hemicube: cpu * 1e3 / sources.len() as f64,
        bytes: hemicube_bytes(method, n),
        peak_mib: peak_mib(),
    }
}

fn params(scene: &Scene, pairs: &[(&str, String)]) -> hemibake::params::SolveParams {
    RawParams::from_pairs(pairs.iter().map(|(k, v)| (*k, v.as_str())))
        .and_then(|r| r.validate(scene.bounds().diagonal()))
        .expect("valid parameters")
}

/// One radiosity run on the closed cube (every face emits 1, reflects ρ): B = 1 / (1 − ρ).
#[derive(Clone, Debug)]
pub struct CubeRun {
    pub label: String,
    pub n: usize,
    pub samples: u32,
    pub rotate: bool,
    pub max_error: f64,
    pub rms_error: f64,
    pub seconds: f64,
    pub shots: u64,
}

pub fn cube(rho: f64, n: usize, samples: u32, rotate: bool, planned: bool) -> CubeRun {
    let scene = load(&scenes::closed_cube(rho, 1.0));
    let p = params(
        &scene,
        &[
            ("element_size", "0.125".into()),
            ("patch_size", "0.25".into()),
            ("tolerance", "1e-4".into()),
            ("resolution", n.to_string()),
            ("samples", samples.to_string()),
            ("rotate", rotate.to_string()),
            ("force_full", (!planned).to_string()),
        ],
    );
    let start = Instant::now();
    let s = solve(&scene, &p, &Default::default()).unwrap();
    let exact = 1.0 / (1.0 - rho);
    let errs: Vec<f64> = s
        .solution
        .radiosity
        .iter()
        .map(|l| (l[0] - exact).abs() / exact)
        .collect();
    CubeRun {
        label: if planned {
            "planned (closed forms)".into()
        } else {
            "hemicube".into()
        },
        n,
        samples,
        rotate,
        max_error: errs.iter().fold(0.0, |a, &b| a.max(b)),
        rms_error: (errs.iter().map(|e| e * e).sum::<f64>() / errs.len() as f64).sqrt(),
        seconds: start.elapsed().as_secs_f64(),
        shots: s.solution.shots,
    }
}

/// One bake of a study scene (the Cornell box, the level) with a preset and overrides.
pub struct Bake {
    /// The preset the run starts from; `overrides` change it.
    pub quality: Quality,
    pub overrides: Vec<(&'static str, String)>,
    pub solved: Solved,
    pub names: Vec<String>,
    /// Area-weighted mean radiosity per node.
    pub means: Vec<[f64; 3]>,
    pub seconds: f64,
    pub peak_mib: Option<f64>,
}

impl Bake {
    /// The setting as a reader writes it: `medium`, `medium, resolution=256`.
    pub fn label(&self) -> String {
        std::iter::once(self.quality.name().to_string())
            .chain(self.overrides.iter().map(|(k, v)| format!("{k}={v}")))
            .collect::<Vec<_>>()
            .join(", ")
    }

    /// A preset as it stands, no override.
    pub fn is_preset(&self) -> bool {
        self.overrides.is_empty()
    }
}

/// Bakes `scene` at `quality` with `overrides`, timing the solve (import excluded).
pub fn bake(scene: &Scene, quality: Quality, overrides: &[(&'static str, String)]) -> Bake {
    let mut pairs = vec![("quality", quality.name().to_string())];
    pairs.extend(overrides.iter().cloned());
    let p = params(scene, &pairs);
    reset_peak();
    let start = Instant::now();
    let solved = solve(scene, &p, &Default::default()).unwrap();
    let seconds = start.elapsed().as_secs_f64();
    let nodes = hemibake::solver::NodeGroups::new(scene, &solved.mesh);
    let mut sums = vec![([0.0; 3], 0.0); nodes.nodes.len()];
    for (i, e) in solved.mesh.elements.iter().enumerate() {
        let (s, a) = &mut sums[nodes.group[i]];
        for (sc, l) in s.iter_mut().zip(solved.solution.radiosity[i]) {
            *sc += e.area * l;
        }
        *a += e.area;
    }
    Bake {
        quality,
        overrides: overrides.to_vec(),
        names: nodes.nodes.iter().map(|n| n.1.clone()).collect(),
        means: sums.iter().map(|(s, a)| s.map(|v| v / a)).collect(),
        solved,
        seconds,
        peak_mib: peak_mib(),
    }
}

/// Milliseconds per hemicube of each method at resolution `n` on the Cornell box meshed at
/// element size 0.03 (about 6,000 elements), one thread, best of three passes over `shots`
/// shooters spread over the box.
pub fn per_hemicube(n: usize, shots: usize) -> [f64; 4] {
    let scene = load(&scenes::cornell_box());
    let mesh = subdivide(
        &scene,
        &MeshParams::resolve(Some(0.03), Some(0.0), 1.0).unwrap(),
    )
    .unwrap();
    let vis = VisScene::new(&mesh, Default::default());
    let table = Arc::new(DeltaTable::new(n));
    let shooters: Vec<usize> = (0..shots)
        .map(|k| k * mesh.elements.len() / shots)
        .collect();
    Method::ALL.map(|m| {
        let mut ws = workspace(m, table.clone());
        let mut acc = Accum::new(vis.receivers);
        let mut row = Vec::new();
        let mut best = f64::INFINITY;
        for _ in 0..3 {
            let t = Instant::now();
            for &i in &shooters {
                ws.form_factors(&vis, &element_frame(&mesh, &vis, i), &mut acc);
                acc.drain_sorted(&mut row);
            }
            best = best.min(t.elapsed().as_secs_f64() * 1e3 / shots as f64);
        }
        best
    })
}
