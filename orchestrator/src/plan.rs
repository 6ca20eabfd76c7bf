//! The coupling plan: which field goes from which server to which, through which
//! mapping. Built once from the config's exchanges and the servers' handshakes; the
//! coupling loop runs it and has no per-field code.

use anyhow::{bail, Result};
use proto::{CellReduction, CheckReport, FieldId, Hello, Location, Role};

use crate::mapping::{CellsFromParticles, NodalToParticles};

/// How a field is carried from one discretization to the other.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MappingKind {
    /// FE nodal values interpolated with the shape functions at the particles.
    NodesToParticles,
    /// The particles in each FE cell reduced to one value (nearest particle for a cell
    /// that holds none): the volume-weighted mean for an intensive field, the largest
    /// value for an opening ([`FieldId::cell_reduction`]).
    ParticlesToCells(CellReduction),
}

impl MappingKind {
    fn between(source: FieldId, target: FieldId) -> Option<MappingKind> {
        match (source.location(), target.location()) {
            (Location::Nodes, Location::Particles) => Some(MappingKind::NodesToParticles),
            (Location::Particles, Location::Cells) => {
                Some(MappingKind::ParticlesToCells(source.cell_reduction()))
            }
            _ => None,
        }
    }
}

/// One entry of the plan.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Exchange {
    pub source: FieldId,
    pub from: Role,
    pub mapping: MappingKind,
    pub target: FieldId,
    pub to: Role,
}

#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CouplingPlan {
    pub exchanges: Vec<Exchange>,
}

/// What one server said it gives and takes (at `check` and again at the handshake).
#[derive(Debug, Clone, Copy)]
pub struct Offer<'a> {
    pub build_id: &'a str,
    pub gives: &'a [FieldId],
    pub takes: &'a [FieldId],
}

impl<'a> From<&'a Hello> for Offer<'a> {
    fn from(h: &'a Hello) -> Offer<'a> {
        Offer {
            build_id: &h.build_id,
            gives: &h.gives,
            takes: &h.takes,
        }
    }
}

impl<'a> From<&'a CheckReport> for Offer<'a> {
    fn from(c: &'a CheckReport) -> Offer<'a> {
        Offer {
            build_id: &c.build_id,
            gives: &c.gives,
            takes: &c.takes,
        }
    }
}

impl CouplingPlan {
    /// Checks every configured exchange against what the servers said they give and take:
    /// a source must be given by one server, a target taken by the other, a mapping must
    /// exist between their locations, and in a run of two servers every field a server
    /// takes must be fed once (a server alone reads none).
    pub fn build(pairs: &[(FieldId, FieldId)], hellos: &[(Role, Offer)]) -> Result<CouplingPlan> {
        let giver = |f: FieldId| {
            hellos
                .iter()
                .find(|(_, h)| h.gives.contains(&f))
                .map(|(r, _)| *r)
        };
        let taker = |f: FieldId| {
            hellos
                .iter()
                .find(|(_, h)| h.takes.contains(&f))
                .map(|(r, _)| *r)
        };
        // What each build offers, for the refusals: "solid-server (BUILD) gives a, b".
        let offers = |gives: bool| {
            hellos
                .iter()
                .map(|(r, h)| {
                    let (what, fields) = if gives {
                        ("gives", h.gives)
                    } else {
                        ("takes", h.takes)
                    };
                    let keys: Vec<&str> = fields.iter().map(|f| f.key()).collect();
                    format!("{r} ({}) {what} {}", h.build_id, keys.join(", "))
                })
                .collect::<Vec<_>>()
                .join("; ")
        };
        let mut exchanges = Vec::new();
        for (i, &(source, target)) in pairs.iter().enumerate() {
            let key = format!("coupling.exchange[{i}]");
            let Some(from) = giver(source) else {
                bail!(
                    "`{key}.source`: no server of this run publishes `{}` ({})",
                    source.key(),
                    offers(true)
                );
            };
            let Some(to) = taker(target) else {
                bail!(
                    "`{key}.target`: no server of this run reads `{}` ({})",
                    target.key(),
                    offers(false)
                );
            };
            if from == to {
                bail!("`{key}`: {from} would feed itself `{}`", target.key());
            }
            if !source.is_scalar() || !target.is_scalar() {
                bail!(
                    "`{key}`: `{}` → `{}`: only scalar fields can be mapped yet",
                    source.key(),
                    target.key()
                );
            }
            let Some(mapping) = MappingKind::between(source, target) else {
                bail!(
                    "`{key}`: no mapping from `{}` ({:?}) to `{}` ({:?})",
                    source.key(),
                    source.location(),
                    target.key(),
                    target.location()
                );
            };
            if exchanges.iter().any(|e: &Exchange| e.target == target) {
                bail!("`{key}.target`: `{}` is fed twice", target.key());
            }
            if exchanges.iter().any(|e: &Exchange| e.source == source) {
                bail!(
                    "`{key}.source`: `{}` already feeds another exchange (one target per source)",
                    source.key()
                );
            }
            exchanges.push(Exchange {
                source,
                from,
                mapping,
                target,
                to,
            });
        }
        // An input no exchange feeds stays at its initial value (one-way coupling, or a
        // server alone).
        for (role, hello) in hellos {
            for t in hello.takes {
                if !exchanges.iter().any(|e| e.target == *t) {
                    tracing::debug!(%role, field = t.key(), "input not fed");
                }
            }
        }
        Ok(CouplingPlan { exchanges })
    }

