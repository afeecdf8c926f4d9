//! Error against wall time on the scenes users bake: every setting a point (the presets and
//! settings one parameter away from one), the Pareto front over them, and the cheapest
//! setting reaching each preset's target.

use std::fmt::Write as _;

use hemibake::params::Quality;

use crate::measure::Bake;
use crate::reference::Report;

/// Which of the reference's errors a study is judged by.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Target {
    /// RMS over surfaces (a flat side of a node) × channels.
    Surface,
    /// RMS over nodes × channels.
    Node,
}

/// One setting's bake against the reference.
pub struct Point {
    pub label: String,
    /// The preset as it stands (no override).
    pub preset: bool,
    /// The preset this setting bakes exactly as (the same elements, shots and errors: the
    /// override changed nothing in this scene); left off the front and the choice.
    pub same_as: Option<String>,
    pub elements: usize,
    pub shots: u64,
    pub seconds: f64,
    pub surface_rms: f64,
    pub surface_max: f64,
    pub node_rms: f64,
    pub node_max: f64,
}

pub struct Study {
    pub name: &'static str,
    /// What the error axis is: "RMS per surface".
    pub measure: &'static str,
    pub target: Target,
    /// The accuracy each preset is to reach (the accuracy issue's figures).
    pub goals: Vec<(Quality, f64)>,
    pub points: Vec<Point>,
}

impl Study {
    pub fn new(
        name: &'static str,
        measure: &'static str,
        target: Target,
        goals: &[(Quality, f64)],
    ) -> Study {
        Study {
            name,
            measure,
            target,
            goals: goals.to_vec(),
            points: Vec::new(),
        }
    }

    pub fn add(&mut self, bake: &Bake, report: &Report) {
        let same_as = self
            .points
            .iter()
            .find(|p| {
                p.preset
                    && !bake.is_preset()
                    && p.elements == bake.solved.mesh.elements.len()
                    && p.shots == bake.solved.solution.shots
                    && p.surface_rms == report.surface_rms
                    && p.node_rms == report.node_rms
            })
            .map(|p| p.label.clone());
        self.points.push(Point {
            label: bake.label(),
            preset: bake.is_preset(),
            same_as,
            elements: bake.solved.mesh.elements.len(),
            shots: bake.solved.solution.shots,
            seconds: bake.seconds,
            surface_rms: report.surface_rms,
            surface_max: report.surface_max,
            node_rms: report.node_rms,
            node_max: report.node_max,
        });
    }

    pub fn error(&self, p: &Point) -> f64 {
        match self.target {
            Target::Surface => p.surface_rms,
            Target::Node => p.node_rms,
        }
    }

    /// The points no other beats in both time and error, quickest first.
    pub fn front(&self) -> Vec<usize> {
        let mut order: Vec<usize> = (0..self.points.len()).collect();
        order.sort_by(|&a, &b| self.points[a].seconds.total_cmp(&self.points[b].seconds));
        let mut best = f64::INFINITY;
        order
            .into_iter()
            .filter(|&k| self.points[k].same_as.is_none())
            .filter(|&k| {
                let e = self.error(&self.points[k]);
                let better = e < best;
                best = best.min(e);
                better
            })
            .collect()
    }

    /// The quickest setting whose error is within `goal`.
    pub fn cheapest(&self, goal: f64) -> Option<&Point> {
        self.points
            .iter()
            .filter(|p| p.same_as.is_none() && self.error(p) <= goal)
            .min_by(|a, b| a.seconds.total_cmp(&b.seconds))
    }

