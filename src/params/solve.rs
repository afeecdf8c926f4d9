//! Raw parameters (text, as a query string or a command line gives them) and their validation.

use serde::Serialize;

use super::{Method, ParamError};
use crate::mesh::MeshParams;

/// Smallest and largest hemicube resolution (API.md). 4096 keeps the shared delta form
/// factor tables at 128 MiB and a Z-buffer hemicube at 384 MiB.
pub const MIN_RESOLUTION: u32 = 8;
pub const MAX_RESOLUTION: u32 = 4096;
const DEFAULT_RESOLUTION: u32 = 256;
const DEFAULT_TOLERANCE: f64 = 1e-3;
const DEFAULT_BATCH: u32 = 8;
/// Neighbours whose irradiance differs by a fifth are refined by default: a shadow's edge or
/// a contact, not the gentle fall-off across a lit wall (which a quarter of the element
/// size changes by a few percent).
pub const DEFAULT_REFINE_CONTRAST: f64 = 0.2;
const MAX_BATCH: u32 = 256;
const MAX_SAMPLES_PER_SIDE: u32 = 8;

/// Every parameter name, as API.md spells it (the CLI uses them kebab-cased).
pub const NAMES: &[&str] = &[
    "method",
    "resolution",
    "element_size",
    "patch_size",
    "object_elements",
    "tolerance",
    "max_shots",
    "time_limit",
    "samples",
    "rotate",
    "seed",
    "batch",
    "transfer",
    "form_factors",
    "exposure",
    "output",
    "aggregate",
    "ff_format",
    "force_full",
    "quality",
    "keep_transport",
    "lightmap_texels",
    "refine",
    "refine_contrast",
    "contacts",
    "resample",
];

/// Parameters as they arrive: text, unvalidated; `None` means "the default".
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RawParams {
    pub method: Option<String>,
    pub resolution: Option<String>,
    pub element_size: Option<String>,
    pub patch_size: Option<String>,
    pub object_elements: Option<String>,
    pub tolerance: Option<String>,
    pub max_shots: Option<String>,
    pub time_limit: Option<String>,
    pub samples: Option<String>,
    pub rotate: Option<String>,
    pub seed: Option<String>,
    pub batch: Option<String>,
    pub transfer: Option<String>,
    pub form_factors: Option<String>,
    pub exposure: Option<String>,
    pub output: Option<String>,
    pub aggregate: Option<String>,
    pub ff_format: Option<String>,
    pub force_full: Option<String>,
    pub quality: Option<String>,
    pub keep_transport: Option<String>,
    pub lightmap_texels: Option<String>,
    pub refine: Option<String>,
    pub refine_contrast: Option<String>,
    pub contacts: Option<String>,
    pub resample: Option<String>,
}

/// How radiosity maps to the clamped `COLOR_0` of the baked file.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Exposure {
    /// The brightest non-emitting element maps to 1.
    Auto,
    /// `COLOR_0 = clamp(radiosity × k)`.
    Fixed(f64),
}

/// How a shot's hemicube form factor `F(i → j)` becomes the receiver's `F(j → i)`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Transfer {
    /// Reciprocity through closed forms: `F(i → j) · F(x_j → P_i) / F(x_i → E_j)`, with the
    /// point-to-polygon factors in closed form; right in the near field, where a point
    /// hemicube at the shooter misjudges nearby receivers.
    #[default]
    Analytic,
    /// The classical `F(i → j) · A_i / A_j`.
    Hemicube,
}

/// What a job's result is.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Output {
    #[default]
    Gltf,
    Json,
    /// The baked asset with the light in lightmaps (`MOZ_lightmap`) instead of vertex colours.
    Lightmap,
}

/// How form factors are reported.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Aggregate {
    /// Element to element (the CSR matrix).
    #[default]
    None,
    /// glTF node to glTF node: the area-weighted surface-to-surface matrix.
    Node,
}

