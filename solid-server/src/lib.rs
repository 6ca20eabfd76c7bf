//! State-based peridynamics physics for continua's solid server: the linear peridynamic
//! solid (LPS) in 3D and in 2D (plane strain and plane stress; Le, Chan & Schwartz 2014) on
//! a lattice or at mesh cell centroids, with irreversible critical-stretch fracture,
//! pore-pressure (Biot) and thermal loading, explicit velocity-Verlet and quasi-static
//! (ADR) integration.
//!
//! This crate is pure computation: it reads no file (the caller builds a configured mesh
//! and passes it to [`SolidModel::new`]), and must not do IPC, write files, read the
//! environment, print or log, or depend on `iceoryx2`, `clap` or `tracing`: the `solid-server` binary
//! (`src/main.rs`) owns all of that and drives a [`SolidModel`] through its public API.
//!
//! Layout: data are flat `f64` slices with `dim` values per particle; the model's bonds
//! live in the blocked [`BondList`] ([`bond_list`]: blocks of 8 particles, one bond per
//! particle in each slot, regular slots sharing a neighbour base and a length), and the
//! reference kernels in [`lps`] and [`damage`] work on plain CSR families
//! ([`neighbors::Bonds`]). Every kernel gathers per particle (no scatter) in a fixed
//! order, so results are bit-identical for any rayon thread count.
//!
//! Modules: [`config`] (the `[solid]` table), [`lattice`] (lattice / mesh particles,
//! locality order for mesh particles); from the `solid-kernels` crate, re-exported here
//! under the same names: [`neighbors`] (cell-list search, CSR families),
//! [`bond_list`] (the model's bond store), [`kernel`] (the model's two-pass 2D/3D LPS
//! kernels: dilatation + per-particle coefficients, then force + breaking; portable loops
//! and AVX-512 loops chosen at run time, agreeing to a few ulp; the corrected loops of the
//! default position-aware correction, set up by [`correction`]), [`lps`] and [`damage`]
//! (reference kernels on f64 bonds, notches), [`integrator`] (velocity Verlet, stable
//! step), [`boundary`], [`model`] (parameters, caches and the [`SolidState`] that
//! [`SolidModel::snapshot`] / [`SolidModel::restore`] save and reinstall bit-exactly), and
//! the self-contained [`random_field`], [`fragments`],
//! [`adr`], [`fracture`] modules, wired in by the private `wiring` module (which also
//! resolves the `point` / `region` probe QoIs of [`config::ProbeField`]s, and the
//! `reaction` / `strain` QoIs, on the particles), and [`traction`] (traction and pressure
//! boundaries as body-force densities).
//!
//! Outputs: [`SolidModel::qois`] ([`QoiValue`]s) and [`SolidModel::record_fields`]
//! (`proto::RecordField`s: displacement, velocity, damage and the dilatation θ of the
//! current displacement, [`SolidModel::current_dilatation`]).

pub mod adr;
pub mod anchor;
pub mod boundary;
pub mod config;
pub mod correction;
pub mod crack_pressure;
pub mod damage;
pub mod error;
pub mod fracture;
pub mod fragments;
pub mod integrator;
pub mod lattice;
mod load_step;
pub mod lps;
pub mod model;
pub mod newton;
pub mod plate;
pub mod random_field;
pub mod traction;
mod wiring;

// The hot loops live in `solid-kernels` (compiled once, not again for the unit tests);
// they keep their paths here.
pub use solid_kernels::{bond_list, kernel, neighbors};

pub use bond_list::BondList;
pub use config::{ConfigError, SolidConfig};
pub use damage::break_bonds;
pub use error::SolidError;
pub use lps::{dilatation, force_density, force_density_and_break, LpsParams, Reference};
pub use model::{KnownParticles, SolidModel, SolidState, SolidStepStats};
pub use neighbors::Bonds;
pub use proto::QoiValue;

#[cfg(test)]
mod test_support;

#[cfg(test)]
mod tests;

#[cfg(test)]
mod tests_bond_based;

#[cfg(test)]
mod tests_features;

#[cfg(test)]
mod tests3d;

#[cfg(test)]
mod tests_state;

#[cfg(test)]
mod tests_validation;
