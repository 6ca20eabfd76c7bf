//! State-based peridynamics physics for continua's solid server: the linear peridynamic
//! solid (LPS) in 3D and in 2D (plane strain and plane stress; Le, Chan & Schwartz 2014) on
//! a lattice or at mesh cell centroids, with irreversible critical-stretch fracture,
//! pore-pressure (Biot) and thermal loading, explicit velocity-Verlet and quasi-static
//! (ADR) integration.
//!
//! This crate is pure computation (the one file it reads is a configured gmsh mesh). It
//! must not do IPC, write files, read the environment,
//! print or log, or depend on `iceoryx2`, `clap` or `tracing`: the `solid-server` binary
//! (`src/main.rs`) owns all of that and drives a [`SolidModel`] through its public API.
//!
//! Layout: data are flat `f64` slices with `dim` values per particle (2 now, 3 later) and
//! bonds in CSR order ([`neighbors::Bonds`]); the kernels in [`lps`] and [`damage`] are free
//! functions on those slices. Every kernel gathers per particle (no scatter) in a fixed
//! order, so results are bit-identical for any rayon thread count.
//!
//! Modules: [`config`] (the `[solid]` table), [`lattice`] (lattice / mesh particles,
//! locality order), [`neighbors`] (cell list, CSR; the compact [`BondList`] the model runs
//! on: u32 neighbour + f32 length whose sign bit marks a broken bond, 8 B per directed
//! bond), [`kernel`] (the model's two-pass 2D/3D LPS kernels: dilatation + per-particle
//! coefficients, then force + breaking; lane-blocked, compiled for AVX-512 when the CPU has it,
//! bit-identical results either way and for any thread count), [`lps`] and [`damage`]
//! (reference kernels on f64 bonds, notches), [`integrator`] (velocity Verlet, stable
//! step), [`boundary`], [`model`], and the self-contained [`random_field`], [`fragments`],
//! [`adr`], [`fracture`] modules, wired in by the private `wiring` module.

pub mod adr;
pub mod anchor;
pub mod bond_list;
pub mod boundary;
pub mod config;
pub mod damage;
pub mod error;
pub mod fracture;
pub mod fragments;
pub mod integrator;
pub mod kernel;
pub mod lattice;
pub mod lps;
pub mod model;
pub mod neighbors;
pub mod random_field;
mod wiring;

pub use config::{ConfigError, SolidConfig};
pub use damage::break_bonds;
pub use error::SolidError;
pub use lps::{dilatation, force_density, force_density_and_break, LpsParams, Reference};
pub use model::{Qoi, SolidModel, SolidStepStats};
pub use bond_list::BondList;
pub use neighbors::Bonds;

#[cfg(test)]
mod tests;

#[cfg(test)]
mod tests_features;

#[cfg(test)]
mod tests3d;
