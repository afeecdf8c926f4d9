//! The importer: bytes in, a validated world-space [`Scene`] out.

use glam::DVec3;
use gltf::json::Root;
use gltf::mesh::Semantic;

use super::accessor::{self, Allowed};
use super::buffers::{self, Buffers};
use super::images;
use super::material;
use super::nodes;
use super::primitive::{assemble, triangle_count};
use super::{ImportError, Material, NodeInfo, Scene, Surface, Triangle};
use crate::geometry::triangle_normal;

/// Bounds on what one import may cost.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ImportLimits {
    /// Largest accepted file, in bytes.
    pub max_bytes: usize,
    /// Most triangles, counted over every placed primitive before any is read.
    pub max_triangles: usize,
    /// Most texels the decoded textures may hold, over all of them and their pyramids
    /// (12 bytes each): a texture beyond its share is read at a coarser level, with a
    /// warning.
    pub max_texels: usize,
    /// Most texels one image may have (its header is read first): more is refused naming it.
    pub max_image_texels: u64,
}

impl Default for ImportLimits {
    fn default() -> Self {
        ImportLimits {
            max_bytes: 256 << 20,
            max_triangles: 4_000_000,
            max_texels: 1 << 23,
            max_image_texels: super::texture::MAX_DECODED_TEXELS,
        }
    }
}

/// Required extensions that leave positions and diffuse factors readable as plain glTF (or,
/// for `EXT_meshopt_compression` and `KHR_draco_mesh_compression`, that the importer decodes
/// to plain glTF first).
const HARMLESS_REQUIRED: &[&str] = &[
    super::meshopt::EXT,
    super::draco::EXT,
    "KHR_materials_emissive_strength",
    "KHR_mesh_quantization",
    "KHR_texture_transform",
    "KHR_texture_basisu",
    "EXT_texture_webp",
    "EXT_texture_avif",
    "KHR_materials_unlit",
    "KHR_lights_punctual",
];

/// Imports a `.glb` or a `.gltf` (JSON with `data:` URIs only) from its bytes.
///
/// Uses the default scene, or scene 0 when none is named, or every root node when the file
/// has no scenes. Never reads a file or the network: any other URI is refused.
pub fn import(bytes: &[u8], limits: &ImportLimits) -> Result<Scene, ImportError> {
    import_with(bytes, limits, &super::Files::None)
}

