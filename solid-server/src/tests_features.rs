//! Model-level tests of the features that `tests` and `tests3d` do not cover, each against
//! a closed-form or exact expectation, by concern:
//! - [`influence`]: the Gaussian influence function (weighted volume, exact dilatation,
//!   lattice-sum stresses, forces against the reference kernels);
//! - [`loads`]: thermal strain (free expansion is force-free in 3D, plane strain and plane
//!   stress), velocity boundary tables, body forces;
//! - [`mesh_particles`]: particles at mesh cell centroids;
//! - [`fracture`]: the `interface` rule for the critical stretch of cross-block bonds, and
//!   ADR quasi-static fracture;
//! - [`probes`]: the `point` / `region` probe QoIs;
//! - [`traction`]: traction and pressure boundaries (total force, bars under traction,
//!   a thick cylinder under internal pressure), the `reaction` and `strain` QoIs;
//! - [`plates`]: rigid plates (a block squeezed between two, the config's refusals).
//! - [`vessel`]: a lattice cut to a cylinder, pressures from the pore pressure of a set,
//!   the fragments of one block, ADR turning to dynamics;
//!
//! This file holds what they share: the test bodies' constants and configs, and small
//! helpers on a model.

mod fracture;
mod influence;
mod loads;
mod mesh_particles;
mod newton;
mod plates;
mod probes;
mod traction;
mod vessel;

use crate::config::SolidConfig;
use crate::SolidModel;
use nalgebra::Matrix3;

/// Lattice spacing of every test body, m.
const A: f64 = 1.0e-3;
/// Horizon, m (3.015 spacings, as in the other tests).
const DELTA: f64 = 3.015e-3;
/// 3D material (the `tests3d` cube): K, μ in Pa.
const K3: f64 = 12.0e9;
const MU3: f64 = 9.0e9;
/// 2D material (the `tests` plate): K, μ in Pa, ρ in kg/m^3.
const K2: f64 = 1.0e10;
const MU2: f64 = 6.0e9;
const RHO2: f64 = 2500.0;

fn parse(s: &str) -> SolidConfig {
    SolidConfig::from_toml_str(s).unwrap_or_else(|e| panic!("config: {e}\n{s}"))
}

/// `correction = "none"` (the plain LPS these tests were written for) unless `extra`
/// chooses the correction itself.
fn plain_unless_chosen(extra: &str) -> &'static str {
    if extra.contains("correction =") {
        ""
    } else {
        "correction = \"none\""
    }
}

/// Simple cubic lattice n × n × n of spacing [`A`] from the origin; `extra` is appended
/// after `[model]` (model keys first, then further tables). Plain LPS unless `extra` sets
/// `correction` ([`plain_unless_chosen`]).
fn cube(n: usize, influence: &str, extra: &str) -> SolidConfig {
    let l = n as f64 * A;
    let plain = plain_unless_chosen(extra);
    parse(&format!(
        r#"[lattice]
x = [0.0, {l:e}]
y = [0.0, {l:e}]
z = [0.0, {l:e}]
spacing = {A:e}
[material]
density = 2200.0
bulk_modulus = {K3:e}
shear_modulus = {MU3:e}
critical_stretch = inf
[model]
horizon = {DELTA:e}
influence = "{influence}"
{plain}
{extra}
"#
    ))
}

/// Square lattice nx × ny of spacing [`A`] from the origin (2D, `plane` given); plain LPS
/// unless `extra` sets `correction`.
fn plate(nx: usize, ny: usize, plane: &str, extra: &str) -> SolidConfig {
    let (lx, ly) = (nx as f64 * A, ny as f64 * A);
    let plain = plain_unless_chosen(extra);
    parse(&format!(
        r#"[lattice]
x = [0.0, {lx:e}]
y = [0.0, {ly:e}]
spacing = {A:e}
[material]
density = {RHO2:e}
bulk_modulus = {K2:e}
shear_modulus = {MU2:e}
critical_stretch = inf
[model]
plane = "{plane}"
horizon = {DELTA:e}
influence = "one"
{plain}
{extra}
"#
    ))
}

/// u = H (X − c) on every particle at construction (the leading `dim` × `dim` block of
/// `h` used).
fn with_gradient(cfg: &mut SolidConfig, h: &Matrix3<f64>, c: &[f64; 3]) {
    let d = cfg.dim().expect("a lattice");
    cfg.initial = Some(crate::config::InitialConfig {
        displacement_gradient: (0..d)
            .map(|r| (0..d).map(|q| h[(r, q)]).collect())
            .collect(),
        center: Some(c[..d].to_vec()),
    });
}

/// Distance of particle `i` to the surface of the box [0, extent[k]] (k < dim).
fn depth(m: &SolidModel, i: usize, extent: &[f64]) -> f64 {
    let d = m.dim();
    (0..d)
        .map(|k| {
            let x = m.positions()[i * d + k];
            x.min(extent[k] - x)
        })
        .fold(f64::INFINITY, f64::min)
}

/// Deterministic pseudo-random numbers in [-0.5, 0.5).
fn noise(n: usize, seed: u64) -> Vec<f64> {
    let mut uniform = crate::test_support::lcg(seed);
    (0..n).map(|_| uniform() - 0.5).collect()
}

fn max_abs(v: &[f64]) -> f64 {
    v.iter().fold(0.0f64, |a, x| a.max(x.abs()))
}
