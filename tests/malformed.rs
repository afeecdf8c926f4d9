//! Damaged files: thousands of seeded mutations of valid .glb and .gltf bytes import to Ok or
//! to a clean error, never a panic.

mod common;

use hemibake::scenes;

/// xorshift64*: a fixed-seed generator, so every run mutates the same way.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
}

/// One random damage: bit flips, a truncation, a lying 32-bit field, or a huge count.
fn mutate(bytes: &[u8], rng: &mut Rng) -> Vec<u8> {
    let mut b = bytes.to_vec();
    match rng.below(4) {
        0 => {
            for _ in 0..1 + rng.below(8) {
                let i = rng.below(b.len());
                b[i] ^= 1 << rng.below(8);
            }
        }
        1 => b.truncate(rng.below(b.len())),
        2 => {
            let i = rng.below(b.len().saturating_sub(4).max(1));
            let v = [0u32, 1, 3, 0x7fff_ffff, u32::MAX, rng.next() as u32][rng.below(6)];
            b[i..i + 4].copy_from_slice(&v.to_le_bytes());
        }
        _ => {
            // Replace a decimal number in the JSON with a huge one (counts, offsets, indices).
            let digits: Vec<usize> = (0..b.len()).filter(|&i| b[i].is_ascii_digit()).collect();
            if let Some(&i) = digits.get(rng.below(digits.len().max(1))) {
                let huge = b"99999999999";
                b.splice(i..i + 1, huge.iter().copied());
            }
        }
    }
    b
}

fn survives(name: &str, bytes: &[u8], rounds: usize, seed: u64) {
    let mut rng = Rng(seed);
    for round in 0..rounds {
        let damaged = mutate(bytes, &mut rng);
        let outcome =
            std::panic::catch_unwind(|| common::load(&damaged).map(|s| s.triangles.len()));
        assert!(outcome.is_ok(), "{name}: round {round} panicked");
    }
}

#[test]
fn damaged_glb_never_panics() {
    survives(
        "cornell.glb",
        &scenes::cornell_box().to_glb(),
        3000,
        0x9E37_79B9_7F4A_7C15,
    );
}

#[test]
fn damaged_gltf_never_panics() {
    let bytes = std::fs::read("tests/data/khronos/SimpleSparseAccessor.gltf").unwrap();
    survives("SimpleSparseAccessor.gltf", &bytes, 2000, 42);
    survives(
        "closed_cube.gltf",
        &scenes::closed_cube(0.5, 1.0).to_gltf(),
        2000,
        7,
    );
}
