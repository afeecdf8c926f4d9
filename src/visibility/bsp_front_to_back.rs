//! `bsp-front-to-back`: nearest first over the BSP tree; a pixel takes the first id written to
//! it; form factors are summed after drawing.

use std::sync::Arc;

use super::bsp_ids::BspIds;
use super::idbuffer::EMPTY;
use super::{Accum, VisScene, Visibility};
use crate::bsp::Order;
use crate::hemicube::{DeltaTable, Frame};

pub struct FrontToBack(BspIds);

impl FrontToBack {
    pub fn new(table: Arc<DeltaTable>) -> Self {
        FrontToBack(BspIds::new(table))
    }
}

impl Visibility for FrontToBack {
    fn form_factors(&mut self, scene: &VisScene, frame: &Frame, out: &mut Accum) {
        let write_free = |pixels: &mut [u32], id: u32| {
            for px in pixels.iter_mut().filter(|px| **px == EMPTY) {
                *px = id;
            }
        };
        self.0
            .draw(scene, frame, Order::FrontToBack, write_free, out);
    }

    fn hemicube_bytes(&self) -> usize {
        self.0.bytes()
    }
}
