//! [`SolidModel::new`]: validation, particles, blocks, bonds, notches, weighted volumes,
//! critical stretches, constraints and the initial state. Every refusal is a
//! [`SolidError::Config`] naming the key relative to `[solid]`.

use super::{Caches, Params, SolidModel, SolidState};
use crate::bond_list::{build_bond_list, build_lattice_bond_list};
use crate::boundary::build_constraints;
use crate::config::{Correction, Interface, MaterialConfig, PartialVolume, Plane, SolidConfig};
use crate::damage::apply_notch_list;
use crate::error::SolidError;
use crate::integrator::{micromodulus_2d, micromodulus_3d, stable_time_step};
use crate::kernel::{self, BlockMaterial, Ctx, ForceModel, Soa, StretchRule, WeightFn};
use crate::lattice::{lattice, locality_order, mesh_particles};
use crate::lps::{biot_in_plane, kappa_prime, LpsParams};
use crate::ConfigError;
use rayon::prelude::*;

/// Relative (to the spacing) widening of boundary boxes against round-off.
const REGION_REL_TOL: f64 = 1.0e-9;

/// The kernel constants of a block. A bond-based block keeps the bulk modulus K and takes
/// the shear modulus its fixed Poisson ratio implies ([`ForceModel::BondBased`]): ν = 1/4,
/// μ = 3K/5 in 3D and plane strain; ν = 1/3, μ = 3K/8 in plane stress (so that κ' = 2μ);
/// its pore-pressure and thermal coefficients follow from K and that μ as for LPS.
fn block_material(
    dim: usize,
    plane: Option<Plane>,
    m: &MaterialConfig,
    model: ForceModel,
) -> BlockMaterial {
    let k = m.bulk_modulus;
    let mu = match (model, dim, plane) {
        (ForceModel::Lps, _, _) => m.shear_modulus,
        (ForceModel::BondBased, 2, Some(Plane::Stress)) => 0.375 * k,
        (ForceModel::BondBased, _, _) => 0.6 * k,
    };
    if dim == 3 {
        BlockMaterial {
            kappa: k,
            mu,
            alpha: m.biot_coefficient,
            tau: 3.0 * k * m.thermal_expansion,
            density: m.density,
            model,
        }
    } else {
        let plane = plane.unwrap_or(Plane::Strain);
        let kp = kappa_prime(plane, k, mu);
        BlockMaterial {
            kappa: kp,
            mu,
            alpha: biot_in_plane(plane, k, mu, m.biot_coefficient),
            tau: match plane {
                Plane::Strain => 3.0 * k * m.thermal_expansion,
                Plane::Stress => 2.0 * kp * m.thermal_expansion,
            },
            density: m.density,
            model,
        }
    }
}

/// A model's particles as its set-up knows them before the bonds
/// ([`SolidModel::with_force_model_announcing`]).
#[derive(Debug, Clone, Copy)]
pub struct KnownParticles<'a> {
    pub dim: usize,
    /// `dim` per particle, m.
    pub positions: &'a [f64],
    /// m^dim.
    pub volumes: &'a [f64],
    /// Block of each particle (0 = `[material]`, k = `block[k − 1]`).
    pub block_ids: &'a [u32],
    pub block_names: &'a [String],
}

impl SolidModel {
    /// Validates `cfg`, builds particles, families, pre-notches, boundary sets and the
    /// initial state.
    ///
    /// `mesh` is the mesh `cfg.mesh` describes, built by the caller (the library reads no
    /// file: a generator spec gives it with [`mesh::MeshSpec::generate`], a gmsh spec with
    /// `mesh::io::load`); it must be `None` for a lattice. Refusals are
    /// [`SolidError::Config`] with the key relative to `[solid]`: besides
    /// [`SolidConfig::validate`], a mesh missing or unexpected (`mesh`), a mesh whose
    /// dimension contradicts `model.plane`, a horizon longer than the body
    /// (`model.horizon`), a boundary or block selecting no particle
    /// (`boundary[i].region`), a fixed step above the stable estimate
    /// (`integrator.time_step`), a probe QoI whose box selects no particle
    /// (`qoi[i].region`), whose point is farther than the horizon from every particle
    /// (`qoi[i].point`) or whose field the model's dimension lacks (`qoi[i].field`).
    pub fn new(cfg: &SolidConfig, mesh: Option<mesh::Mesh>) -> Result<SolidModel, SolidError> {
        Self::with_force_model(cfg, mesh, ForceModel::Lps)
    }

