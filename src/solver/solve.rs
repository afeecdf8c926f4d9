//! The whole solve: mesh, BSP, hemicube workspaces, then shooting or the full matrix.

use std::time::Instant;

use super::form_factors::Prepared;
use super::gather::gauss_seidel;
use super::problem::Problem;
use super::shoot::{shoot, Checkpoint};
use super::transport::Transport;
use super::{Control, Solution, Stage, StopReason};
use crate::bake::Stats;
use crate::mesh::{subdivide, subdivide_refined, Mesh, Refinement};
use crate::params::{SolveParams, Transfer};
use crate::scene::Scene;
use crate::visibility::{element_rows, FormFactorMatrix};
use crate::Error;

/// A finished solve.
pub struct Solved {
    pub mesh: Mesh,
    pub solution: Solution,
    /// The element form-factor matrix, when `form_factors` asked for it.
    pub matrix: Option<FormFactorMatrix>,
    pub stats: Stats,
    /// What was simulated and why.
    pub plan: crate::plan::Plan,
    /// The transport the solve kept, with `keep_transport`.
    pub transport: Option<Transport>,
}

/// Meshes `scene` and solves for radiosity with `params`, steered by `control`. Runs on the
/// current rayon pool.
pub fn solve(scene: &Scene, params: &SolveParams, control: &Control) -> Result<Solved, Error> {
    let start = Instant::now();
    let mesh = subdivide(scene, &params.mesh)?;
    let plan = crate::plan::analyse(scene, params.force_full);
    Ok(solve_meshed(scene, mesh, plan, params, control, start))
}

/// [`solve`] on a mesh made already by [`subdivide`] with `params.mesh` and the scene's plan
/// from [`crate::plan::analyse`] with `params.force_full` (the service makes both while it
/// validates an upload, so that a job it accepts can run and its status can show the plan).
/// `start` is when the caller's clock for `stats` and `time_limit` began.
///
/// With `refine` (adaptive elements, `super::adapt`), the solved mesh's most contrasted
/// elements are halved and the scene solved again, up to `refine` times. Each pass but the
/// last is stopped at [`MARK_TOLERANCE`] (the light's contrasts are in place long before its
/// last bounces are) to mark its elements: if that makes a refined mesh, the pass ends
/// there and the next solves the refined mesh; if not (nothing to mark, or a mesh that would
/// pass the element limit: `adapt::MAX_GROWTH` times the unrefined elements, and
/// `max_elements`), it shoots on to `tolerance` and is the answer, nothing shot twice. The
/// last solve is to `tolerance`, with the same stops as any (`time_limit` counting from
/// `start`). A refined pass that stops short of converged (time limit, shot limit, cancel)
/// is dropped for the pass before it, solved again to `tolerance`. `stats.shots` counts
/// every pass's shots.
pub fn solve_meshed(
    scene: &Scene,
    mesh: Mesh,
    plan: crate::plan::Plan,
    params: &SolveParams,
    control: &Control,
    start: Instant,
) -> Solved {
    let passes = params.refine_passes();
    if passes == 0 {
        return solve_once(scene, mesh, plan, params, control, start, None);
    }
    let limit = (mesh.elements.len() as u64)
        .saturating_mul(super::adapt::MAX_GROWTH)
        .min(params.mesh.max_elements as u64) as usize;
    let mut refinement = Refinement::default();
    let mut shots = 0;
    let mut mesh = mesh;
    let mut solved = None;
    // The pass whose mesh `solved` holds, and the parameters a pass solves with: its finer
    // elements get a finer hemicube where the resolution follows them.
    let mut standing = 0;
    let at_pass = |pass: u32| SolveParams {
        resolution: params.pass_resolution(pass),
        ..*params
    };
    for pass in 0..=passes {
        let mut refined = None;
        let mut decide = |m: &Mesh, s: &Solution| {
            let began = Instant::now();
            let marks =
                super::adapt::mark(scene, m, s, params.refine_contrast, limit, &mut refinement);
            // A cancel while marking does not wait for the refined mesh (~1 s at 260k).
            refined = (marks > 0 && !control.cancelled())
                .then(|| subdivide_refined(scene, &params.mesh, &refinement, limit))
                .and_then(|m| {
                    m.map_err(|e| tracing::debug!(pass, "refined mesh not made: {e}"))
                        .ok()
                });
            tracing::debug!(
                pass,
                elements = m.elements.len(),
                shots = s.shots,
                marks,
                refined = refined.as_ref().map_or(0, |m| m.elements.len()),
                ms = began.elapsed().as_millis() as u64,
                "refinement pass marked"
            );
            refined.is_some()
        };
        let checkpoint = (pass < passes).then(|| Checkpoint {
            at: MARK_TOLERANCE.max(params.tolerance),
            stop: &mut decide,
        });
        let next = solve_once(
            scene,
            mesh,
            plan.clone(),
            &at_pass(pass),
            control,
            start,
            checkpoint,
        );
        shots += next.stats.shots;
        control.progress.carry(next.stats.shots);
        let settled = matches!(
            next.solution.stop,
            Some(StopReason::Converged | StopReason::NoLight)
        );
        if !settled && solved.is_some() {
            break;
        }
        solved = Some(next);
        standing = pass;
        // A refined mesh was made only where the pass stopped, converged, to be refined.
        match refined {
            Some(m) if !control.cancelled() => mesh = m,
            _ => break,
        }
    }
    let mut solved = solved.expect("the first pass always runs");
    // The pass that stands was stopped for its marks: solve it to the tolerance (and keep
    // the nearer of the two, should a stop cut the second short).
    if solved.solution.stop == Some(StopReason::Converged)
        && solved.solution.unshot_fraction > params.tolerance
        && !control.cancelled()
    {
        let again = solve_once(
            scene,
            solved.mesh.clone(),
            plan,
            &at_pass(standing),
            control,
            start,
            None,
        );
        shots += again.stats.shots;
        control.progress.carry(again.stats.shots);
        if again.solution.unshot_fraction <= solved.solution.unshot_fraction {
            solved = again;
        }
    }
    // A cancel between passes leaves a pass that converged only to choose its marks.
    if control.cancelled() {
        solved.solution.stop = Some(StopReason::Cancelled);
    }
    solved.stats.shots = shots;
    solved.solution.shots = shots;
    solved
}

