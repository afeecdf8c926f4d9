//! The workers: threads that take jobs from the store and solve each on the service's rayon
//! pool, never on the async runtime. Each job runs inside `catch_unwind`, so a panicking job
//! fails alone and the worker goes on with the next.

use std::panic::{self, AssertUnwindSafe};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Instant;

use axum::body::Bytes;
use tracing::{error, info, info_span};

use super::jobs::{Claim, JobInput, JobResult, Jobs, Kept, Outcome, Work};
use super::upload::Preparer;
use crate::bake::{
    bake_glb, form_factor_bytes, form_factor_media_type, write_solution_json, FfData,
};
use crate::params::{Aggregate, Output, SolveParams};
use crate::solver::{relight_meshed, solve_meshed, Control, NodeGroups, Stage};
use crate::visibility::Aggregated;

/// Called on the worker before each solve, with the job's parameters: a hook for embedding
/// and for tests (which use it to make a job panic).
pub type JobHook = Arc<dyn Fn(&SolveParams) + Send + Sync>;

/// Starts `n` worker threads.
pub fn start(
    store: Arc<dyn Jobs>,
    pool: Arc<rayon::ThreadPool>,
    preparer: Arc<Preparer>,
    n: usize,
    hook: Option<JobHook>,
) -> std::io::Result<Vec<JoinHandle<()>>> {
    (0..n)
        .map(|i| {
            let (store, pool, preparer, hook) =
                (store.clone(), pool.clone(), preparer.clone(), hook.clone());
            std::thread::Builder::new()
                .name(format!("hemibake-job-{i}"))
                .spawn(move || work(&*store, &pool, &preparer, hook.as_deref()))
        })
        .collect()
}

fn work(
    store: &dyn Jobs,
    pool: &rayon::ThreadPool,
    preparer: &Preparer,
    hook: Option<&(dyn Fn(&SolveParams) + Send + Sync)>,
) {
    while let Some(Claim { id, work, control }) = store.next() {
        let start = Instant::now();
        // A farm's job arrives as its upload: imported and meshed here first.
        let mut input = match work {
            Work::Ready(input) => *input,
            Work::Upload { upload, given } => {
                match preparer.again(upload, &given, || !control.cancelled()) {
                    Ok(Some(input)) => input,
                    Ok(None) => {
                        store.finish(&id, Outcome::Cancelled, start.elapsed(), None);
                        continue;
                    }
                    Err(e) => {
                        let (_, _, title) = e.spec();
                        let outcome = Outcome::Failed {
                            title: title.into(),
                            detail: format!("its upload could not be prepared here: {e}"),
                        };
                        store.finish(&id, outcome, start.elapsed(), None);
                        continue;
                    }
                }
            }
        };
        let span = info_span!(
            "job",
            %id,
            method = %input.params.method,
            resolution = input.params.resolution,
            elements = input.mesh.elements.len(),
            patches = input.mesh.patches.len(),
        );
        span.in_scope(|| info!("job started"));
        // Held until the job is recorded as finished: the budget covers the run, not the
        // result (which the result budget covers).
        let held = input.reservation.take();
        let input_bytes = input.heap_bytes();
        let interval = crate::meter::Interval::begin();
        let outcome = pool.install(|| {
            let _entered = span.enter();
            panic::catch_unwind(AssertUnwindSafe(|| execute(input, &control, hook))).unwrap_or_else(
                |payload| {
                    error!(panic = %panic_message(&*payload), "job panicked");
                    Outcome::Failed {
                        title: "Internal error".into(),
                        detail: format!(
                            "the solver failed unexpectedly (a panic); the server log has the \
                             cause under job {id}"
                        ),
                    }
                },
            )
        });
        span.in_scope(|| {
            let ms = start.elapsed().as_millis() as u64;
            match &outcome {
                Outcome::Succeeded { stats, stop, .. } => info!(
                    status = "succeeded",
                    ms,
                    shots = stats.shots,
                    form_factor_ms = stats.form_factor_ms as u64,
                    solve_ms = stats.solve_ms as u64,
                    stop = ?stop,
                    "job finished"
                ),
                Outcome::Failed { .. } => info!(status = "failed", ms, "job finished"),
                Outcome::Cancelled => info!(status = "cancelled", ms, "job finished"),
            }
        });
        let peak = interval.map(|i| {
            let start = i.start() as u64;
            input_bytes + (i.end() as u64).saturating_sub(start)
        });
        control.progress.set_stage(Stage::Done);
        store.finish(&id, outcome, start.elapsed(), peak);
        drop(held);
    }
}

fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "non-text panic payload".into())
}

/// Solves one job and encodes its downloads.
fn execute(
    input: JobInput,
    control: &Control,
    hook: Option<&(dyn Fn(&SolveParams) + Send + Sync)>,
) -> Outcome {
    if let Some(hook) = hook {
        hook(&input.params);
    }
    let JobInput {
        scene,
        mesh,
        params,
        plan,
        relight: parent,
        ..
    } = input;
    let mut solved = match &parent {
        // A relight's mesh (made when it was accepted) is its parent's: the transport checks.
        Some((_, transport)) => match relight_meshed(
            &scene,
            mesh,
            plan,
            &params,
            transport,
            control,
            Instant::now(),
        ) {
            Ok(solved) => solved,
            Err(e) => {
                return Outcome::Failed {
                    title: "Relight failed".into(),
                    detail: e.to_string(),
                }
            }
        },
        None => solve_meshed(&scene, mesh, plan, &params, control, Instant::now()),
    };
    if control.cancelled() {
        return Outcome::Cancelled;
    }
    control.progress.set_stage(Stage::Encoding);
    let encode = || -> Result<JobResult, String> {
        let (body, content_type) = match params.output {
            Output::Gltf | Output::Lightmap => {
                (bake_glb(&scene, &params, &solved), "model/gltf-binary")
            }
            Output::Json => {
                let mut out = Vec::new();
                write_solution_json(&scene, &params, &solved, &mut out)
                    .map_err(|e| e.to_string())?;
                (out, "application/json")
            }
        };
        let form_factors = match &solved.matrix {
            Some(m) => {
                let (scene, mesh, stats) = (&scene, &solved.mesh, &solved.stats);
                let bytes = match params.aggregate {
                    Aggregate::None => {
                        form_factor_bytes(scene, &params, mesh, FfData::Elements(m), stats)
                    }
                    Aggregate::Node => {
                        let nodes = NodeGroups::new(scene, mesh);
                        let agg = Aggregated::from_matrix(mesh, &nodes.group, nodes.nodes.len(), m);
                        let data = FfData::Surfaces(&nodes, &agg);
                        form_factor_bytes(scene, &params, mesh, data, stats)
                    }
                }
                .map_err(|e| e.to_string())?;
                Some((Bytes::from(bytes), form_factor_media_type(params.ff_format)))
            }
            None => None,
        };
        Ok(JobResult {
            body: Bytes::from(body),
            content_type,
            form_factors,
            kept: None,
            cameras: scene.cameras.clone(),
        })
    };
    let encoded = encode();
    // What a relight of this job starts from: its scene and its transport (a relight's is
    // its parent's).
    let transport = parent
        .map(|(_, t)| t)
        .or_else(|| solved.transport.take().map(Arc::new));
    match encoded {
        Ok(mut result) => {
            result.kept = transport.map(|transport| Kept {
                scene: Arc::new(scene),
                transport,
            });
            Outcome::Succeeded {
                result,
                stats: solved.stats,
                stop: solved.solution.stop,
                warnings: solved
                    .solution
                    .shortfall(params.tolerance)
                    .into_iter()
                    .collect(),
            }
        }
        Err(e) => Outcome::Failed {
            title: "Internal error".into(),
            detail: format!("the result could not be encoded: {e}"),
        },
    }
}
