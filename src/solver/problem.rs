//! The per-element data a solve needs, gathered once from the scene.

use super::{Energy, Solution, StopReason};
use crate::mesh::Mesh;
use crate::scene::Scene;
use crate::visibility::VisScene;

pub struct Problem<'a> {
    pub mesh: &'a Mesh,
    /// The polygons rows are drawn against; none for a solve on a kept transport's rows.
    pub vis: Option<&'a VisScene>,
    pub reflectance: Vec<[f64; 3]>,
    /// Each element's source radiance: its own emission plus what it reflects of the
    /// punctual lights' direct light, `L_emit + ρ E_direct / π`. Both solvers solve
    /// `L = source + ρ Σ F L` with it.
    pub emission: Vec<[f64; 3]>,
    /// Illuminance from the punctual lights on each element's front (part of `irradiance`).
    pub direct: Vec<[f64; 3]>,
    /// Channels solved: 3, or 1 when everything is grey (channel 0 is copied to the others).
    pub channels: usize,
    /// Nothing reflects: every source shoots once, whatever the tolerance.
    pub direct_only: bool,
    /// Nothing can hide anything: shots are closed forms, no hemicube is drawn.
    pub closed_form: bool,
    /// Each element's polygons in `vis` ([`VisScene::element_spans`]).
    pub spans: Vec<(u32, u32)>,
    /// Sample points per side of a heavy patch's shots ([`super::shoot::heavy_side`]).
    pub heavy_side: usize,
}

impl<'a> Problem<'a> {
    /// The problem of `scene`'s materials with `direct` as the punctual lights' illuminance
    /// on each element (and `spans`, each element's polygons in `vis`, or empty where no
    /// hemicube or segment will be drawn).
    pub fn with_direct(
        scene: &Scene,
        mesh: &'a Mesh,
        vis: Option<&'a VisScene>,
        direct: Vec<[f64; 3]>,
        spans: Vec<(u32, u32)>,
    ) -> Problem<'a> {
        use rayon::prelude::*;
        let looks: Vec<([f64; 3], [f64; 3])> = (0..mesh.elements.len())
            .into_par_iter()
            .map(|i| mesh.element_look(scene, i))
            .collect();
        let reflectance: Vec<[f64; 3]> = looks.iter().map(|l| l.0).collect();
        let emission = looks
            .iter()
            .zip(&direct)
            .map(|((rho, own), d)| {
                std::array::from_fn(|c| own[c] + rho[c] * d[c] / std::f64::consts::PI)
            })
            .collect();
        Problem {
            mesh,
            vis,
            reflectance,
            emission,
            direct,
            channels: 3,
            direct_only: false,
            closed_form: false,
            spans,
            heavy_side: super::shoot::heavy_side(mesh),
        }
    }

    /// Takes from the solve plan what it lets the solver skip: two of three channels where
    /// everything is grey, every bounce after the first where nothing reflects.
    pub fn follow(&mut self, plan: &crate::plan::Plan) {
        self.channels = if plan.effects.colour { 3 } else { 1 };
        self.direct_only = !plan.effects.interreflection;
    }

    /// Σ A · L_emit over the three channels.
    pub fn emitted_power(&self) -> f64 {
        self.mesh
            .elements
            .iter()
            .zip(&self.emission)
            .map(|(e, l)| e.area * (l[0] + l[1] + l[2]))
            .sum()
    }

    /// Where every solve starts: radiosity = emission, nothing received, all emitted power
    /// unshot; stopped already (`NoLight`, history `[0]`) when nothing emits. The history is
    /// otherwise empty for the solver to fill.
    pub fn initial_solution(&self) -> Solution {
        let emitted = self.emitted_power();
        let mut s = Solution {
            radiosity: self.emission.clone(),
            irradiance: self.direct.clone(),
            energy: Energy {
                emitted,
                unshot: emitted,
                ..Default::default()
            },
            unshot_fraction: 1.0,
            ..Default::default()
        };
        if emitted <= 0.0 {
            // Punctual light on surfaces that reflect none of it is direct light only.
            let lit = self.direct.iter().any(|d| d.iter().any(|&e| e > 0.0));
            s.stop = Some(if lit {
                StopReason::Converged
            } else {
                StopReason::NoLight
            });
            s.unshot_fraction = 0.0;
            s.energy.unshot = 0.0;
            s.history = vec![0.0];
        }
        s
    }
}

impl Problem<'_> {
    /// The polygons to draw rows against.
    pub fn vis(&self) -> &VisScene {
        self.vis
            .expect("rows are drawn only in a solve that has the scene's polygons")
    }
}