/// [`import`], reading buffers whose URIs are relative paths from `files` (the `.gltf`'s
/// folder, for the command line); the bytes read count against `limits.max_bytes` with the
/// file's own.
pub fn import_with(
    bytes: &[u8],
    limits: &ImportLimits,
    files: &super::Files,
) -> Result<Scene, ImportError> {
    if bytes.len() > limits.max_bytes {
        return Err(ImportError::TooLarge {
            size: bytes.len(),
            limit: limits.max_bytes,
        });
    }
    let (json, bin) = if super::glb::is_glb(bytes) {
        let c = super::glb::split(bytes)?;
        (c.json, c.bin)
    } else {
        (bytes, None)
    };
    let mut root: Root =
        gltf::json::deserialize::from_slice(json).map_err(|e| ImportError::Json(e.to_string()))?;
    let compressed = if root
        .extensions_used
        .iter()
        .any(|e| e == super::meshopt::EXT)
    {
        super::meshopt::Layout::read(json)?
    } else {
        super::meshopt::Layout::default()
    };
    let mut scene = Scene::default();
    check_required(
        std::mem::take(&mut root.extensions_required),
        &mut scene.warnings,
    )?;
    check_position_references(&root)?;
    // Buffers are read (and compressed geometry decoded into them) before the document is
    // validated: a Draco primitive's accessors have no data until it is decoded.
    buffers::check_external_uris(&root, files)?;
    let room = limits.max_bytes - bytes.len();
    let mut buffers = buffers::load(&root, bin, files, room, &compressed.fallback)?;
    super::meshopt::decode(&compressed, &mut buffers.0)?;
    // The document as written, for the baked file: every member kept, unknown ones too.
    let mut kept: serde_json::Value =
        serde_json::from_slice(json).map_err(|e| ImportError::Json(e.to_string()))?;
    if root.extensions_used.iter().any(|e| e == super::draco::EXT) {
        // Its primitives' accessors are pointed at their decoded geometry, in the document as
        // written (so that the baked file keeps it); the typed root is read from that.
        let loaded: usize = buffers.0.iter().map(Vec::len).sum();
        super::draco::decode(json, &mut kept, &mut buffers.0, room.saturating_sub(loaded))?;
        let mut value = kept.clone();
        if let Some(o) = value.as_object_mut() {
            o.remove("extensionsRequired");
        }
        root = serde_json::from_value(value).map_err(|e| ImportError::Json(e.to_string()))?;
    }
    let doc = gltf::Document::from_json(root).map_err(validation_error)?;
    let locals = nodes::local_transforms(json)?;
    scene.nodes = walk_scene(&doc, &locals, &mut scene.warnings)?;
    let loaded: usize = buffers.0.iter().map(Vec::len).sum();
    let mut loader =
        images::Loader::new(&doc, &buffers, files, room.saturating_sub(loaded), limits);
    scene.materials = doc
        .materials()
        .map(|m| material::convert(&m, &mut loader, &mut scene.warnings))
        .collect::<Result<_, _>>()?;
    scene.textures = std::sync::Arc::new(std::mem::take(&mut loader.textures));
    // Sets beyond the highest TEXCOORD_n of any primitive are never read: not kept either.
    let present = doc
        .meshes()
        .flat_map(|m| m.primitives())
        .flat_map(|p| p.attributes().map(|(s, _)| s).collect::<Vec<_>>())
        .filter_map(|s| match s {
            Semantic::TexCoords(n) => Some(n as usize + 1),
            _ => None,
        })
        .max()
        .unwrap_or(0);
    let needed = scene
        .materials
        .iter()
        .filter_map(|m| m.maps.as_deref())
        .flat_map(|m| m.refs().map(|r| r.set + 1).collect::<Vec<_>>())
        .max()
        .unwrap_or(0);
    std::sync::Arc::make_mut(&mut scene.shading).sets = needed.min(present);
    scene.lights = super::lights::placed_lights(&doc, &scene.nodes)?;
    scene.cameras = super::cameras::placed_cameras(&doc, &scene.nodes, &mut scene.warnings);
    note_ignored_features(&doc, &mut scene.warnings);
    let mut builder = Builder {
        root: doc.as_json(),
        buffers: &buffers,
        limits,
        scene,
        triangles_read: 0,
    };
    let meshes: Vec<_> = doc.meshes().collect();
    let placed: Vec<NodeInfo> = builder.scene.nodes.clone();
    for node in &placed {
        let Some(mesh) = doc.as_json().nodes[node.index].mesh.map(|m| m.value()) else {
            continue;
        };
        for prim in meshes[mesh].primitives() {
            builder.add_primitive(node, mesh, &prim)?;
        }
    }
    let mut scene = builder.scene;
    {
        // Compressed geometry is kept decoded: the views and primitives lose their extension.
        let decoded = super::source::decompressed(&mut kept);
        let json = kept;
        let mut room = room.saturating_sub(buffers.0.iter().map(Vec::len).sum());
        let images = doc
            .images()
            .map(|image| match image.source() {
                gltf::image::Source::Uri { uri, .. } => {
                    let at = format!("images[{}]", image.index());
                    let bytes = if uri.starts_with("data:") {
                        buffers::decode_data_uri(&at, uri).ok()?
                    } else {
                        files.read(&at, uri, room).ok()?
                    };
                    room = room.checked_sub(bytes.len())?;
                    Some(bytes)
                }
                gltf::image::Source::View { .. } => None,
            })
            .collect();
        let mut source = super::Source {
            json,
            root: doc.into_json(),
            buffers,
            images,
        };
        source.refresh_bounds(&decoded);
        scene.source = Some(std::sync::Arc::new(source));
    }
    Ok(scene)
}