    /// [`SolidModel::new`] with the given force state. A bond-based model ignores
    /// `model.correction` (the correction is one of the LPS weights) and uses the bulk
    /// modulus of each material with its own fixed Poisson ratio
    /// ([`ForceModel::BondBased`]).
    pub fn with_force_model(
        cfg: &SolidConfig,
        mesh: Option<mesh::Mesh>,
        force_model: ForceModel,
    ) -> Result<SolidModel, SolidError> {
        Self::build(cfg, mesh, force_model, true, &mut |_| {})
    }

    /// [`SolidModel::with_force_model`] that hands the particles to `particles_known`
    /// as soon as they are placed, assigned to blocks and ordered (before the bonds,
    /// the correction and everything else), so a caller can publish them while the
    /// rest is built. They are the model's particles, in its order.
    pub fn with_force_model_announcing(
        cfg: &SolidConfig,
        mesh: Option<mesh::Mesh>,
        force_model: ForceModel,
        particles_known: &mut dyn FnMut(KnownParticles<'_>),
    ) -> Result<SolidModel, SolidError> {
        Self::build(cfg, mesh, force_model, true, particles_known)
    }

    /// Everything [`SolidModel::with_force_model`] refuses, for `solid-server check`: the
    /// model is built without the position-aware correction's weights (which cannot fail
    /// on a valid table, and are most of the set-up of a large lattice), except where a
    /// given explicit `time_step` is judged against the stable step, which they scale.
    /// The model returned is for describing the discretization, not for running.
    pub fn check_with_force_model(
        cfg: &SolidConfig,
        mesh: Option<mesh::Mesh>,
        force_model: ForceModel,
    ) -> Result<SolidModel, SolidError> {
        let judged_step = cfg.integrator.kind == crate::config::IntegratorKind::Verlet
            && cfg.integrator.time_step.is_some();
        Self::build(cfg, mesh, force_model, judged_step, &mut |_| {})
    }

    fn build(
        cfg: &SolidConfig,
        mesh: Option<mesh::Mesh>,
        force_model: ForceModel,
        with_correction: bool,
        particles_known: &mut dyn FnMut(KnownParticles<'_>),
    ) -> Result<SolidModel, SolidError> {
        cfg.validate()?;
        // Particles and their mesh regions.
        let (mut particles, region_names) = match (&cfg.lattice, &cfg.mesh, mesh) {
            (Some(l), _, None) => (lattice(l), Vec::new()),
            (Some(_), _, Some(_)) => {
                return Err(ConfigError::new(
                    "mesh",
                    "a mesh was given but the config uses `lattice`",
                )
                .into())
            }
            (None, Some(_), None) => {
                return Err(ConfigError::new(
                    "mesh",
                    "the mesh must be built by the caller and passed to `SolidModel::new`",
                )
                .into())
            }
            (None, Some(spec), Some(mesh)) => {
                if let Some(d) = spec.dim() {
                    if d != mesh.dim {
                        return Err(ConfigError::new(
                            "mesh",
                            format!("the given mesh is {}D, the spec {d}D", mesh.dim),
                        )
                        .into());
                    }
                }
                (mesh_particles(&mesh), mesh.region_names.clone())
            }
            (None, None, _) => unreachable!("validated"),
        };
        let dim = particles.dim;
        if particles.is_empty() {
            let key = if cfg.lattice.is_some() {
                "lattice"
            } else {
                "mesh"
            };
            return Err(ConfigError::new(key, "no particles").into());
        }
        if dim == 2 && cfg.model.plane.is_none() {
            return Err(ConfigError::new("model.plane", "required in 2D").into());
        }
        if dim == 3 && cfg.model.plane.is_some() {
            return Err(ConfigError::new("model.plane", "only allowed in 2D").into());
        }
        let n = particles.len();
        let spacing = cfg.spacing().unwrap_or_else(|| {
            (particles.volumes.iter().sum::<f64>() / n as f64).powf(1.0 / dim as f64)
        });
        let tol = REGION_REL_TOL * spacing;
        check_horizon_fits(dim, &particles.positions, spacing, cfg.model.horizon)?;

        // Blocks: 0 = `[material]`, k = block[k − 1]; later entries win.
        let mut block_names = vec!["default".to_string()];
        let mut mats = vec![&cfg.material];
        let mut block_ids = vec![0u32; n];
        for (k, b) in cfg.block.iter().enumerate() {
            block_names.push(b.name.clone());
            mats.push(&b.material);
            let id = (k + 1) as u32;
            let region_id = match &b.mesh_region {
                Some(name) => Some(region_names.iter().position(|r| r == name).ok_or_else(|| {
                    ConfigError::new(
                        format!("block[{k}].mesh_region"),
                        format!("the mesh has no region `{name}` ({region_names:?})"),
                    )
                })? as u32),
                None => None,
            };
            let mut hits = 0usize;
            for (i, bid) in block_ids.iter_mut().enumerate() {
                let hit = match (&b.region, region_id) {
                    (Some(r), _) => r.contains(&particles.positions[i * dim..(i + 1) * dim], tol),
                    (None, Some(rid)) => particles.regions[i] == rid,
                    _ => false,
                };
                if hit {
                    *bid = id;
                    hits += 1;
                }
            }
            if hits == 0 {
                let key = if b.region.is_some() {
                    "region"
                } else {
                    "mesh_region"
                };
                return Err(ConfigError::new(
                    format!("block[{k}].{key}"),
                    format!("selects no particle (block `{}`)", b.name),
                )
                .into());
            }
        }
        particles.regions = block_ids;

        // Locality order, then bonds. A lattice keeps its raster order (x fastest): a
        // lattice translation is then an index shift, so the bonds of a block of
        // consecutive sites share slots and the kernels read neighbours contiguously
        // (`bond_list`). Mesh particles go into Morton-of-cells order.
        if cfg.lattice.is_none() {
            let order = locality_order(dim, &particles.positions, cfg.model.horizon);
            particles.permute(&order);
        }
        let block_ids = std::mem::take(&mut particles.regions);
        particles_known(KnownParticles {
            dim,
            positions: &particles.positions,
            volumes: &particles.volumes,
            block_ids: &block_ids,
            block_names: &block_names,
        });
        let keep_all = |_: usize, _: usize| true;
        let same_block = |i: usize, j: usize| block_ids[i] == block_ids[j];
        let keep: &(dyn Fn(usize, usize) -> bool + Sync) = match cfg.model.interface {
            Interface::None => &same_block,
            _ => &keep_all,
        };
        let mut bonds = match (particles.raster, &cfg.lattice) {
            (Some(counts), Some(l)) => build_lattice_bond_list(
                dim,
                &particles.positions,
                counts,
                l.spacing,
                cfg.model.horizon,
                keep,
            ),
            _ => build_bond_list(dim, &particles.positions, cfg.model.horizon, keep),
        };
        let mut notch_broken = 0;
        for notch in &cfg.notch {
            notch_broken += apply_notch_list(
                &particles.positions,
                &mut bonds,
                notch.from,
                notch.to,
                cfg.model.horizon,
            );
        }

        // `[[crack_path]]`: the bonds that may break, as intact-mask bits.
        let crack_path = (!cfg.crack_path.is_empty()).then(|| {
            let (regular, irregular) = bonds.present_masks();
            let (mut reg, mut irr) = (vec![0u8; regular.len()], vec![0u8; irregular.len()]);
            for path in &cfg.crack_path {
                let ids = crate::damage::bonds_crossing(
                    &particles.positions,
                    &bonds,
                    path.from,
                    path.to,
                    cfg.model.horizon,
                );
                for id in ids {
                    let (slot, bit) = (
                        id / crate::bond_list::LANES,
                        1u8 << (id % crate::bond_list::LANES),
                    );
                    match slot.checked_sub(reg.len()) {
                        None => reg[slot] |= bit,
                        Some(s) => irr[s] |= bit,
                    }
                }
            }
            (reg, irr)
        });

        let weight = WeightFn {
            influence: cfg.model.influence,
            horizon: cfg.model.horizon,
            beta_spacing: match cfg.model.partial_volume {
                PartialVolume::None => None,
                PartialVolume::Lammps => Some(spacing),
            },
        };
        let materials: Vec<BlockMaterial> = mats
            .iter()
            .map(|m| block_material(dim, cfg.model.plane, m, force_model))
            .collect();
        let inv_rho: Vec<f64> = materials.iter().map(|m| 1.0 / m.density).collect();
        let reference_temperature: Vec<f64> = mats
            .iter()
            .map(|m| m.reference_temperature.unwrap_or(0.0))
            .collect();
        let params0 = LpsParams {
            dim,
            kappa: materials[0].kappa,
            mu: materials[0].mu,
            alpha: materials[0].alpha,
        };

        let positions_soa = Soa::from_aos(dim, &particles.positions);
        let mut m = vec![0.0; n];
        {
            let ctx = Ctx {
                dim,
                positions: &particles.positions,
                positions_soa: &positions_soa,
                volumes: &particles.volumes,
                block: &block_ids,
                weight,
                materials: &materials,
                m: &[],
                correction: None,
                only_blocks: None,
            };
            kernel::weighted_volume(&ctx, &bonds, &mut m);
        }
        // Position-aware weights from the families as they are now (pre-notches cut).
        let correction = match (force_model, cfg.model.correction) {
            _ if !with_correction => None,
            (ForceModel::BondBased, _) | (_, Correction::None) => None,
            (ForceModel::Lps, Correction::PositionAware) => {
                Some(crate::correction::build(&crate::correction::Site {
                    dim,
                    positions: &particles.positions,
                    volumes: &particles.volumes,
                    bonds: &bonds,
                    weight,
                    block: &block_ids,
                    materials: &materials,
                }))
            }
        };

        // Critical stretch per particle.
        let mut sc = vec![0f32; n];
        let mut derived = Vec::new();
        if force_model == ForceModel::BondBased {
            derived.push(proto::DerivedValue {
                name: "bond_based_shear_modulus".into(),
                unit: "Pa".into(),
                values: materials.iter().map(|m| m.mu).collect(),
            });
        }
        for (k, mat) in mats.iter().enumerate() {
            let key = if k == 0 {
                "material".to_string()
            } else {
                format!("block[{}].material", k - 1)
            };
            // One block reports `critical_stretch`; several, `critical_stretch.<block>`.
            let suffix = if mats.len() > 1 {
                format!(".{}", block_names[k])
            } else {
                String::new()
            };
            let (values, report) = crate::wiring::critical_stretch(
                &key,
                dim,
                cfg.model.plane,
                cfg.model.horizon,
                mat,
                &particles.positions,
                &block_ids,
                k as u32,
                &suffix,
            )?;
            derived.extend(report);
            for (i, s) in values {
                sc[i] = s as f32;
            }
        }

        let mut setup = build_constraints(
            dim,
            &particles.positions,
            &block_ids,
            &block_names,
            &cfg.boundary,
            tol,
        )?;
        let load_site = crate::traction::LoadSite {
            dim,
            positions: &particles.positions,
            volumes: &particles.volumes,
            bonds: &bonds,
            block_ids: &block_ids,
            block_names: &block_names,
            spacing: cfg.spacing(),
            horizon: cfg.model.horizon,
            tol,
        };
        let loads =
            crate::traction::Loads::build(&load_site, &cfg.boundary, &mut setup.body_force)?;
        let constraints = &setup.constraints;
        let plates = crate::plate::build(
            dim,
            &cfg.boundary,
            |bi| {
                crate::boundary::select(
                    dim,
                    &particles.positions,
                    &block_ids,
                    &block_names,
                    bi,
                    &cfg.boundary[bi],
                    tol,
                )
            },
            |dof| {
                constraints
                    .list
                    .binary_search_by_key(&(dof as u32), |c| c.dof)
                    .is_ok()
            },
        )?;

        let mut u = vec![0.0; n * dim];
        if let Some(ini) = &cfg.initial {
            let h = &ini.displacement_gradient;
            let c = ini.center.clone().unwrap_or_else(|| vec![0.0; dim]);
            u.par_chunks_mut(dim)
                .zip(particles.positions.par_chunks(dim))
                .for_each(|(ui, x)| {
                    for r in 0..dim {
                        ui[r] = (0..dim).map(|cc| h[r][cc] * (x[cc] - c[cc])).sum();
                    }
                });
        }
        let mut v = vec![0.0; n * dim];
        for (i, vec) in &setup.initial_velocity {
            v[i * dim..(i + 1) * dim].copy_from_slice(&vec[..dim]);
        }

        let it = &cfg.integrator;
        // With the correction, each particle's term is scaled by the stiffness ratio of
        // its corrected weights (`correction::stable`).
        let stiffness_ratio = correction.as_ref().map(|c| &c.stiffness_ratio);
        let dt_estimate = stable_time_step(&bonds, &particles.volumes, &|i| {
            let mat = &materials[block_ids[i] as usize];
            let c = if dim == 3 {
                micromodulus_3d(mat.kappa, cfg.model.horizon)
            } else {
                micromodulus_2d(mat.kappa, cfg.model.horizon)
            };
            (mat.density, c * stiffness_ratio.map_or(1.0, |r| r[i]))
        });
        let dt_stable = match it.time_step {
            Some(dt) => {
                if dt > dt_estimate {
                    return Err(ConfigError::new(
                        "integrator.time_step",
                        format!("{dt} s exceeds the stable step estimate {dt_estimate} s"),
                    )
                    .into());
                }
                dt
            }
            None => it.safety_factor * dt_estimate,
        };

        let qoi = crate::wiring::plan_qois(
            &cfg.qoi,
            dim,
            &particles.positions,
            &particles.volumes,
            cfg.model.horizon,
            tol,
            &crate::wiring::BoundarySets {
                boundaries: &cfg.boundary,
                block_ids: &block_ids,
                block_names: &block_names,
            },
        )?;

        let params = Params {
            dim,
            positions: particles.positions,
            positions_soa,
            volumes: particles.volumes,
            block_ids,
            block_names,
            m,
            materials,
            reference_temperature,
            inv_rho,
            params0,
            weight,
            rule: match cfg.model.interface {
                Interface::Stronger => StretchRule::MaxAcross,
                _ => StretchRule::Min,
            },
            sc,
            body: setup.body_force,
            loads,
            plates,
            constraints: setup.constraints,
            damping: it.damping,
            kind: it.kind,
            adr_max_iterations: it.max_iterations.unwrap_or(match it.kind {
                crate::config::IntegratorKind::Newton => 50,
                _ => 100_000,
            }),
            adr_tolerance: it.tolerance.unwrap_or(1.0e-6),
            adr_break_tolerance: it.break_tolerance,
            adr_max_break_rounds: it.max_break_rounds,
            dynamic_below: it.dynamic_below,
            lagged_breaking: it.lagged_breaking,
            crack_path,
            qoi,
            dt_estimate,
            dt_stable,
            correction,
            derived,
            fluid_in_cracks: cfg.model.fluid_in_cracks,
        };
        let state = SolidState {
            displacement: u,
            velocity: v,
            force: vec![0.0; n * dim],
            force_current: false,
            regular_intact: bonds.intact_masks().0.to_vec(),
            irregular_intact: bonds.intact_masks().1.to_vec(),
            damage: vec![0.0; n],
            broken_bonds: notch_broken / 2,
            capture_time: None,
            captured: vec![0.0; params.constraints.list.len()],
            pore_pressure: vec![0.0; n],
            temperature_change: None,
            load_time: 0.0,
            dynamic: false,
        };
        let mut model = SolidModel {
            params,
            bonds,
            state,
            cache: Caches::new(n),
        };
        model.update_damage();
        Ok(model)
    }
}

/// `model.horizon` must not exceed the body: longer than every extent of the body (the
/// particles' bounding box plus one `spacing`), one family would be the whole body.
fn check_horizon_fits(
    dim: usize,
    positions: &[f64],
    spacing: f64,
    horizon: f64,
) -> Result<(), ConfigError> {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for x in positions.chunks_exact(dim) {
        for k in 0..dim {
            lo[k] = lo[k].min(x[k]);
            hi[k] = hi[k].max(x[k]);
        }
    }
    let longest = (0..dim).map(|k| hi[k] - lo[k]).fold(0.0, f64::max) + spacing;
    if horizon > longest {
        return Err(ConfigError::new(
            "model.horizon",
            format!("{horizon} m is longer than the body (largest extent {longest} m)"),
        ));
    }
    Ok(())
}
