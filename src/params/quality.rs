//! Quality presets: named settings for resolution, element size, samples and tolerance,
//! chosen from the accuracy-vs-time study (`docs/accuracy.md`). Explicit parameters override
//! a preset's values one by one.

use serde::Serialize;

use super::ParamError;

/// A preset, cheapest first.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Quality {
    /// A look at the light in seconds: coarse elements, a small hemicube.
    Draft,
    /// Coarser elements and hemicube, refined once where the light is steep: a quick look
    /// with the shadows in place.
    Medium,
    /// Elements of 1/30 of the scene with the API defaults' tolerance: every surface's mean
    /// light within a few percent.
    High,
    /// Fine elements, a large hemicube and a tight tolerance: what the others are measured
    /// against.
    Reference,
}

/// What a preset sets. Each preset is the cheapest setting of the study (`docs/accuracy.md`,
/// "Error against wall time") reaching its accuracy on both the Cornell box and the sky-lit
/// level against the path tracer: `medium` 2% RMS per surface on the box and 3% per node on
/// the level, `high` 1% (every surface within 3%) and 1.5%. `high` at N = 128 and diag / 30
/// rather than N = 256 and diag / 40 (2026-12-25): the box 0.54% per surface in 2.7 s against
/// 0.52% in 11.9 s, the level 1.22% per node against 1.16%. `medium` stays at N = 128: at 64
/// its first pass marks the hemicube's noise and its baked colours are further from the
/// probes (README, "`high` re-derived from the sweep").
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Preset {
    pub resolution: u32,
    /// Turn each shot's hemicube by a seeded angle: on in every preset, because it cuts the
    /// aliasing of small receivers several-fold at no cost (the study's closed-cube table).
    pub rotate: bool,
    /// `element_size` = bounding-box diagonal / this.
    pub elements_per_diagonal: f64,
    /// `object_elements`: a node is meshed at most at its own diagonal / this, so an object
    /// small beside the scene (a 0.65 m crate in a 35 m hall, whose `high` elements are
    /// 1.2 m: three elements to a face) gets elements that resolve the light across it. From
    /// `medium` (2) and `high` (4). Against the path-traced reference, the sky-lit hall per
    /// node and per surface: `medium` 2.55% / 14.7% → 2.29% / 4.96% (1.2 → 1.4 s), `high`
    /// 1.43% / 5.69% → 1.10% / 2.78% (22 → 25 s; 8: 0.97% / 1.69% in 55 s); the worst
    /// surface, crate_10's side 3.4 cm from crate_7, +86% → +27% in red at `high` (50,000
    /// paths; the largest surface error at 200,000 is 33%): it had four elements, one with
    /// its centroid in the open strip beside the gap and part of it in the gap. The
    /// Cornell box's blocks are large enough already (no element changes at `high`). Off at
    /// `draft`. (An earlier test at `medium`, before the near receivers were taken element
    /// by element, found 6 doubling the time and leaving the crates dark.)
    pub object_elements: f64,
    pub samples: u32,
    /// `resample`: one-point rows that their near receivers' element transfers disagree
    /// with are drawn again from four points (`solver::shoot::ROW_MISMATCH`). From `high`:
    /// at `medium`, per node against the path-traced reference on the sky-lit hall, it made
    /// it worse before `object_elements` (2.55% → 3.28% RMS), and with it gains little for
    /// twice the time (2.29% → 2.19%, 2.1 → 4.5 s).
    pub resample: bool,
    pub tolerance: f64,
    /// `refine` and `refine_contrast` (adaptive elements): one pass at 0.35 from `medium`
    /// only. Against the path-traced reference (README: Adaptive elements), the sky-lit hall
    /// at `medium`, per surface RMS / max and per node: 5.07% / 34.0% / 2.44% → 3.75% /
    /// 20.9% / 2.12% (2.2 → 6.5 s), as baked per point 14.2% → 10.5% (uniform elements of
    /// a quarter of the size, 7.6 times as many: 10.5%); the Cornell box, as baked per point
    /// 1.87% → 1.48%, per surface 0.71% → 0.81% RMS (within its probes' noise; 0.45 → 1.3
    /// s). Not at `high`: the hall gains as much there (per node 1.14% → 0.80%, per surface
    /// max 26.8% → 10.9%) for three times the time (34 → 107 s), and the Cornell box nothing
    /// (0.52% → 0.51%) for 8.6 → 24 s, past the 10 s `high` is held to.
    pub refine: u32,
    pub refine_contrast: f64,
}

impl Quality {
    pub const ALL: [Quality; 4] = [
        Quality::Draft,
        Quality::Medium,
        Quality::High,
        Quality::Reference,
    ];

    pub fn preset(self) -> Preset {
        let (resolution, elements_per_diagonal, object_elements, samples, tolerance) = match self {
            Quality::Draft => (64, 12.0, 0.0, 1, 1e-2),
            Quality::Medium => (128, 20.0, 2.0, 1, 3e-3),
            Quality::High => (128, 30.0, 4.0, 1, 1e-3),
            Quality::Reference => (512, 48.0, 4.0, 1, 1e-4),
        };
        Preset {
            resolution,
            rotate: true,
            elements_per_diagonal,
            object_elements,
            samples,
            resample: matches!(self, Quality::High | Quality::Reference),
            tolerance,
            refine: u32::from(self == Quality::Medium),
            refine_contrast: 0.35,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Quality::Draft => "draft",
            Quality::Medium => "medium",
            Quality::High => "high",
            Quality::Reference => "reference",
        }
    }
}

impl std::str::FromStr for Quality {
    type Err = ParamError;

    fn from_str(s: &str) -> Result<Self, ParamError> {
        Quality::ALL
            .into_iter()
            .find(|q| q.name() == s.trim())
            .ok_or_else(|| ParamError::new("quality", s, "draft, medium, high or reference"))
    }
}
