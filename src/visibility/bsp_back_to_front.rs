//! `bsp-back-to-front`: the painter's algorithm over the BSP tree (farthest first, each
//! polygon overwriting what it covers); form factors are summed after drawing.

use std::sync::Arc;

use super::bsp_ids::BspIds;
use super::{Accum, VisScene, Visibility};
use crate::bsp::Order;
use crate::hemicube::{DeltaTable, Frame};

pub struct BackToFront(BspIds);

impl BackToFront {
    pub fn new(table: Arc<DeltaTable>) -> Self {
        BackToFront(BspIds::new(table))
    }
}

impl Visibility for BackToFront {
    fn form_factors(&mut self, scene: &VisScene, frame: &Frame, out: &mut Accum) {
        let overwrite = |pixels: &mut [u32], id: u32| pixels.fill(id);
        self.0
            .draw(scene, frame, Order::BackToFront, overwrite, out);
    }

    fn hemicube_bytes(&self) -> usize {
        self.0.bytes()
    }
}
