//! `zbuffer`: the classical hemicube. Polygons in any order (here: element order, no BSP),
//! an id and an f32 inverse depth per pixel, interpolated along each span; form factors are
//! summed after drawing.

use std::sync::Arc;

use super::idbuffer::span_form_factor;
use super::idbuffer::IdBuffer;
use super::{Accum, VisScene, Visibility, ABSORBED};
use crate::hemicube::{DeltaTable, Frame, Projector, FACES};

pub struct ZBuffer {
    table: Arc<DeltaTable>,
    projector: Projector,
    ids: IdBuffer,
    /// Inverse depth per pixel (larger is nearer; 0 is nothing).
    depth: [Vec<f32>; 5],
}

impl ZBuffer {
    pub fn new(table: Arc<DeltaTable>) -> Self {
        let n = table.resolution();
        let depth = FACES.map(|f| vec![0.0; f.rows(n) * n]);
        ZBuffer {
            projector: Projector::new(n),
            ids: IdBuffer::new(n),
            depth,
            table,
        }
    }
}

impl Visibility for ZBuffer {
    fn form_factors(&mut self, scene: &VisScene, frame: &Frame, out: &mut Accum) {
        let Self {
            table,
            projector,
            ids,
            depth,
        } = self;
        projector.set_noise(scene.noise);
        let n = table.resolution();
        ids.clear();
        depth.iter_mut().for_each(|d| d.fill(0.0));
        for (pi, poly) in scene.polygons.iter().enumerate() {
            let Some(side) = projector.prepare(frame, &poly.corners, poly.normal) else {
                continue;
            };
            let id = scene.receiver(pi as u32, side);
            let planes = FACES.map(|f| projector.inverse_depth(f));
            let (mut covered, coverage) = (0.0, out.wants_coverage());
            projector.spans(|s| {
                if coverage {
                    covered += span_form_factor(table, s);
                }
                let k = planes[s.face.index()];
                let mut w = k.x * (s.c0 as f64 + 0.5) + k.y * (s.row as f64 + 0.5) + k.z;
                let at = s.row * n;
                let zs = &mut depth[s.face.index()][at + s.c0..at + s.c1];
                for (z, px) in zs.iter_mut().zip(ids.span_mut(s)) {
                    let wf = w as f32;
                    if wf > *z {
                        *z = wf;
                        *px = id;
                    }
                    w += k.x;
                }
            });
            if id != ABSORBED && covered > 0.0 {
                out.add_unoccluded(id, covered);
            }
        }
        ids.sum(table, out);
    }

    fn hemicube_bytes(&self) -> usize {
        self.ids.bytes() + self.depth.iter().map(|d| d.len() * 4).sum::<usize>()
    }
}