/// The encoding of form-factor output.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum FfFormat {
    #[default]
    Json,
    /// A safetensors file: the CSR arrays (or the surface matrix) as tensors, for numpy and
    /// PyTorch users with large scenes.
    Safetensors,
}

/// The validated settings of one solve.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct SolveParams {
    pub method: Method,
    /// Top face N × N pixels, side faces N × N/2; even, 8..=4096.
    pub resolution: u32,
    /// `resolution` was not given, so it follows the element size: each refinement pass,
    /// whose finest elements are half the last's, doubles it ([`SolveParams::pass_resolution`]).
    #[serde(skip)]
    pub resolution_follows: bool,
    #[serde(flatten)]
    pub mesh: MeshParams,
    /// Stop when unshot power < tolerance × emitted power; in (0, 1).
    pub tolerance: f64,
    pub max_shots: Option<u64>,
    /// Seconds of solving before the solver stops where it is.
    pub time_limit: Option<f64>,
    /// Hemicube sample points per shooting patch: n² for n = 1..=8, at the centroids of the
    /// patch's n² congruent sub-triangles.
    pub samples: u32,
    /// With one sample point, draw a row again from 2 × 2 points where its near receivers'
    /// element transfers disagree with its hemicube (`solver::shoot::ROW_MISMATCH`).
    pub resample: bool,
    /// Turn each shot's hemicube by a pseudo-random angle about the normal (from `seed`).
    pub rotate: bool,
    pub seed: u64,
    /// Patches shot together, their hemicubes computed in parallel (1 = strictly one at a
    /// time). Results depend on `batch`, not on the number of cores.
    pub batch: u32,
    pub transfer: Transfer,
    /// Compute every element's form-factor row and solve by Gauss–Seidel instead of shooting.
    pub form_factors: bool,
    pub exposure: Exposure,
    pub output: Output,
    /// Form factors per element or per glTF node; `node` implies `form_factors`.
    pub aggregate: Aggregate,
    /// `safetensors` implies `form_factors`.
    pub ff_format: FfFormat,
    /// Simulate every effect even where the plan would skip it (for checking).
    pub force_full: bool,
    /// Keep the transport (every patch's row, each light's factors) for relighting
    /// (`solver::Transport`); the solve then uses the kept rows.
    pub keep_transport: bool,
    /// Lightmap texels per scene unit (`output = lightmap`); `None`: about 2²⁰ texels over the
    /// scene, shared out by area.
    pub lightmap_texels: Option<f64>,
    /// The preset the unset parameters came from, if any.
    pub quality: Option<super::Quality>,
    /// Adaptive elements: after the solve, elements whose irradiance differs from a
    /// neighbour's by more than `refine_contrast` are halved and the scene solved again, up
    /// to this many times (0 = off; at most [`crate::mesh::MAX_LEVELS`]). Only a bake
    /// refines: not a form-factor job (its rows are per triangle), not one that keeps its
    /// transport (a relight must mesh as its parent did), not with `element_size = 0`.
    pub refine: u32,
    /// The relative irradiance difference between neighbouring elements (on one surface,
    /// within 30°) above which both are refined; in (0, 1).
    pub refine_contrast: f64,
}

impl SolveParams {
    /// The hemicube resolution of refinement pass `pass` (0: the unrefined mesh), whose
    /// finest elements are `element_size / 2^pass`: `resolution` when it was given, else
    /// doubled per pass as [`followed_resolution`] doubles it per halving.
    pub fn pass_resolution(&self, pass: u32) -> u32 {
        if self.resolution_follows {
            followed_resolution(self.resolution, f64::from(1u32 << pass.min(16)), 1.0)
        } else {
            self.resolution
        }
    }

    /// The finest resolution any pass of this solve uses.
    pub fn max_resolution(&self) -> u32 {
        self.pass_resolution(self.refine_passes())
    }

    /// How many refinement passes this solve makes: `refine`, where it applies at all.
    pub fn refine_passes(&self) -> u32 {
        if self.form_factors || self.keep_transport || self.mesh.element_size == 0.0 {
            0
        } else {
            self.refine
        }
    }
}

