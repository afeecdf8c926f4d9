//! The element form-factor matrix of a scene: mesh, BSP tree, and every row in parallel.

use std::sync::Arc;
use std::time::Instant;

use super::{Control, Stage};
use crate::bake::Stats;
use crate::hemicube::DeltaTable;
use crate::mesh::{subdivide, Mesh};
use crate::params::SolveParams;
use crate::scene::Scene;
use crate::visibility::{
    aggregate_rows, element_rows, hemicube_bytes, Aggregated, FormFactorMatrix, VisScene,
    Workspaces,
};
use crate::Error;

/// The matrix with the mesh it is over.
pub struct FormFactors {
    pub mesh: Mesh,
    pub matrix: FormFactorMatrix,
    pub stats: Stats,
}

/// Meshes `scene` and computes every element's row with `params.method` at
/// `params.resolution`, on the current rayon pool. `progress(done, total)` is called as rows
/// finish (from worker threads).
pub fn form_factors(
    scene: &Scene,
    params: &SolveParams,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<FormFactors, Error> {
    let start = Instant::now();
    let prepared = Prepared::new(scene, params)?;
    let (mesh, vis, workspaces) = (&prepared.mesh, &prepared.vis, &prepared.workspaces);
    let total = mesh.elements.len();
    let tick = Ticker::new(progress, total);
    let matrix = element_rows(mesh, vis, workspaces, &|_| true, &|k| tick.add(k));
    let stats = Stats {
        form_factor_ms: start.elapsed().as_secs_f64() * 1e3,
        ..prepared.stats(params)
    };
    Ok(FormFactors {
        mesh: prepared.mesh,
        matrix,
        stats,
    })
}

/// Counts finished rows (from any worker) and reports `(done, total)` to a progress callback.
struct Ticker<'a> {
    done: std::sync::atomic::AtomicUsize,
    total: usize,
    progress: &'a (dyn Fn(usize, usize) + Sync),
}

impl<'a> Ticker<'a> {
    fn new(progress: &'a (dyn Fn(usize, usize) + Sync), total: usize) -> Self {
        Ticker {
            done: Default::default(),
            total,
            progress,
        }
    }

    fn add(&self, k: usize) {
        let d = self.done.fetch_add(k, std::sync::atomic::Ordering::Relaxed) + k;
        (self.progress)(d, self.total);
    }
}

/// The node-to-node matrix with the mesh it is over.
pub struct SurfaceFormFactors {
    pub mesh: Mesh,
    pub nodes: NodeGroups,
    pub aggregated: Aggregated,
    pub stats: Stats,
}

/// Elements grouped by the glTF node they came from.
#[derive(Clone, Debug, PartialEq)]
pub struct NodeGroups {
    /// Each element's group.
    pub group: Vec<usize>,
    /// Each group's glTF node index and name (`node<index>` where it has none), in node order.
    pub nodes: Vec<(usize, String)>,
}

impl NodeGroups {
    pub fn new(scene: &Scene, mesh: &Mesh) -> Self {
        let mut nodes: Vec<(usize, String)> = scene
            .surfaces
            .iter()
            .map(|s| (s.node, s.node_name.clone()))
            .collect();
        nodes.sort();
        nodes.dedup_by_key(|n| n.0);
        let group = mesh
            .elements
            .iter()
            .map(|e| {
                let node =
                    scene.surfaces[scene.triangles[e.triangle as usize].surface as usize].node;
                nodes.partition_point(|n| n.0 < node)
            })
            .collect();
        NodeGroups { group, nodes }
    }

    /// The visibility scene whose receivers are these groups ([`VisScene::grouped`]).
    pub fn scene(&self, mesh: &Mesh) -> VisScene {
        VisScene::grouped(
            mesh,
            &self.group,
            self.nodes.len(),
            Default::default(),
            &|| false,
        )
        .expect("a build nothing cancels ends with a tree")
    }
}

/// Meshes `scene` and computes the area-weighted node-to-node form factors, streaming element
/// rows into per-node sums (the element matrix is never held). `progress(done, total)` is
/// called as rows finish.
pub fn surface_form_factors(
    scene: &Scene,
    params: &SolveParams,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<SurfaceFormFactors, Error> {
    let start = Instant::now();
    let mesh = subdivide(scene, &params.mesh)?;
    let nodes = NodeGroups::new(scene, &mesh);
    // Rows to nodes: the hemicubes draw each node's merged faces, not its elements.
    let vis = nodes.scene(&mesh);
    let prepared = Prepared::from_parts(mesh, vis, params);
    let total = prepared.mesh.elements.len();
    let tick = Ticker::new(progress, total);
    let aggregated = aggregate_rows(
        &prepared.mesh,
        &prepared.vis,
        &prepared.workspaces,
        &nodes.group,
        nodes.nodes.len(),
        &|k| tick.add(k),
    );
    let stats = Stats {
        form_factor_ms: start.elapsed().as_secs_f64() * 1e3,
        ..prepared.stats(params)
    };
    Ok(SurfaceFormFactors {
        mesh: prepared.mesh,
        nodes,
        aggregated,
        stats,
    })
}

/// What every solve builds first: the mesh, its BSP tree, and the hemicube workspaces.
pub(super) struct Prepared {
    pub mesh: Mesh,
    pub vis: VisScene,
    pub workspaces: Workspaces,
}

impl Prepared {
    pub fn new(scene: &Scene, params: &SolveParams) -> Result<Prepared, Error> {
        Ok(Prepared::with_mesh(
            subdivide(scene, &params.mesh)?,
            params,
            true,
            &Control::default(),
        ))
    }

    /// Builds on a mesh made already (by [`subdivide`] with `params.mesh`); the BSP tree only
    /// when `tree` (hemicubes will be drawn). A cancel during the tree's build stops it at once
    /// and leaves the scene without a tree: the solve that follows sees the cancel before its
    /// first shot.
    pub fn with_mesh(mesh: Mesh, params: &SolveParams, tree: bool, control: &Control) -> Prepared {
        let vis = if tree {
            control.progress.set_stage(Stage::Bsp);
            let cancelled = || control.cancelled();
            VisScene::cancellable(&mesh, Default::default(), &cancelled)
                .unwrap_or_else(|| VisScene::without_tree(&mesh))
        } else {
            VisScene::without_tree(&mesh)
        };
        Prepared::from_parts(mesh, vis, params)
    }

    /// With the visibility scene built already.
    fn from_parts(mesh: Mesh, vis: VisScene, params: &SolveParams) -> Prepared {
        let table = Arc::new(DeltaTable::new(params.resolution as usize));
        let workspaces = Workspaces::new(params.method, table, vis.receivers);
        Prepared {
            mesh,
            vis,
            workspaces,
        }
    }

    /// The statistics known before solving (and the workspaces made so far).
    pub fn stats(&self, params: &SolveParams) -> Stats {
        Stats {
            patches: self.mesh.patches.len(),
            elements: self.mesh.elements.len(),
            bsp_fragments: self.vis.bsp.fragments.len(),
            bsp_depth: self.vis.bsp.depth,
            hemicube_bytes: hemicube_bytes(params.method, params.resolution as usize),
            workspaces: self.workspaces.created(),
            ..Default::default()
        }
    }
}
