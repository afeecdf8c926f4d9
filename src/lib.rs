//! hemibake: diffuse global illumination (hemicube radiosity) baked into glTF scenes.
//!
//! The pipeline: [`scene::import`] turns glTF bytes into world-space triangles with radiosity
//! materials; [`mesh::subdivide`] cuts them into shooting patches and receiving elements;
//! [`visibility`] computes hemicube form factors over a [`bsp`] tree with one of the four
//! methods; [`solver::solve`] finds the radiosity; [`bake`] writes the baked glTF and the JSON
//! documents. [`scenes`] builds the canonical test scenes; [`inspect`] reports on a scene.

// Per-channel and per-element loops index several parallel arrays in step; zipped iterators
// would hide which arrays move together.
#![allow(clippy::needless_range_loop)]

pub mod bake;
pub mod bsp;
pub mod error;
pub mod geometry;
pub mod gltf_writer;
pub mod hemicube;
pub mod inspect;
pub mod mesh;
pub mod meter;
pub mod params;
pub mod plan;
pub mod scene;
pub mod scenes;
#[cfg(feature = "server")]
pub mod service;
pub mod solver;
pub mod visibility;

pub use error::Error;
