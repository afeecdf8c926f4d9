//! `bsp-front-to-back`: nearest first over the BSP tree; a pixel takes the first id written to
//! it; form factors are summed after drawing.

use std::ops::ControlFlow;
use std::sync::Arc;

use super::idbuffer::span_form_factor;
use super::idbuffer::{IdBuffer, EMPTY};
use super::scene::below;
use super::{Accum, VisScene, Visibility, ABSORBED};
use crate::bsp::Order;
use crate::hemicube::{DeltaTable, Frame, Projector};

pub struct FrontToBack {
    table: Arc<DeltaTable>,
    projector: Projector,
    ids: IdBuffer,
    stack: Vec<(u32, bool)>,
}

impl FrontToBack {
    pub fn new(table: Arc<DeltaTable>) -> Self {
        let n = table.resolution();
        FrontToBack {
            projector: Projector::new(n),
            ids: IdBuffer::new(n),
            table,
            stack: Vec::new(),
        }
    }
}

impl Visibility for FrontToBack {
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
            .traverse(frame.apex, Order::FrontToBack, stack, cull, |f| {
                let poly = &scene.polygons[f.source as usize];
                if let Some(side) =
                    projector.prepare(frame, scene.bsp.fragment_points(f), poly.normal)
                {
                    let id = scene.receiver(f.source, side);
                    let mut covered = 0.0;
                    projector.spans(|s| {
                        covered += span_form_factor(table, s);
                        for px in ids.span_mut(s) {
                            if *px == EMPTY {
                                *px = id;
                            }
                        }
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