fn check_required(required: Vec<String>, warnings: &mut Vec<String>) -> Result<(), ImportError> {
    for ext in required {
        if !HARMLESS_REQUIRED.contains(&ext.as_str()) {
            return Err(ImportError::UnsupportedExtension(ext));
        }
        if ext == "KHR_materials_unlit" {
            warnings.push("KHR_materials_unlit: unlit materials are lit like any other".into());
        }
    }
    Ok(())
}

/// `gltf-json`'s validation indexes `accessors` with the POSITION reference before checking
/// it, and would panic on a dangling one; check those references first.
fn check_position_references(root: &Root) -> Result<(), ImportError> {
    use gltf::json::validation::Checked;
    for (m, mesh) in root.meshes.iter().enumerate() {
        for (p, prim) in mesh.primitives.iter().enumerate() {
            let position = prim.attributes.get(&Checked::Valid(Semantic::Positions));
            if let Some(a) = position.filter(|a| a.value() >= root.accessors.len()) {
                return Err(ImportError::invalid(
                    format!("meshes[{m}].primitives[{p}].attributes.POSITION"),
                    format!("accessors[{}] does not exist", a.value()),
                ));
            }
        }
    }
    Ok(())
}

fn validation_error(e: gltf::Error) -> ImportError {
    match e {
        gltf::Error::Validation(errors) => {
            let more = match errors.len() {
                0 | 1 => String::new(),
                n => format!(" (and {} more)", n - 1),
            };
            let (path, err) = &errors[0];
            ImportError::invalid(path.to_string(), format!("{err}{more}"))
        }
        other => ImportError::Json(other.to_string()),
    }
}

fn walk_scene(
    doc: &gltf::Document,
    locals: &[(glam::DMat4, super::LocalTransform)],
    warnings: &mut Vec<String>,
) -> Result<Vec<NodeInfo>, ImportError> {
    let json = doc.as_json();
    let chosen = doc.default_scene().or_else(|| doc.scenes().next());
    let roots: Vec<usize> = match &chosen {
        Some(s) => s.nodes().map(|n| n.index()).collect(),
        None => {
            let mut is_child = vec![false; json.nodes.len()];
            json.nodes
                .iter()
                .flat_map(|n| n.children.iter().flatten())
                .for_each(|c| is_child[c.value()] = true);
            if !json.nodes.is_empty() {
                warnings.push("the file has no scenes: every root node is imported".into());
            }
            (0..json.nodes.len()).filter(|&i| !is_child[i]).collect()
        }
    };
    if doc.scenes().len() > 1 {
        let s = chosen.map_or(0, |s| s.index());
        warnings.push(format!(
            "the file has {} scenes; scenes[{s}] is imported",
            doc.scenes().len()
        ));
    }
    let children = |n: usize| -> Vec<usize> {
        json.nodes[n]
            .children
            .iter()
            .flatten()
            .map(|c| c.value())
            .collect()
    };
    let name = |n: usize| json.nodes[n].name.clone();
    nodes::walk(&roots, &children, &name, locals)
}

fn note_ignored_features(doc: &gltf::Document, warnings: &mut Vec<String>) {
    let json = doc.as_json();
    if !json.skins.is_empty() || !json.animations.is_empty() {
        warnings.push("skins and animations are ignored: the rest pose is imported".into());
    }
    if json
        .meshes
        .iter()
        .flat_map(|m| &m.primitives)
        .any(|p| p.targets.is_some())
    {
        warnings.push("morph targets are ignored: the base geometry is imported".into());
    }
}

/// A primitive's per-vertex shading data, pushed per kept triangle corner.
struct Corners {
    sets: usize,
    /// The material's maps can be read (the primitive has their sets).
    mapped: bool,
    /// `uv[vertex × sets + set]`, empty unless `mapped`.
    uv: Vec<[f32; 2]>,
    /// Per vertex; empty without `COLOR_0`.
    colors: Vec<[f32; 3]>,
}

impl Corners {
    fn push(&self, shading: &mut super::model::Shading, k: [usize; 3]) {
        for &v in &k {
            if self.mapped {
                shading
                    .uv
                    .extend_from_slice(&self.uv[v * self.sets..(v + 1) * self.sets]);
            } else {
                shading.uv.extend(std::iter::repeat_n([0.0; 2], self.sets));
            }
            if !self.colors.is_empty() {
                shading.colors.push(self.colors[v]);
            } else if !shading.colors.is_empty() {
                shading.colors.push([1.0; 3]);
            }
        }
    }
}

