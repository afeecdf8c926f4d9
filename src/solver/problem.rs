//! The per-element data a solve needs, gathered once from the scene.

use super::{Energy, Solution, StopReason};
use crate::mesh::Mesh;
use crate::scene::Scene;
use crate::visibility::VisScene;

pub struct Problem<'a> {
    pub mesh: &'a Mesh,
    pub vis: &'a VisScene,
    pub reflectance: Vec<[f64; 3]>,
    pub emission: Vec<[f64; 3]>,
}

impl<'a> Problem<'a> {
    pub fn new(scene: &Scene, mesh: &'a Mesh, vis: &'a VisScene) -> Problem<'a> {
        let material =
            |e: &crate::mesh::Element| scene.material_of(&scene.triangles[e.triangle as usize]);
        Problem {
            mesh,
            vis,
            reflectance: mesh
                .elements
                .iter()
                .map(|e| material(e).reflectance)
                .collect(),
            emission: mesh.elements.iter().map(|e| material(e).emission).collect(),
        }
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
            irradiance: vec![[0.0; 3]; self.mesh.elements.len()],
            energy: Energy {
                emitted,
                unshot: emitted,
                ..Default::default()
            },
            unshot_fraction: 1.0,
            ..Default::default()
        };
        if emitted <= 0.0 {
            s.stop = Some(StopReason::NoLight);
            s.unshot_fraction = 0.0;
            s.energy.unshot = 0.0;
            s.history = vec![0.0];
        }
        s
    }
}
