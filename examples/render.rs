//! Renders a baked `.glb` (its `COLOR_0`) to a PNG with a small software rasterizer, so a bake
//! can be looked at without a viewer: `cargo run --release --example render -- IN.glb OUT.png`
//! [`--camera cornell`]. The default camera is the Cornell box's published one (from
//! (0.278, 0.273, −0.8) m looking along +z, 39.3° vertical field of view).

use glam::{DMat4, DVec3};

const SIZE: usize = 512;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 3 {
        eprintln!("usage: render IN.glb OUT.png");
        std::process::exit(2);
    }
    let g = gltf::Gltf::from_slice(&std::fs::read(&args[1])?)?;
    let blob = g.blob.clone().unwrap_or_default();
    let eye = DVec3::new(0.278, 0.273, -0.8);
    let focal = 1.0 / (39.3077f64.to_radians() / 2.0).tan();
    let mut depth = vec![f64::INFINITY; SIZE * SIZE];
    let mut image = vec![[0.0f64; 3]; SIZE * SIZE];
    let scene = g.default_scene().ok_or("no scene")?;
    let mut stack: Vec<(gltf::Node, DMat4)> = scene.nodes().map(|n| (n, DMat4::IDENTITY)).collect();
    while let Some((node, parent)) = stack.pop() {
        let world = parent
            * DMat4::from_cols_array_2d(&node.transform().matrix().map(|c| c.map(|x| x as f64)));
        for prim in node.mesh().iter().flat_map(|m| m.primitives()) {
            let r = prim.reader(|_| Some(&blob));
            let pos: Vec<DVec3> = r
                .read_positions()
                .ok_or("no positions")?
                .map(|p| world.transform_point3(DVec3::from(p.map(f64::from))))
                .collect();
            let col: Vec<[f32; 4]> = r
                .read_colors(0)
                .ok_or("no COLOR_0")?
                .into_rgba_f32()
                .collect();
            let idx: Vec<u32> = r.read_indices().ok_or("no indices")?.into_u32().collect();
            for t in idx.chunks_exact(3) {
                let v = [0, 1, 2].map(|k| t[k] as usize);
                raster(
                    v.map(|i| pos[i]),
                    v.map(|i| col[i]),
                    eye,
                    focal,
                    &mut depth,
                    &mut image,
                );
            }
        }
        stack.extend(node.children().map(|c| (c, world)));
    }
    let file = std::io::BufWriter::new(std::fs::File::create(&args[2])?);
    let mut enc = png::Encoder::new(file, SIZE as u32, SIZE as u32);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    let bytes: Vec<u8> = image
        .iter()
        .flat_map(|c| c.map(|x| (srgb(x) * 255.0).round() as u8))
        .collect();
    enc.write_header()?.write_image_data(&bytes)?;
    println!("{}", args[2]);
    Ok(())
}

/// Linear to sRGB.
fn srgb(x: f64) -> f64 {
    let x = x.clamp(0.0, 1.0);
    if x <= 0.003_130_8 {
        12.92 * x
    } else {
        1.055 * x.powf(1.0 / 2.4) - 0.055
    }
}

/// Draws one triangle, looking along +z from `eye` (+x to the left, +y up).
fn raster(
    p: [DVec3; 3],
    c: [[f32; 4]; 3],
    eye: DVec3,
    focal: f64,
    depth: &mut [f64],
    image: &mut [[f64; 3]],
) {
    let half = SIZE as f64 / 2.0;
    let proj = p.map(|q| {
        let d = q - eye;
        (
            half - focal * d.x / d.z * half,
            half - focal * d.y / d.z * half,
            d.z,
        )
    });
    if proj.iter().any(|q| q.2 <= 1e-6) {
        return;
    }
    let (x0, x1) = (
        proj.iter().map(|q| q.0).fold(f64::INFINITY, f64::min),
        proj.iter().map(|q| q.0).fold(f64::NEG_INFINITY, f64::max),
    );
    let (y0, y1) = (
        proj.iter().map(|q| q.1).fold(f64::INFINITY, f64::min),
        proj.iter().map(|q| q.1).fold(f64::NEG_INFINITY, f64::max),
    );
    let area = (proj[1].0 - proj[0].0) * (proj[2].1 - proj[0].1)
        - (proj[2].0 - proj[0].0) * (proj[1].1 - proj[0].1);
    if area.abs() < 1e-12 {
        return;
    }
    for y in (y0.max(0.0) as usize)..(y1.min(SIZE as f64 - 1.0).ceil() as usize).min(SIZE) {
        for x in (x0.max(0.0) as usize)..(x1.min(SIZE as f64 - 1.0).ceil() as usize).min(SIZE) {
            let (px, py) = (x as f64 + 0.5, y as f64 + 0.5);
            let w = [(1, 2), (2, 0), (0, 1)].map(|(a, b)| {
                ((proj[b].0 - proj[a].0) * (py - proj[a].1)
                    - (px - proj[a].0) * (proj[b].1 - proj[a].1))
                    / area
            });
            if w.iter().any(|&k| k < 0.0) {
                continue;
            }
            let z = w[0] * proj[0].2 + w[1] * proj[1].2 + w[2] * proj[2].2;
            let at = y * SIZE + x;
            if z < depth[at] {
                depth[at] = z;
                image[at] = [0, 1, 2].map(|ch| (0..3).map(|k| w[k] * c[k][ch] as f64).sum());
            }
        }
    }
}