struct Builder<'a> {
    root: &'a Root,
    buffers: &'a Buffers,
    limits: &'a ImportLimits,
    scene: Scene,
    triangles_read: usize,
}

impl Builder<'_> {
    fn add_primitive(
        &mut self,
        node: &NodeInfo,
        mesh: usize,
        prim: &gltf::Primitive<'_>,
    ) -> Result<(), ImportError> {
        let at = format!("meshes[{mesh}].primitives[{}]", prim.index());
        let mode = prim.mode();
        let Some(positions) = prim.get(&Semantic::Positions) else {
            self.scene
                .warnings
                .push(format!("{at}: no POSITION attribute; skipped"));
            return Ok(());
        };
        let n_in = prim.indices().map_or(positions.count(), |a| a.count());
        let Some(n_tris) = triangle_count(mode, n_in) else {
            self.scene
                .warnings
                .push(format!("{at}: mode {mode:?} has no triangles; skipped"));
            return Ok(());
        };
        self.triangles_read = self.triangles_read.saturating_add(n_tris);
        if self.triangles_read > self.limits.max_triangles {
            return Err(ImportError::TooManyTriangles {
                at,
                limit: self.limits.max_triangles,
            });
        }
        let verts = self.read_positions(positions.index(), &at)?;
        let indices = match prim.indices() {
            Some(a) => Some(self.read_indices(a.index(), &at)?),
            None => None,
        };
        let tris = assemble(mode, indices, verts.len(), &at, &mut self.scene.warnings)?;
        let material = self.material_index(prim.material().index());
        let surface = self.scene.surfaces.len() as u32;
        let mirrored = node.world.determinant() < 0.0;
        let world: Vec<DVec3> = verts
            .iter()
            .map(|&p| node.world.transform_point3(p))
            .collect();
        let before = self.scene.triangles.len();
        let corners = self.read_corners(prim, material, verts.len(), &at)?;
        for (ti, [a, b, c]) in tris.into_iter().enumerate() {
            if a == b || b == c || a == c {
                self.scene.dropped.repeated_index += 1;
                continue;
            }
            let mut v = [world[a as usize], world[b as usize], world[c as usize]];
            let mut k = [a as usize, b as usize, c as usize];
            if mirrored {
                v.swap(1, 2);
                k.swap(1, 2);
            }
            if triangle_normal(&v).is_none() {
                self.scene.dropped.zero_area += 1;
                continue;
            }
            self.scene.triangles.push(Triangle {
                vertices: v,
                surface,
                index: ti as u32,
            });
            corners.push(std::sync::Arc::make_mut(&mut self.scene.shading), k);
        }
        if self.scene.triangles.len() > before {
            self.scene.surfaces.push(Surface {
                node: node.index,
                node_name: node.name.clone(),
                mesh,
                primitive: prim.index(),
                material,
                mirrored,
            });
            std::sync::Arc::make_mut(&mut self.scene.shading)
                .mapped
                .push(corners.mapped);
        }
        Ok(())
    }

    /// The texture coordinates and colours of a primitive's vertices, as far as the scene's
    /// shading keeps them.
    fn read_corners(
        &mut self,
        prim: &gltf::Primitive<'_>,
        material: usize,
        vertices: usize,
        at: &str,
    ) -> Result<Corners, ImportError> {
        let sets = self.scene.shading.sets;
        let needs: Vec<usize> = self.scene.materials[material]
            .maps
            .as_deref()
            .map(|m| m.refs().map(|r| r.set).collect())
            .unwrap_or_default();
        let lacking: Vec<usize> = needs
            .iter()
            .copied()
            .filter(|&s| prim.get(&Semantic::TexCoords(s as u32)).is_none())
            .collect();
        if let Some(&s) = lacking.first() {
            self.scene.warnings.push(format!(
                "{at}: its material's textures read TEXCOORD_{s}, which it does not have: its \
                 factors alone are used"
            ));
        }
        let mapped = !needs.is_empty() && lacking.is_empty();
        let mut uv = vec![[0.0f32; 2]; if mapped { vertices * sets } else { 0 }];
        if mapped {
            for s in 0..sets {
                let Some(a) = prim.get(&Semantic::TexCoords(s as u32)) else {
                    continue;
                };
                let user = format!("{at}.attributes.TEXCOORD_{s}");
                let v = self.read_attribute(a.index(), Allowed::TexCoords, vertices, &user)?;
                for (i, c) in v.chunks_exact(2).enumerate() {
                    uv[i * sets + s] = [c[0] as f32, c[1] as f32];
                }
            }
        }
        let colors = match prim.get(&Semantic::Colors(0)) {
            Some(a) => {
                let user = format!("{at}.attributes.COLOR_0");
                let dims = if a.dimensions() == gltf::accessor::Dimensions::Vec4 {
                    4
                } else {
                    3
                };
                let v = self.read_attribute(a.index(), Allowed::Colors, vertices, &user)?;
                if self.scene.shading.colors.is_empty() {
                    // The first primitive with colours: those before it are white.
                    let n = 3 * self.scene.triangles.len();
                    std::sync::Arc::make_mut(&mut self.scene.shading).colors = vec![[1.0; 3]; n];
                }
                v.chunks_exact(dims)
                    .map(|c| [c[0] as f32, c[1] as f32, c[2] as f32])
                    .collect()
            }
            None => Vec::new(),
        };
        Ok(Corners {
            sets,
            mapped,
            uv,
            colors,
        })
    }

    /// An attribute accessor's components, checked to give one finite value per vertex.
    fn read_attribute(
        &self,
        index: usize,
        allowed: Allowed,
        vertices: usize,
        user: &str,
    ) -> Result<Vec<f64>, ImportError> {
        let v = accessor::read(
            self.root,
            self.buffers,
            index,
            allowed,
            self.max_vertices(),
            user,
        )?;
        let count = self.root.accessors[index].count.0;
        if count as usize != vertices {
            return Err(ImportError::invalid(
                format!("accessors[{index}] ({user})"),
                format!("count {count} differs from the {vertices} positions"),
            ));
        }
        if let Some(bad) = v.iter().position(|x| !x.is_finite()) {
            return Err(ImportError::invalid(
                format!("accessors[{index}] ({user})"),
                format!("component {bad} is not finite"),
            ));
        }
        Ok(v)
    }

    fn max_vertices(&self) -> u64 {
        (self.limits.max_triangles as u64).saturating_mul(3)
    }

    fn read_positions(&self, index: usize, at: &str) -> Result<Vec<DVec3>, ImportError> {
        let user = format!("{at}.attributes.POSITION");
        let v = accessor::read(
            self.root,
            self.buffers,
            index,
            Allowed::Positions,
            self.max_vertices(),
            &user,
        )?;
        let points: Vec<DVec3> = v.chunks_exact(3).map(DVec3::from_slice).collect();
        if let Some(bad) = points.iter().position(|p| !p.is_finite()) {
            return Err(ImportError::invalid(
                format!("accessors[{index}] ({user})"),
                format!("vertex {bad} is not finite: {}", points[bad]),
            ));
        }
        Ok(points)
    }

    fn read_indices(&self, index: usize, at: &str) -> Result<Vec<u32>, ImportError> {
        let user = format!("{at}.indices");
        let v = accessor::read(
            self.root,
            self.buffers,
            index,
            Allowed::Indices,
            self.max_vertices(),
            &user,
        )?;
        Ok(v.iter().map(|&i| i as u32).collect())
    }

    /// Index into the scene's materials; the glTF default material is appended on first use.
    fn material_index(&mut self, gltf_index: Option<usize>) -> usize {
        if let Some(i) = gltf_index {
            return i;
        }
        let materials = &mut self.scene.materials;
        if let Some(i) = materials.iter().position(|m| m.gltf_index.is_none()) {
            return i;
        }
        materials.push(Material::gltf_default());
        self.scene.warnings.push(
            "a primitive has no material: the glTF default material is fully metallic and \
             reflects no diffuse light"
                .into(),
        );
        materials.len() - 1
    }
}
