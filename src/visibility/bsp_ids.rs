//! What the two BSP id-buffer methods share: traverse the tree in an order, draw each
//! fragment's spans into the id buffer with a write rule, sum after drawing.

use std::ops::ControlFlow;
use std::sync::Arc;

use super::closed::ShellSides;
use super::idbuffer::{span_form_factor, IdBuffer};
use super::scene::below;
use super::{Accum, VisScene, ABSORBED};
use crate::bsp::Order;
use crate::hemicube::{DeltaTable, Frame, Projector};

/// A hemicube workspace with an id per pixel, drawn over the BSP tree.
pub struct BspIds {
    table: Arc<DeltaTable>,
    projector: Projector,
    ids: IdBuffer,
    stack: Vec<(u32, bool)>,
    sides: ShellSides,
}

impl BspIds {
    pub fn new(table: Arc<DeltaTable>) -> Self {
        let n = table.resolution();
        BspIds {
            projector: Projector::new(n),
            ids: IdBuffer::new(n),
            table,
            stack: Vec::new(),
            sides: ShellSides::default(),
        }
    }

    /// Draws every fragment in `order`, `write(pixels, id)` deciding what a span does to the
    /// ids already there, then sums the delta form factors per id into `out`.
    pub fn draw(
        &mut self,
        scene: &VisScene,
        frame: &Frame,
        order: Order,
        write: impl Fn(&mut [u32], u32),
        out: &mut Accum,
    ) {
        let Self {
            table,
            projector,
            ids,
            stack,
            sides,
        } = self;
        projector.set_noise(scene.noise);
        sides.begin(scene);
        ids.clear();
        let cull = |node: &crate::bsp::Node| below(&node.bounds, frame.apex, frame.n);
        scene.bsp.traverse(frame.apex, order, stack, cull, |f| {
            let poly = &scene.polygons[f.source as usize];
            let points = scene.bsp.fragment_points(f);
            // A convex shell's faces are unordered in the tree: its back faces, hidden from
            // outside it behind its front faces, are skipped there (`closed.rs`).
            if scene.is_convex(poly.shell)
                && sides.hides_back(scene, poly.shell, poly.normal, points[0], frame.apex)
            {
                return ControlFlow::Continue(());
            }
            if let Some(side) = projector.prepare(frame, points, poly.normal) {
                let id = scene.receiver(f.source, side);
                let (mut covered, coverage) = (0.0, out.wants_coverage());
                projector.spans(|s| {
                    if coverage {
                        covered += span_form_factor(table, s);
                    }
                    write(ids.span_mut(s), id);
                });
                if id != ABSORBED && covered > 0.0 {
                    out.add_unoccluded(id, covered);
                }
            }
            ControlFlow::Continue(())
        });
        ids.sum(table, out);
    }

    pub fn bytes(&self) -> usize {
        self.ids.bytes()
    }
}