    /// The exchanges that feed `role`.
    pub fn into_role(&self, role: Role) -> impl Iterator<Item = &Exchange> {
        self.exchanges.iter().filter(move |e| e.to == role)
    }
}

/// A built mapping operator.
pub enum Mapper {
    NodesToParticles(NodalToParticles),
    ParticlesToCells(CellsFromParticles, CellReduction),
}

impl Mapper {
    /// The mapped value at target entity `i`.
    pub fn value(&self, source: &[f64], i: usize) -> f64 {
        match self {
            Mapper::NodesToParticles(m) => m.value(source, i),
            Mapper::ParticlesToCells(m, how) => m.reduced(*how, source, i),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hello(gives: Vec<FieldId>, takes: Vec<FieldId>) -> Hello {
        Hello {
            server: "x".into(),
            build_id: "b".into(),
            protocol_version: proto::PROTOCOL_VERSION,
            pid: 1,
            dimensions: vec![2],
            capabilities: vec![],
            gives,
            takes,
        }
    }

    #[test]
    fn the_plan_follows_the_handshakes_and_refuses_what_does_not_fit() {
        let flow = hello(vec![FieldId::Pressure], vec![FieldId::DamageOnCells]);
        let solid = hello(
            vec![FieldId::Damage, FieldId::Displacement],
            vec![FieldId::PressureOnParticles],
        );
        let hellos = [
            (Role::Flow, Offer::from(&flow)),
            (Role::Solid, Offer::from(&solid)),
        ];
        let pairs = [
            (FieldId::Pressure, FieldId::PressureOnParticles),
            (FieldId::Damage, FieldId::DamageOnCells),
        ];
        let plan = CouplingPlan::build(&pairs, &hellos).unwrap();
        let into_solid: Vec<_> = plan.into_role(Role::Solid).collect();
        assert_eq!(into_solid.len(), 1);
        assert_eq!(into_solid[0].from, Role::Flow);
        assert_eq!(into_solid[0].mapping, MappingKind::NodesToParticles);
        let one_way = CouplingPlan::build(&pairs[..1], &hellos).unwrap();
        assert_eq!(one_way.into_role(Role::Flow).count(), 0, "one-way coupling");
        let e = CouplingPlan::build(&[(FieldId::Displacement, FieldId::DamageOnCells)], &hellos)
            .unwrap_err()
            .to_string();
        assert!(e.contains("only scalar fields"), "{e}");
        let e = CouplingPlan::build(&[(FieldId::Pressure, FieldId::DamageOnCells)], &hellos)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("`coupling.exchange[0]`: flow-server would feed itself"),
            "{e}"
        );
        let twice = [pairs[0], pairs[1], pairs[0]];
        let e = CouplingPlan::build(&twice, &hellos)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("`coupling.exchange[2].target`: `pressure_on_particles` is fed twice"),
            "{e}"
        );
        let e = CouplingPlan::build(&[(FieldId::CrackOpening, FieldId::DamageOnCells)], &hellos)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("`coupling.exchange[0].source`: no server of this run publishes `crack_opening` (flow-server (b) gives pressure; solid-server (b) gives damage, displacement)"),
            "{e}"
        );
        let alone = CouplingPlan::build(&[], &hellos[..1]).unwrap();
        assert!(alone.exchanges.is_empty(), "a server alone is fed nothing");
        assert_eq!(
            MappingKind::between(FieldId::Pressure, FieldId::DamageOnCells),
            None
        );
        assert_eq!(
            MappingKind::between(FieldId::Damage, FieldId::DamageOnCells),
            Some(MappingKind::ParticlesToCells(CellReduction::Mean))
        );
        assert_eq!(
            MappingKind::between(FieldId::CrackOpening, FieldId::CrackOpeningOnCells),
            Some(MappingKind::ParticlesToCells(CellReduction::Max))
        );
    }
}