impl RawParams {
    /// Collects `name = value` pairs (a query string), refusing unknown names.
    pub fn from_pairs<'a>(
        pairs: impl IntoIterator<Item = (&'a str, &'a str)>,
    ) -> Result<Self, ParamError> {
        let mut raw = RawParams::default();
        for (k, v) in pairs {
            let slot = raw
                .slot(k)
                .ok_or_else(|| ParamError::Unknown(k.to_string()))?;
            if slot.replace(v.to_string()).is_some() {
                return Err(ParamError::Repeated(k.to_string()));
            }
        }
        Ok(raw)
    }

    /// The parameters given, as `(name, value)` pairs in [`NAMES`] order: what
    /// [`from_pairs`](Self::from_pairs) reads back.
    pub fn pairs(&self) -> Vec<(&'static str, String)> {
        let mut copy = self.clone();
        NAMES
            .iter()
            .filter_map(|&n| copy.slot(n).and_then(Option::take).map(|v| (n, v)))
            .collect()
    }

    fn slot(&mut self, name: &str) -> Option<&mut Option<String>> {
        Some(match name {
            "method" => &mut self.method,
            "resolution" => &mut self.resolution,
            "element_size" => &mut self.element_size,
            "patch_size" => &mut self.patch_size,
            "object_elements" => &mut self.object_elements,
            "tolerance" => &mut self.tolerance,
            "max_shots" => &mut self.max_shots,
            "time_limit" => &mut self.time_limit,
            "samples" => &mut self.samples,
            "rotate" => &mut self.rotate,
            "seed" => &mut self.seed,
            "batch" => &mut self.batch,
            "transfer" => &mut self.transfer,
            "form_factors" => &mut self.form_factors,
            "exposure" => &mut self.exposure,
            "output" => &mut self.output,
            "aggregate" => &mut self.aggregate,
            "ff_format" => &mut self.ff_format,
            "force_full" => &mut self.force_full,
            "quality" => &mut self.quality,
            "keep_transport" => &mut self.keep_transport,
            "lightmap_texels" => &mut self.lightmap_texels,
            "refine" => &mut self.refine,
            "refine_contrast" => &mut self.refine_contrast,
            "contacts" => &mut self.contacts,
            "resample" => &mut self.resample,
            _ => return None,
        })
    }

    /// Validates every value; mesh sizes default from the scene's bounding-box diagonal.
    pub fn validate(&self, bounds_diagonal: f64) -> Result<SolveParams, ParamError> {
        let method = match &self.method {
            Some(m) => m.parse()?,
            None => Method::default(),
        };
        let quality: Option<super::Quality> =
            self.quality.as_deref().map(str::parse).transpose()?;
        let preset = quality.map(super::Quality::preset);
        let size = |name: &'static str, v: &Option<String>| -> Result<Option<f64>, ParamError> {
            v.as_deref()
                .map(|s| number(name, s, "a finite number ≥ 0 (scene units)"))
                .transpose()
        };
        let element_size = size("element_size", &self.element_size)?
            .or_else(|| preset.map(|p| bounds_diagonal / p.elements_per_diagonal));
        let mesh = MeshParams::resolve(
            element_size,
            size("patch_size", &self.patch_size)?,
            bounds_diagonal,
        )?;
        let object_elements = match &self.object_elements {
            Some(k) => {
                let want = "a number ≥ 0 of elements per node's diagonal (0 = off)";
                let v = number("object_elements", k, want)?;
                if v < 0.0 {
                    return Err(ParamError::new("object_elements", k, want));
                }
                v
            }
            None => preset.map_or(0.0, |p| p.object_elements),
        };
        let mesh = MeshParams {
            object_elements,
            ..mesh
        };
        let resolution = match &self.resolution {
            Some(r) => check_resolution(int("resolution", r, "an even integer in 8..=4096")?)?,
            None => {
                // The element size the preset (or the defaults) would have meshed with.
                let base = match preset {
                    Some(p) => bounds_diagonal / p.elements_per_diagonal,
                    None => MeshParams::resolve(None, None, bounds_diagonal)?.element_size,
                };
                followed_resolution(
                    preset.map_or(DEFAULT_RESOLUTION, |p| p.resolution),
                    base,
                    mesh.element_size,
                )
            }
        };
        let tolerance = in_unit("tolerance", &self.tolerance)?
            .unwrap_or(preset.map_or(DEFAULT_TOLERANCE, |p| p.tolerance));
        let positive_int = |name: &'static str,
                            v: &Option<String>,
                            max: i64,
                            want: &'static str|
         -> Result<Option<i64>, ParamError> {
            match v {
                None => Ok(None),
                Some(s) => {
                    let n = int(name, s, want)?;
                    if n < 1 || n > max {
                        return Err(ParamError::new(name, s, want));
                    }
                    Ok(Some(n))
                }
            }
        };
        let max_shots = positive_int("max_shots", &self.max_shots, i64::MAX, "an integer ≥ 1")?
            .map(|n| n as u64);
        let time_limit = match &self.time_limit {
            Some(t) => {
                let want = "a number of seconds > 0";
                let v = number("time_limit", t, want)?;
                if v <= 0.0 {
                    return Err(ParamError::new("time_limit", t, want));
                }
                Some(v)
            }
            None => None,
        };
        let samples_want = "a square number of points: 1, 4, 9, …, 64";
        let samples = match positive_int("samples", &self.samples, 64, samples_want)? {
            None => preset.map_or(1, |p| p.samples),
            Some(n) => {
                let side = (n as f64).sqrt().round() as i64;
                if side * side != n || side as u32 > MAX_SAMPLES_PER_SIDE {
                    return Err(ParamError::new("samples", n, samples_want));
                }
                n as u32
            }
        };
        let resample =
            boolean("resample", &self.resample)?.unwrap_or(preset.is_some_and(|p| p.resample));
        let rotate = boolean("rotate", &self.rotate)?.unwrap_or(preset.is_some_and(|p| p.rotate));
        let seed = match &self.seed {
            Some(s) => s
                .trim()
                .parse::<u64>()
                .map_err(|_| ParamError::new("seed", s, "an integer in 0..2⁶⁴"))?,
            None => 0,
        };
        let batch = positive_int(
            "batch",
            &self.batch,
            MAX_BATCH as i64,
            "an integer in 1..=256",
        )?
        .map_or(DEFAULT_BATCH, |n| n as u32);
        let form_factors = boolean("form_factors", &self.form_factors)?.unwrap_or(false);
        let transfer = match self.transfer.as_deref().map(str::trim) {
            None | Some("analytic") => Transfer::Analytic,
            Some("hemicube") => Transfer::Hemicube,
            Some(t) => return Err(ParamError::new("transfer", t, "analytic or hemicube")),
        };
        let exposure = match self.exposure.as_deref().map(str::trim) {
            None | Some("auto") => Exposure::Auto,
            Some(s) => {
                let want = "auto, or a number > 0";
                let v = number("exposure", s, want)?;
                if v <= 0.0 {
                    return Err(ParamError::new("exposure", s, want));
                }
                Exposure::Fixed(v)
            }
        };
        let output = match self.output.as_deref().map(str::trim) {
            None | Some("gltf") => Output::Gltf,
            Some("json") => Output::Json,
            Some("lightmap") => Output::Lightmap,
            Some(o) => return Err(ParamError::new("output", o, "gltf, json or lightmap")),
        };
        let lightmap_texels = match self.lightmap_texels.as_deref() {
            None => None,
            Some(s) => {
                let want = "a number > 0 of texels per scene unit, with output = lightmap";
                let v = number("lightmap_texels", s, want)?;
                if v <= 0.0 || output != Output::Lightmap {
                    return Err(ParamError::new("lightmap_texels", s, want));
                }
                Some(v)
            }
        };
        let aggregate = match self.aggregate.as_deref().map(str::trim) {
            None | Some("none") => Aggregate::None,
            Some("node") => Aggregate::Node,
            Some(a) => return Err(ParamError::new("aggregate", a, "none or node")),
        };
        let ff_format = match self.ff_format.as_deref().map(str::trim) {
            None | Some("json") => FfFormat::Json,
            Some("safetensors") => FfFormat::Safetensors,
            Some(f) => return Err(ParamError::new("ff_format", f, "json or safetensors")),
        };
        let force_full = boolean("force_full", &self.force_full)?.unwrap_or(false);
        let refine = match &self.refine {
            Some(r) => {
                let want = "an integer in 0..=4 (refinement passes; 0 = off)";
                let n = int("refine", r, want)?;
                if !(0..=crate::mesh::MAX_LEVELS as i64).contains(&n) {
                    return Err(ParamError::new("refine", r, want));
                }
                n as u32
            }
            // `medium` refines once (`Preset::refine`); the others and the API defaults not.
            None => preset.map_or(0, |p| p.refine),
        };
        let refine_contrast = in_unit("refine_contrast", &self.refine_contrast)?
            .unwrap_or(preset.map_or(DEFAULT_REFINE_CONTRAST, |p| p.refine_contrast));
        let keep_transport = boolean("keep_transport", &self.keep_transport)?.unwrap_or(false);
        let contacts = boolean("contacts", &self.contacts)?.unwrap_or(true);
        // Asking for a form-factor output asks for the form factors.
        let form_factors =
            form_factors || aggregate != Aggregate::None || ff_format != FfFormat::Json;
        if keep_transport && form_factors {
            return Err(ParamError::new(
                "keep_transport",
                "true",
                "false with form_factors, aggregate or ff_format (a form-factor job's result is \
                 its matrix; a transport is kept by bakes)",
            ));
        }
        // Form-factor rows and their element records are per triangle (API.md).
        let mesh = MeshParams {
            cluster: !form_factors,
            polygons: aggregate == Aggregate::Node,
            contacts: contacts && !form_factors,
            ..mesh
        };
        Ok(SolveParams {
            method,
            resolution,
            resolution_follows: self.resolution.is_none(),
            mesh,
            tolerance,
            max_shots,
            time_limit,
            samples,
            resample,
            rotate,
            seed,
            batch,
            transfer,
            form_factors,
            exposure,
            output,
            aggregate,
            ff_format,
            force_full,
            keep_transport,
            lightmap_texels,
            quality,
            refine,
            refine_contrast,
        })
    }
}

