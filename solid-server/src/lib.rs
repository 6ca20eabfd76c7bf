//! State-based peridynamics physics for continua's solid server: the linear peridynamic
//! solid (LPS) in 2D (plane strain and plane stress; Le, Chan & Schwartz 2014) on a square
//! lattice, with irreversible critical-stretch fracture, pore-pressure (Biot) loading and
//! explicit velocity-Verlet time integration.
//!
//! This crate is pure computation. It must not do IPC, touch files, read the environment,
//! print or log, or depend on `iceoryx2`, `clap` or `tracing`: the `solid-server` binary
//! (`src/main.rs`) owns all of that and drives a [`SolidModel`] through its public API.
//!
//! Layout: data are flat `f64` slices with `dim` values per particle (2 now, 3 later) and
//! bonds in CSR order ([`neighbors::Bonds`]); the kernels in [`lps`] and [`damage`] are free
//! functions on those slices. Every kernel gathers per particle (no scatter) in a fixed
//! order, so results are bit-identical for any rayon thread count.
//!
//! Modules: [`config`] (the `[solid]` table), [`lattice`], [`neighbors`] (cell list, CSR),
//! [`lps`] (dilatation, force, energy kernels), [`damage`] (bond breaking, notches,
//! damage), [`integrator`] (velocity Verlet, stable step), [`boundary`], [`model`].

pub mod boundary;
pub mod config;
pub mod damage;
pub mod error;
pub mod integrator;
pub mod lattice;
pub mod lps;
pub mod model;
pub mod neighbors;

pub use config::{ConfigError, SolidConfig};
pub use damage::break_bonds;
pub use error::SolidError;
pub use lps::{dilatation, force_density, force_density_and_break, LpsParams, Reference};
pub use model::{Qoi, SolidModel, SolidStepStats};
pub use neighbors::Bonds;

#[cfg(test)]
mod tests;
