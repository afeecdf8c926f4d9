//! `bsp-back-to-front`: the painter's algorithm over the BSP tree (farthest first, each
//! polygon overwriting what it covers); form factors are summed after drawing.

use std::ops::ControlFlow;
use std::sync::Arc;

use super::idbuffer::span_form_factor;
use super::idbuffer::IdBuffer;
use super::scene::below;
use super::{Accum, VisScene, Visibility, ABSORBED};
use crate::bsp::Order;
use crate::hemicube::{DeltaTable, Frame, Projector};

pub struct BackToFront {
    table: Arc<DeltaTable>,
    projector: Projector,
    ids: IdBuffer,
    stack: Vec<(u32, bool)>,
}

impl BackToFront {
    pub fn new(table: Arc<DeltaTable>) -> Self {
        let n = table.resolution();
        BackToFront {
            projector: Projector::new(n),
            ids: IdBuffer::new(n),
            table,
            stack: Vec::new(),
        }
    }
}

impl Visibility for BackToFront {
    fn form_factors(&mut self, scene: &VisScene, frame: &Frame, out: &mut Accum) {
        let Self {
            table,
            projector,
            ids,
            stack,
        } = self;
        ids.clear();
        let cull = |b: &_| below(b, frame.apex, frame.n);
        scene
            .bsp
            .traverse(frame.apex, Order::BackToFront, stack, cull, |f| {
                let poly = &scene.polygons[f.source as usize];
                if let Some(side) =
                    projector.prepare(frame, scene.bsp.fragment_points(f), poly.normal)
                {
                    let id = scene.receiver(f.source, side);
                    let mut covered = 0.0;
                    projector.spans(|s| {
                        covered += span_form_factor(table, s);
                        ids.span_mut(s).fill(id);
                    });
                    if id != ABSORBED && covered > 0.0 {
                        out.add_unoccluded(id, covered);
                    }
                }
                ControlFlow::Continue(())
            });
        ids.sum(table, out);
    }

    fn hemicube_bytes(&self) -> usize {
        self.ids.bytes()
    }
}
