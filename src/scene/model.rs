//! The imported scene: plain data, in world space, f64.

use glam::{DMat4, DVec3};
use serde::Serialize;

use crate::geometry::{triangle_area, Aabb};

/// A glTF scene flattened into world-space triangles.
#[derive(Clone, Debug, Default)]
pub struct Scene {
    /// Every kept triangle, grouped by surface (a surface's triangles are contiguous).
    pub triangles: Vec<Triangle>,
    /// One surface per (node, mesh primitive) instance.
    pub surfaces: Vec<Surface>,
    /// Radiosity materials; the glTF default material is appended when a primitive needs it.
    pub materials: Vec<Material>,
    /// The nodes of the imported glTF scene, in traversal order.
    pub nodes: Vec<NodeInfo>,
    /// `KHR_lights_punctual` lights placed by those nodes, in node order.
    pub lights: Vec<super::Light>,
    /// The perspective cameras placed by those nodes, in node order.
    pub cameras: Vec<super::Camera>,
    /// Triangles dropped during import, by reason.
    pub dropped: Dropped,
    /// Things the importer skipped or could not honour; the import still succeeded.
    pub warnings: Vec<String>,
    /// The decoded images materials' maps sample (shared: a relight's copy of the scene does
    /// not copy them).
    pub textures: std::sync::Arc<Vec<super::texture::Texture>>,
    /// Texture coordinates and vertex colours at the triangles' corners (shared likewise).
    pub shading: std::sync::Arc<Shading>,
    /// The input document itself (compressed geometry decoded), which the baked file keeps:
    /// see `bake::write_asset`. `None` for a scene not imported from a file.
    pub source: Option<std::sync::Arc<super::Source>>,
}

/// What the triangles' corners carry for their materials: the `TEXCOORD_n` sets the maps read
/// and `COLOR_0`, in the triangles' own corner order (after a mirrored node's flip).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Shading {
    /// Sets kept per corner: one more than the highest set a map reads (0: none).
    pub sets: usize,
    /// `uv[(3 × triangle + corner) × sets + set]`; empty when `sets` is 0.
    pub uv: Vec<[f32; 2]>,
    /// Linear RGB per corner, `colors[3 × triangle + corner]` (alpha ignored); empty when no
    /// primitive has `COLOR_0` (white where one lacks it).
    pub colors: Vec<[f32; 3]>,
    /// Per surface: it has the sets its material's maps read (else the factors alone apply).
    pub mapped: Vec<bool>,
}

/// One world-space triangle, wound counter-clockwise seen from its front.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Triangle {
    pub vertices: [DVec3; 3],
    /// Index into [`Scene::surfaces`].
    pub surface: u32,
    /// Index of the triangle within its glTF primitive (after strip/fan assembly).
    pub index: u32,
}

/// A mesh primitive placed by one node.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Surface {
    /// glTF node index.
    pub node: usize,
    /// The node's name, or `node<index>` where it has none.
    pub node_name: String,
    /// glTF mesh index.
    pub mesh: usize,
    /// Primitive index within the mesh.
    pub primitive: usize,
    /// Index into [`Scene::materials`].
    pub material: usize,
    /// The node's world transform has a negative determinant; winding was flipped to keep
    /// the glTF front face in front.
    pub mirrored: bool,
}

/// A diffuse radiosity material.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Material {
    /// The glTF material index, or `None` for the glTF default material.
    pub gltf_index: Option<usize>,
    pub name: Option<String>,
    /// Diffuse reflectance per channel, in [0, 1]: `baseColorFactor.rgb × (1 − metallic)`.
    pub reflectance: [f64; 3],
    /// Exitant radiance per channel: `emissiveFactor × KHR_materials_emissive_strength`.
    pub emission: [f64; 3],
    /// Both faces receive and emit.
    pub double_sided: bool,
    /// Its textures, where it has any that were decoded: then `reflectance` and `emission`
    /// are what its factors give, and the textures multiply them point by point
    /// ([`Scene::look`]).
    #[serde(skip)]
    pub maps: Option<Box<super::texture::Maps>>,
}

impl Material {
    /// The glTF default material: white base colour, fully metallic.
    ///
    /// glTF's default `metallicFactor` is 1, so by `ρ = base × (1 − metallic)` the default
    /// material reflects no diffuse light. That is what the specification implies, and it is
    /// what a primitive without a material gets.
    pub fn gltf_default() -> Self {
        Material {
            gltf_index: None,
            name: None,
            reflectance: [0.0; 3],
            emission: [0.0; 3],
            double_sided: false,
            maps: None,
        }
    }

    pub fn is_emitter(&self) -> bool {
        self.emission.iter().any(|&e| e > 0.0)
    }
}

/// A node of the imported scene.
#[derive(Clone, Debug, PartialEq)]
pub struct NodeInfo {
    pub index: usize,
    pub name: String,
    pub parent: Option<usize>,
    /// The transform as the file wrote it (so a baked file can keep it).
    pub local: LocalTransform,
    pub world: DMat4,
}

/// A node's local transform in the form its file gave.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub enum LocalTransform {
    /// Column-major 4 × 4.
    Matrix([f64; 16]),
    /// Translation, rotation (x, y, z, w), scale; absent parts are the identity.
    Trs {
        translation: Option<[f64; 3]>,
        rotation: Option<[f64; 4]>,
        scale: Option<[f64; 3]>,
    },
}

/// Counts of triangles the importer dropped, by reason. Dropping is never an error.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct Dropped {
    /// Two or three of the triangle's vertex indices are equal.
    pub repeated_index: usize,
    /// Distinct indices, but the corners coincide or are collinear (no area), including
    /// triangles collapsed by a zero scale.
    pub zero_area: usize,
}

impl Dropped {
    pub fn total(&self) -> usize {
        self.repeated_index + self.zero_area
    }
}

impl Scene {
    /// Bounding box of all kept triangles.
    pub fn bounds(&self) -> Aabb {
        self.triangles.iter().flat_map(|t| t.vertices).collect()
    }

    pub fn material_of(&self, t: &Triangle) -> &Material {
        &self.materials[self.surfaces[t.surface as usize].material]
    }

    /// Total area of all kept triangles.
    pub fn area(&self) -> f64 {
        self.triangles
            .iter()
            .map(|t| triangle_area(&t.vertices))
            .sum()
    }
}
