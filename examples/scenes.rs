//! Writes the canonical scenes (the Cornell box and the analytic configurations) as `.glb`
//! files into a folder: `cargo run --release --example scenes -- OUT_DIR` (default `scenes/`),
//! and the scale benchmarks' levels (a hall at four densities, a building of rooms) into
//! `OUT_DIR/levels/`.

use std::path::PathBuf;

fn main() -> std::io::Result<()> {
    let dir = PathBuf::from(std::env::args().nth(1).unwrap_or_else(|| "scenes".into()));
    std::fs::create_dir_all(&dir)?;
    for (name, spec) in hemibake::scenes::all() {
        let path = dir.join(format!("{name}.glb"));
        std::fs::write(&path, spec.to_glb())?;
        println!("{}", path.display());
    }
    let levels = dir.join("levels");
    std::fs::create_dir_all(&levels)?;
    for (name, spec) in hemibake::scenes::levels() {
        let path = levels.join(format!("{name}.glb"));
        std::fs::write(&path, spec.to_glb())?;
        println!("{}", path.display());
    }
    Ok(())
}