/// A number in the open interval (0, 1), if given.
fn in_unit(name: &'static str, v: &Option<String>) -> Result<Option<f64>, ParamError> {
    let want = "a number in (0, 1)";
    v.as_deref()
        .map(|s| {
            let x = number(name, s, want)?;
            if x > 0.0 && x < 1.0 {
                Ok(x)
            } else {
                Err(ParamError::new(name, s, want))
            }
        })
        .transpose()
}

fn int(name: &'static str, s: &str, want: &'static str) -> Result<i64, ParamError> {
    s.trim()
        .parse::<i64>()
        .map_err(|_| ParamError::new(name, s, want))
}

fn number(name: &'static str, s: &str, want: &'static str) -> Result<f64, ParamError> {
    match s.trim().parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        _ => Err(ParamError::new(name, s, want)),
    }
}

fn boolean(name: &'static str, v: &Option<String>) -> Result<Option<bool>, ParamError> {
    match v.as_deref().map(str::trim) {
        None => Ok(None),
        Some("true") => Ok(Some(true)),
        Some("false") => Ok(Some(false)),
        Some(s) => Err(ParamError::new(name, s, "true or false")),
    }
}

/// The most a resolution is raised to follow a finer `element_size` ([`followed_resolution`]):
/// a hemicube of 3 × 1024² bits (384 KiB) a worker and delta tables of 25 MiB, where an
/// element finer than the preset's by 8× or more costs more in its elements than in its
/// hemicubes anyway.
pub const MAX_FOLLOWED_RESOLUTION: u32 = 1024;

