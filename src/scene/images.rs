//! Reading the images materials use: a GLB buffer view, a `data:` URI, or (where the import
//! reads files) a file beside the `.gltf` or an upload's part; each decoded once per colour
//! space, within a budget of texels for the whole scene.

use std::collections::HashMap;

use super::buffers::{decode_data_uri, Buffers};
use super::texture::{decode_image, transform, wrap_of, Level, Texture, TextureRef};
use super::{Files, ImportError};

/// Decodes textures on first use.
pub struct Loader<'a> {
    doc: &'a gltf::Document,
    buffers: &'a Buffers,
    files: &'a Files,
    /// Bytes the import may still read from files.
    room: usize,
    /// Texels the scene's textures may still hold.
    texels_left: usize,
    /// Most texels one image may have.
    max_image_texels: u64,
    /// Images not decoded yet, to share `texels_left` among.
    pending: usize,
    /// By (image, sRGB): the index into `textures`, or `None` where it could not be used.
    decoded: HashMap<(usize, bool), Option<usize>>,
    pub textures: Vec<Texture>,
}

impl<'a> Loader<'a> {
    /// A loader for `doc`'s images, within `limits`' texels.
    pub fn new(
        doc: &'a gltf::Document,
        buffers: &'a Buffers,
        files: &'a Files,
        room: usize,
        limits: &super::ImportLimits,
    ) -> Self {
        // Every (image, colour space) a material uses, so that the budget is shared fairly.
        let mut uses = std::collections::HashSet::new();
        for m in doc.materials() {
            let pbr = m.pbr_metallic_roughness();
            let infos = [
                pbr.base_color_texture().map(|t| (t.texture(), true)),
                pbr.metallic_roughness_texture()
                    .map(|t| (t.texture(), false)),
                m.emissive_texture().map(|t| (t.texture(), true)),
            ];
            for (t, srgb) in infos.into_iter().flatten() {
                if let Some(i) = image_index(&t) {
                    uses.insert((i, srgb));
                }
            }
        }
        Loader {
            doc,
            buffers,
            files,
            room,
            texels_left: limits.max_texels,
            max_image_texels: limits.max_image_texels,
            pending: uses.len(),
            decoded: HashMap::new(),
            textures: Vec::new(),
        }
    }

    /// The texture a material's texture info names, decoded (`srgb`: base colour and
    /// emission), or `None` with a warning where it cannot be used: then the factor alone
    /// applies.
    pub fn texture_ref(
        &mut self,
        info: &gltf::texture::Texture<'_>,
        tex_coord: u32,
        transform_ext: Option<gltf::texture::TextureTransform<'_>>,
        srgb: bool,
        at: &str,
        warnings: &mut Vec<String>,
    ) -> Result<Option<TextureRef>, ImportError> {
        let t_at = format!("textures[{}]", info.index());
        let Some(image) = image_index(info) else {
            warnings.push(format!(
                "{at}: {t_at} has no PNG or JPEG source (only an extension's, such as KTX2, WebP \
                 or AVIF, which hemibake does not decode): its factor alone is used"
            ));
            return Ok(None);
        };
        let slot = match self.decoded.get(&(image, srgb)) {
            Some(&slot) => slot,
            None => {
                let slot = self.decode(image, srgb, warnings)?;
                self.decoded.insert((image, srgb), slot);
                slot
            }
        };
        let Some(texture) = slot else {
            warnings.push(format!("{at}: its factor alone is used"));
            return Ok(None);
        };
        let wrap = wrap_of(info);
        let (set, transform) = match transform_ext {
            Some(x) => (
                x.tex_coord().unwrap_or(tex_coord),
                transform(x.offset(), x.rotation(), x.scale()),
            ),
            None => (tex_coord, glam::DAffine2::IDENTITY),
        };
        if !transform.is_finite() {
            return Err(ImportError::invalid(
                format!("{at}.extensions.KHR_texture_transform"),
                "offset, rotation and scale must be finite",
            ));
        }
        Ok(Some(TextureRef {
            texture,
            set: set as usize,
            transform,
            wrap,
        }))
    }

    fn decode(
        &mut self,
        image: usize,
        srgb: bool,
        warnings: &mut Vec<String>,
    ) -> Result<Option<usize>, ImportError> {
        let at = format!("images[{image}]");
        let Some(bytes) = self.bytes(image, &at, warnings)? else {
            return Ok(None);
        };
        let level: Level = match decode_image(&bytes, srgb, self.max_image_texels, &at)? {
            Ok(level) => level,
            Err(why) => {
                warnings.push(why);
                return Ok(None);
            }
        };
        let share = self.texels_left / self.pending.max(1);
        self.pending = self.pending.saturating_sub(1);
        let (w, h) = (level.width, level.height);
        let (texture, dropped) = Texture::new(level, share.max(1));
        if dropped > 0 {
            let top = &texture.levels[0];
            warnings.push(format!(
                "{at}: {w} × {h} texels is more than its share of the import's texture budget; \
                 its means are read at {} × {}",
                top.width, top.height
            ));
        }
        self.texels_left = self.texels_left.saturating_sub(texture.texel_count());
        self.textures.push(texture);
        Ok(Some(self.textures.len() - 1))
    }

    /// The encoded bytes of `images[image]`; `None` (with a warning) for a file beside the
    /// `.gltf` that is not there.
    fn bytes(
        &mut self,
        image: usize,
        at: &str,
        warnings: &mut Vec<String>,
    ) -> Result<Option<Vec<u8>>, ImportError> {
        let img = &self.doc.as_json().images[image];
        if let Some(view) = img.buffer_view {
            let v = self
                .doc
                .as_json()
                .buffer_views
                .get(view.value())
                .ok_or_else(|| {
                    ImportError::invalid(
                        at,
                        format!("bufferViews[{}] does not exist", view.value()),
                    )
                })?;
            let data = self.buffers.0.get(v.buffer.value()).ok_or_else(|| {
                ImportError::invalid(at, format!("buffers[{}] does not exist", v.buffer.value()))
            })?;
            let start = v.byte_offset.map_or(0, |o| o.0);
            let end = start.checked_add(v.byte_length.0);
            let bytes = end
                .filter(|&e| e <= data.len() as u64)
                .map(|e| &data[start as usize..e as usize])
                .ok_or_else(|| {
                    ImportError::invalid(
                        format!("bufferViews[{}]", view.value()),
                        format!(
                            "byteOffset {start} + byteLength {} exceeds buffers[{}]",
                            v.byte_length.0,
                            v.buffer.value()
                        ),
                    )
                })?;
            return Ok(Some(bytes.to_vec()));
        }
        let Some(uri) = img.uri.as_deref() else {
            return Err(ImportError::invalid(
                at,
                "has neither a bufferView nor a uri",
            ));
        };
        if uri.starts_with("data:") {
            return decode_data_uri(at, uri).map(Some);
        }
        match self.files.read(at, uri, self.room) {
            Ok(bytes) => {
                self.room -= bytes.len();
                Ok(Some(bytes))
            }
            // A texture left out of an export is a missing look, not a broken scene.
            Err(ImportError::Invalid { detail, .. }) => {
                warnings.push(format!("{at}: {detail}"));
                Ok(None)
            }
            Err(e) => Err(e),
        }
    }
}

/// The image a texture samples, if it names one (an extension's source alone is none).
fn image_index(t: &gltf::texture::Texture<'_>) -> Option<usize> {
    let i = t.source()?.index();
    Some(i)
}
