//! Renders a baked `.glb` (its `COLOR_0`) to a PNG with the library's rasterizer
//! (`hemibake::bake::preview`, what `GET /v1/jobs/{id}/preview.png` and `hemibake bake
//! --preview` draw): `cargo run --release --example render -- IN.glb OUT.png [WIDTHxHEIGHT]
//! [--camera cornell]`. Without `--camera` the view frames the scene; `cornell` is the Cornell
//! box's published camera (from (0.278, 0.273, −0.8) m looking along +z, 39.3° vertical field
//! of view).

use glam::DVec3;
use hemibake::bake::preview::{render_png, View};
use hemibake::scene::Camera;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let cornell = args.iter().any(|a| a == "--camera") && args.iter().any(|a| a == "cornell");
    let plain: Vec<&String> = args
        .iter()
        .filter(|a| !matches!(a.as_str(), "--camera" | "cornell"))
        .collect();
    if plain.len() < 2 {
        eprintln!("usage: render IN.glb OUT.png [WIDTHxHEIGHT] [--camera cornell]");
        std::process::exit(2);
    }
    let (w, h) = match plain.get(2) {
        Some(s) => {
            let (w, h) = s.split_once('x').ok_or("the size is WIDTHxHEIGHT")?;
            (w.parse()?, h.parse()?)
        }
        None => (512, 512),
    };
    let cameras = [Camera {
        eye: DVec3::new(0.278, 0.273, -0.8),
        forward: DVec3::Z,
        up: DVec3::Y,
        yfov: 39.3077f64.to_radians(),
    }];
    let view = if cornell {
        View::Camera(0)
    } else {
        View::Framed
    };
    let png = render_png(&std::fs::read(plain[0])?, &cameras, view, w, h)?;
    std::fs::write(plain[1], png)?;
    println!("{}", plain[1]);
    Ok(())
}