    /// The study's table and what it says of the presets.
    pub fn markdown(&self, md: &mut String) -> std::fmt::Result {
        let front = self.front();
        writeln!(
            md,
            "| setting | elements | shots | wall s | RMS per surface | max per surface | RMS per node | max per node | on the front |"
        )?;
        writeln!(md, "|---|---|---|---|---|---|---|---|---|")?;
        for (k, p) in self.points.iter().enumerate() {
            let name = match &p.same_as {
                _ if p.preset => format!("**{}**", p.label),
                Some(preset) => format!("{} (bakes as `{preset}`)", p.label),
                None => p.label.clone(),
            };
            writeln!(
                md,
                "| {name} | {} | {} | {:.2} | {:.2}% | {:.2}% | {:.2}% | {:.2}% | {} |",
                p.elements,
                p.shots,
                p.seconds,
                100.0 * p.surface_rms,
                100.0 * p.surface_max,
                100.0 * p.node_rms,
                100.0 * p.node_max,
                if front.contains(&k) { "yes" } else { "" }
            )?;
        }
        writeln!(md)?;
        for &(quality, goal) in &self.goals {
            let preset = self
                .points
                .iter()
                .find(|p| p.preset && p.label == quality.name());
            let cheapest = self.cheapest(goal);
            let says = match (preset, cheapest) {
                (Some(p), Some(c)) if std::ptr::eq(p, c) => format!(
                    "`{}` itself ({:.2}% in {:.2} s)",
                    quality.name(),
                    100.0 * self.error(p),
                    p.seconds
                ),
                (preset, Some(c)) => format!(
                    "`{}` ({:.2}% in {:.2} s){}",
                    c.label,
                    100.0 * self.error(c),
                    c.seconds,
                    preset
                        .map(|p| format!(
                            "; `{}` gives {:.2}% in {:.2} s",
                            quality.name(),
                            100.0 * self.error(p),
                            p.seconds
                        ))
                        .unwrap_or_default()
                ),
                (_, None) => "no setting of this sweep".into(),
            };
            writeln!(
                md,
                "- `{}`'s target, {} ≤ {}%: reached first by {says}.",
                quality.name(),
                self.measure,
                100.0 * goal
            )?;
        }
        Ok(())
    }
}

/// The settings one parameter away from a preset, for each study: resolution, element size,
/// tolerance, contact meshing, resampled rows and adaptive elements, the parameters the
/// presets set.
pub mod sweep {
    use hemibake::params::Quality;

    pub type Setting = (Quality, Vec<(&'static str, String)>);

    fn one(q: Quality, k: &'static str, v: &str) -> Setting {
        (q, vec![(k, v.to_string())])
    }

    /// What both scenes sweep: the hemicube's resolution halved or doubled around the
    /// presets, contact meshing off, resampled rows on at `medium` and off at `high`, and
    /// adaptive elements off at `medium` and on (one pass) at `high`.
    fn shared() -> Vec<Setting> {
        use Quality::*;
        vec![
            one(Draft, "resolution", "128"),
            one(Medium, "resolution", "64"),
            one(Medium, "resolution", "256"),
            one(Medium, "contacts", "false"),
            one(Medium, "resample", "true"),
            one(Medium, "refine", "0"),
            one(High, "resolution", "64"),
            one(High, "resolution", "256"),
            one(High, "contacts", "false"),
            one(High, "resample", "false"),
            (
                High,
                vec![("refine", "1".into()), ("refine_contrast", "0.35".into())],
            ),
        ]
    }

    /// Around the Cornell box's presets (run as they stand beside these): the shared
    /// settings, element sizes between the presets' (0.080, 0.048, 0.032), `high`'s at the
    /// defaults' diagonal / 40 (0.024, what `high` meshed with before 2026-12-25) and a looser
    /// tolerance at `high`.
    pub fn cornell(quick: bool) -> Vec<Setting> {
        use Quality::*;
        if quick {
            return vec![one(Medium, "resolution", "64")];
        }
        let mut settings = shared();
        settings.extend([
            one(Draft, "element_size", "0.06"),
            one(Medium, "element_size", "0.035"),
            one(High, "element_size", "0.024"),
            one(High, "tolerance", "3e-3"),
        ]);
        settings
    }

    /// The level's presets, the shared settings around them, and `object_elements` off and
    /// doubled at `medium` and `high` (its `reference` preset is left out: minutes for what
    /// `high` shows).
    pub fn level(quick: bool) -> Vec<Setting> {
        use Quality::*;
        let presets = if quick {
            vec![Draft, Medium]
        } else {
            vec![Draft, Medium, High]
        };
        let mut settings: Vec<Setting> = presets.into_iter().map(|q| (q, vec![])).collect();
        if !quick {
            settings.extend(shared());
            settings.extend([
                one(Medium, "object_elements", "0"),
                one(Medium, "object_elements", "4"),
                one(High, "object_elements", "0"),
                one(High, "object_elements", "8"),
                // The defaults' diagonal / 40 (the hall's diagonal is 36 m).
                one(High, "element_size", "0.9"),
            ]);
        }
        settings
    }
}
