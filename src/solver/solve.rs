//! The whole solve: mesh, BSP, hemicube workspaces, then shooting or the full matrix.

use std::sync::Arc;
use std::time::Instant;

use super::gather::gauss_seidel;
use super::problem::Problem;
use super::shoot::shoot;
use super::{Control, Solution};
use crate::bake::Stats;
use crate::hemicube::DeltaTable;
use crate::mesh::{subdivide, Mesh};
use crate::params::SolveParams;
use crate::scene::Scene;
use crate::visibility::{element_rows, hemicube_bytes, FormFactorMatrix, VisScene, Workspaces};
use crate::Error;

/// A finished solve.
pub struct Solved {
    pub mesh: Mesh,
    pub solution: Solution,
    /// The element form-factor matrix, when `form_factors` asked for it.
    pub matrix: Option<FormFactorMatrix>,
    pub stats: Stats,
}

/// Meshes `scene` and solves for radiosity with `params`, steered by `control`. Runs on the
/// current rayon pool.
pub fn solve(scene: &Scene, params: &SolveParams, control: &Control) -> Result<Solved, Error> {
    let start = Instant::now();
    let mesh = subdivide(scene, &params.mesh)?;
    let vis = VisScene::new(&mesh, Default::default());
    let table = Arc::new(DeltaTable::new(params.resolution as usize));
    let workspaces = Workspaces::new(params.method, table, mesh.elements.len());
    let problem = Problem::new(scene, &mesh, &vis);
    let (solution, matrix, ff_ms) = if params.form_factors {
        let keep_going = |_: usize| !control.cancelled();
        let matrix = element_rows(&mesh, &vis, &workspaces, &keep_going, &|_| {});
        let ff_ms = start.elapsed().as_secs_f64() * 1e3;
        let mut solution = gauss_seidel(&problem, &matrix, params, control, start);
        if control.cancelled() {
            solution.stop = Some(super::StopReason::Cancelled);
        }
        (solution, Some(matrix), ff_ms)
    } else {
        (
            shoot(&problem, params, &workspaces, control, start),
            None,
            0.0,
        )
    };
    let stats = Stats {
        patches: mesh.patches.len(),
        elements: mesh.elements.len(),
        bsp_fragments: vis.bsp.fragments.len(),
        bsp_depth: vis.bsp.depth,
        hemicube_bytes: hemicube_bytes(params.method, params.resolution as usize),
        workspaces: workspaces.created(),
        form_factor_ms: ff_ms,
        shots: solution.shots,
        solve_ms: start.elapsed().as_secs_f64() * 1e3 - ff_ms,
    };
    Ok(Solved {
        mesh,
        solution,
        matrix,
        stats,
    })
}