/// The hemicube resolution when `resolution` is not given: the preset's (or the default's)
/// `base`, doubled for each halving of the element size below the `base_size` that preset
/// meshes with (the nearest power of two of the ratio), up to [`MAX_FOLLOWED_RESOLUTION`].
/// A receiver finer than a pixel takes its visible fraction from whether a pixel centre falls
/// on it, so halving the elements at a fixed resolution made the Cornell box worse per point
/// against the path tracer at `medium` (3.00% at h/2, 5.09% at h/4 with N = 128; 1.83% and
/// 1.69% with N = 512: `examples/adaptive.rs`). A ratio of sizes: unit-free.
pub fn followed_resolution(base: u32, base_size: f64, element_size: f64) -> u32 {
    if !(element_size > 0.0 && base_size > element_size) {
        return base;
    }
    let doublings = (base_size / element_size).log2().round().clamp(0.0, 16.0) as u32;
    let limit = MAX_FOLLOWED_RESOLUTION.max(base);
    (u64::from(base) << doublings).min(u64::from(limit)) as u32
}

/// Checks a hemicube resolution: an even integer in 8..=4096.
pub fn check_resolution(n: i64) -> Result<u32, ParamError> {
    if (MIN_RESOLUTION as i64..=MAX_RESOLUTION as i64).contains(&n) && n % 2 == 0 {
        Ok(n as u32)
    } else {
        Err(ParamError::new(
            "resolution",
            n,
            "an even integer in 8..=4096",
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn raw(pairs: &[(&str, &str)]) -> Result<SolveParams, ParamError> {
        RawParams::from_pairs(pairs.iter().copied())?.validate(4.0)
    }

    #[test]
    fn the_resolution_follows_a_finer_element_size_unless_given() {
        let diag = 3.0;
        let validate = |pairs: &[(&str, &str)], diag: f64| {
            RawParams::from_pairs(pairs.iter().copied())
                .and_then(|r| r.validate(diag))
                .unwrap()
        };
        let at = |pairs: &[(&str, &str)]| validate(pairs, diag).resolution;
        // medium: N = 128 at diag / 20 = 0.15.
        assert_eq!(at(&[("quality", "medium")]), 128);
        assert_eq!(at(&[("quality", "medium"), ("element_size", "0.15")]), 128);
        assert_eq!(at(&[("quality", "medium"), ("element_size", "0.3")]), 128);
        assert_eq!(at(&[("quality", "medium"), ("element_size", "0.075")]), 256);
        assert_eq!(
            at(&[("quality", "medium"), ("element_size", "0.0375")]),
            512
        );
        assert_eq!(
            at(&[("quality", "medium"), ("element_size", "0.001")]),
            1024
        );
        assert_eq!(at(&[("quality", "medium"), ("element_size", "0")]), 128);
        let pinned = [
            ("quality", "medium"),
            ("element_size", "0.0375"),
            ("resolution", "64"),
        ];
        assert_eq!(at(&pinned), 64);
        // Without a preset: N = 256 at the defaults' diag / 40.
        assert_eq!(at(&[("element_size", "0.0375")]), 512);
        assert_eq!(at(&[]), 256);
        // The same in any unit.
        for scale in [1e-4, 1e4] {
            let size = (0.075 * scale).to_string();
            let p = validate(
                &[("quality", "medium"), ("element_size", &size)],
                diag * scale,
            );
            assert_eq!(p.resolution, 256, "{scale}");
        }
        assert_eq!(followed_resolution(2048, 1.0, 0.25), 2048);
        // Refinement passes halve the finest elements: the resolution follows them, unless
        // it was given.
        let refined = validate(&[("quality", "medium"), ("refine", "3")], diag);
        let passes: Vec<u32> = (0..=3).map(|k| refined.pass_resolution(k)).collect();
        assert_eq!(passes, [128, 256, 512, 1024]);
        assert_eq!(refined.max_resolution(), 1024);
        let pinned = validate(&[("refine", "2"), ("resolution", "128")], diag);
        assert_eq!(
            [pinned.pass_resolution(2), pinned.max_resolution()],
            [128, 128]
        );
        let form_factors = validate(&[("refine", "2"), ("form_factors", "true")], diag);
        assert_eq!(form_factors.max_resolution(), 256);
    }

    #[test]
    fn resolutions_are_even_and_bounded() {
        assert_eq!(check_resolution(8), Ok(8));
        assert_eq!(check_resolution(4096), Ok(4096));
        for bad in [6, 7, 255, 4098, 8192, -8] {
            let e = check_resolution(bad).unwrap_err().to_string();
            assert_eq!(
                e,
                format!("resolution = {bad} is out of range: expected an even integer in 8..=4096")
            );
        }
        assert!(raw(&[("resolution", "abc")])
            .unwrap_err()
            .to_string()
            .starts_with("resolution = abc"));
    }

    #[test]
    fn refinement_is_read_and_applies_to_bakes_only() {
        let p = raw(&[("refine", "2"), ("refine_contrast", "0.3")]).unwrap();
        assert_eq!(
            (p.refine, p.refine_contrast, p.refine_passes()),
            (2, 0.3, 2)
        );
        let d = raw(&[]).unwrap();
        assert_eq!((d.refine, d.refine_contrast), (0, DEFAULT_REFINE_CONTRAST));
        // Only `medium` refines, once at 0.35; what is given wins over the preset.
        for (q, want) in [("draft", 0), ("medium", 1), ("high", 0), ("reference", 0)] {
            let p = raw(&[("quality", q)]).unwrap();
            assert_eq!(p.refine, want, "{q}");
        }
        let m = raw(&[("quality", "medium")]).unwrap();
        assert_eq!(m.refine_contrast, 0.35);
        let m = raw(&[
            ("quality", "medium"),
            ("refine", "0"),
            ("refine_contrast", "0.2"),
        ]);
        let m = m.unwrap();
        assert_eq!(
            (m.refine, m.refine_contrast, m.refine_passes()),
            (0, 0.2, 0)
        );
        for other in [
            ("keep_transport", "true"),
            ("form_factors", "true"),
            ("element_size", "0"),
        ] {
            let p = raw(&[("refine", "2"), other]).unwrap();
            assert_eq!(p.refine_passes(), 0, "{other:?}");
        }
    }

    #[test]
    fn a_preset_sets_what_is_not_given_and_explicit_values_win() {
        let p = raw(&[("quality", "draft")]).unwrap();
        assert_eq!((p.resolution, p.samples, p.tolerance), (64, 1, 1e-2));
        assert_eq!(p.mesh.element_size, 4.0 / 12.0);
        assert_eq!(p.quality, Some(crate::params::Quality::Draft));
        let p = raw(&[
            ("quality", "reference"),
            ("resolution", "128"),
            ("element_size", "0.5"),
        ])
        .unwrap();
        assert_eq!(
            (p.resolution, p.mesh.element_size, p.tolerance),
            (128, 0.5, 1e-4)
        );
        let e = raw(&[("quality", "best")]).unwrap_err().to_string();
        assert_eq!(
            e,
            "quality = best is out of range: expected draft, medium, high or reference"
        );
        // `high`: the API defaults' tolerance and samples, with elements of diag / 30 (the
        // defaults' diag / 40 at N = 256 gained nothing the path tracer sees for 1.7-4.4 times
        // the time: `Preset`), N = 128, rotation, resampled rows and object_elements = 4.
        let (h, d) = (raw(&[("quality", "high")]).unwrap(), raw(&[]).unwrap());
        let h_mesh = crate::mesh::MeshParams {
            object_elements: 4.0,
            ..crate::mesh::MeshParams::resolve(Some(4.0 / 30.0), None, 4.0).unwrap()
        };
        assert_eq!(
            (h.resolution, h.mesh, h.samples, h.tolerance),
            (128, h_mesh, d.samples, d.tolerance)
        );
        assert!(h.rotate && !d.rotate);
        assert!(h.resample && !d.resample);
        assert!(
            !raw(&[("quality", "high"), ("rotate", "false")])
                .unwrap()
                .rotate
        );
    }

    #[test]
    fn defaults_apply() {
        let p = raw(&[]).unwrap();
        assert_eq!(
            (p.method, p.resolution, p.mesh.element_size),
            (Method::Bitbuffer, 256, 0.1)
        );
        assert_eq!(
            (p.tolerance, p.max_shots, p.samples, p.batch),
            (1e-3, None, 1, 8)
        );
        assert_eq!(
            (p.exposure, p.output, p.form_factors, p.rotate),
            (Exposure::Auto, Output::Gltf, false, false)
        );
    }

    #[test]
    fn every_parameter_is_checked_and_named() {
        let cases = [
            (
                "tolerance",
                "0",
                "tolerance = 0 is out of range: expected a number in (0, 1)",
            ),
            ("tolerance", "1", "tolerance = 1 is out of range"),
            (
                "max_shots",
                "0",
                "max_shots = 0 is out of range: expected an integer ≥ 1",
            ),
            ("time_limit", "-2", "time_limit = -2 is out of range"),
            (
                "samples",
                "5",
                "samples = 5 is out of range: expected a square number",
            ),
            ("samples", "81", "samples = 81 is out of range"),
            (
                "rotate",
                "yes",
                "rotate = yes is out of range: expected true or false",
            ),
            ("seed", "-1", "seed = -1 is out of range"),
            (
                "batch",
                "0",
                "batch = 0 is out of range: expected an integer in 1..=256",
            ),
            ("form_factors", "1", "form_factors = 1 is out of range"),
            (
                "exposure",
                "0",
                "exposure = 0 is out of range: expected auto, or a number > 0",
            ),
            (
                "output",
                "png",
                "output = png is out of range: expected gltf, json or lightmap",
            ),
            ("element_size", "NaN", "element_size = NaN is out of range"),
            ("patch_size", "-1", "patch_size = -1 is out of range"),
            (
                "object_elements",
                "-2",
                "object_elements = -2 is out of range: expected a number ≥ 0",
            ),
            (
                "object_elements",
                "inf",
                "object_elements = inf is out of range",
            ),
            (
                "refine",
                "5",
                "refine = 5 is out of range: expected an integer in 0..=4",
            ),
            ("refine", "-1", "refine = -1 is out of range"),
            ("refine", "1.5", "refine = 1.5 is out of range"),
            (
                "refine_contrast",
                "1",
                "refine_contrast = 1 is out of range: expected a number in (0, 1)",
            ),
            (
                "refine_contrast",
                "0",
                "refine_contrast = 0 is out of range",
            ),
        ];
        for (k, v, want) in cases {
            let e = raw(&[(k, v)]).unwrap_err();
            assert!(e.to_string().starts_with(want), "{k}={v}: {e}");
            assert_eq!(e.name(), k);
        }
        let e = raw(&[("resolutoin", "64")]).unwrap_err();
        assert!(
            e.to_string().starts_with(
                "unknown parameter \"resolutoin\"; the parameters are: method, resolution"
            ),
            "{e}"
        );
    }

    #[test]
    fn values_parse() {
        let p = raw(&[
            ("samples", "16"),
            ("rotate", "true"),
            ("seed", "7"),
            ("batch", "1"),
            ("exposure", "2.5"),
            ("output", "json"),
            ("max_shots", "100"),
            ("time_limit", "1.5"),
            ("form_factors", "true"),
        ])
        .unwrap();
        assert_eq!((p.samples, p.rotate, p.seed, p.batch), (16, true, 7, 1));
        assert_eq!(
            (
                p.exposure,
                p.output,
                p.max_shots,
                p.time_limit,
                p.form_factors
            ),
            (
                Exposure::Fixed(2.5),
                Output::Json,
                Some(100),
                Some(1.5),
                true
            )
        );
    }
}