/// The tolerance of a refinement pass that only chooses the next marks: 1% of the emitted
/// power left unshot, when the direct light and the first bounces, which make the contrasts
/// that are marked, are in place.
const MARK_TOLERANCE: f64 = 1e-2;

/// One solve of `mesh`: [`solve_meshed`] without refinement (a shooting solve asks
/// `checkpoint` whether to end early).
fn solve_once(
    scene: &Scene,
    mesh: Mesh,
    plan: crate::plan::Plan,
    params: &SolveParams,
    control: &Control,
    start: Instant,
    checkpoint: Option<Checkpoint>,
) -> Solved {
    // Closed-form shots: nothing can hide anything, and the analytic transfer needs only the
    // hemicube's visibility, which is then always full.
    let closed_form =
        !plan.effects.occlusion && params.transfer == Transfer::Analytic && !params.form_factors;
    let prepared = Prepared::with_mesh(mesh, params, !closed_form, control);
    let (mesh, vis, workspaces) = (&prepared.mesh, &prepared.vis, &prepared.workspaces);
    let keep = params.keep_transport && !params.form_factors;
    let spans = vis.element_spans();
    let factors = super::direct::light_factors(scene, mesh, vis, &spans);
    let direct = super::direct::irradiance_from(&scene.lights, &factors, mesh.elements.len());
    let mut problem = Problem::with_direct(scene, mesh, Some(vis), direct, spans);
    problem.follow(&plan);
    problem.closed_form = closed_form;
    control.progress.set_stage(if params.form_factors || keep {
        Stage::FormFactors
    } else {
        Stage::Shooting
    });
    let mut transport = None;
    let (solution, matrix, ff_ms) = if keep {
        let lights = scene.lights.len();
        let kept = super::transport::build(
            &problem, params, workspaces, factors, lights, control, start,
        );
        let ff_ms = start.elapsed().as_secs_f64() * 1e3;
        control.progress.set_stage(Stage::Shooting);
        let solution = match &kept {
            Some(t) => super::transport::solve(&problem, params, t, control, start),
            None => {
                let mut s = problem.initial_solution();
                s.stop = Some(super::StopReason::Cancelled);
                s
            }
        };
        transport = kept;
        (solution, None, ff_ms)
    } else if params.form_factors {
        let keep_going = |_: usize| !control.cancelled();
        let matrix = element_rows(mesh, vis, workspaces, &keep_going, &|_| {});
        let ff_ms = start.elapsed().as_secs_f64() * 1e3;
        let mut solution = gauss_seidel(&problem, &matrix, params, control, start);
        if control.cancelled() {
            solution.stop = Some(super::StopReason::Cancelled);
        }
        (solution, Some(matrix), ff_ms)
    } else {
        (
            shoot(&problem, params, workspaces, control, start, checkpoint),
            None,
            0.0,
        )
    };
    let stats = Stats {
        form_factor_ms: ff_ms,
        shots: solution.shots,
        solve_ms: start.elapsed().as_secs_f64() * 1e3 - ff_ms,
        ..prepared.stats(params)
    };
    Solved {
        mesh: prepared.mesh,
        solution,
        matrix,
        stats,
        plan,
        transport,
    }
}

/// Solves `scene` (the scene a transport was kept of, its emission and lights changed, its
/// geometry and reflectance not) with `transport`: no BSP tree, no hemicube. `params` are the
/// parent's (the mesh must come out the same: [`Transport::check`] says what differs).
pub fn relight(
    scene: &Scene,
    params: &SolveParams,
    transport: &Transport,
    control: &Control,
) -> Result<Solved, Error> {
    let start = Instant::now();
    let mesh = subdivide(scene, &params.mesh)?;
    let plan = crate::plan::analyse(scene, params.force_full);
    relight_meshed(scene, mesh, plan, params, transport, control, start)
}

/// [`relight`] of a scene meshed already (to `mesh`, with `plan`), as the service's jobs are
/// when they are accepted; `start` is when the relight began.
pub fn relight_meshed(
    scene: &Scene,
    mesh: Mesh,
    plan: crate::plan::Plan,
    params: &SolveParams,
    transport: &Transport,
    control: &Control,
    start: Instant,
) -> Result<Solved, Error> {
    transport
        .check(&mesh, scene.lights.len())
        .map_err(Error::Transport)?;
    // No hemicube: neither a tree nor the delta form factor tables nor the polygons.
    let direct = super::direct::irradiance_from(
        &scene.lights,
        &transport.light_factors,
        mesh.elements.len(),
    );
    let mut problem = Problem::with_direct(scene, &mesh, None, direct, Vec::new());
    problem.follow(&plan);
    control.progress.set_stage(Stage::Shooting);
    let solution = super::transport::solve(&problem, params, transport, control, start);
    let stats = Stats {
        patches: mesh.patches.len(),
        elements: mesh.elements.len(),
        shots: solution.shots,
        solve_ms: start.elapsed().as_secs_f64() * 1e3,
        ..Default::default()
    };
    Ok(Solved {
        mesh,
        solution,
        matrix: None,
        stats,
        plan,
        transport: None,
    })
}
