//! Boundary conditions on particle sets: a compact list of constrained degrees of freedom
//! (only constrained dofs cost memory), a dense body-force field when one is configured,
//! and initial velocities. Traction and pressure loads are built by [`crate::traction`]
//! on the same sets ([`select`]).

use crate::config::{BoundaryConfig, BoundaryKind, ConfigError};

/// How a constrained displacement component evolves (t absolute time, s).
#[derive(Debug, Clone, PartialEq)]
pub enum Rule {
    /// u = value + rate·t, v = rate (`fixed` and `roller` are (0, 0)).
    Linear {
        /// u at t = 0, m.
        value: f64,
        /// du/dt, m/s.
        rate: f64,
    },
    /// u = u0 (the displacement at the first advance), v = 0.
    Hold,
    /// u(t) piecewise linear through `[t, u]` rows, constant outside; v = slope.
    DisplacementTable(Vec<[f64; 2]>),
    /// v(t) piecewise linear through `[t, v]` rows (a single row: constant v), constant
    /// outside; u = u0 + ∫_{t_first}^{t} v.
    VelocityTable(Vec<[f64; 2]>),
}

/// Piecewise-linear value and slope of a table at t (constant beyond the ends).
pub(crate) fn interp(tab: &[[f64; 2]], t: f64) -> (f64, f64) {
    if t <= tab[0][0] {
        return (tab[0][1], 0.0);
    }
    let last = tab[tab.len() - 1];
    if t >= last[0] {
        return (last[1], 0.0);
    }
    let k = tab.partition_point(|r| r[0] <= t) - 1;
    let (a, b) = (tab[k], tab[k + 1]);
    let s = (b[1] - a[1]) / (b[0] - a[0]);
    (a[1] + s * (t - a[0]), s)
}

/// ∫_{tab[0].t}^{t} v(s) ds for the piecewise-linear, end-constant v of `tab`.
fn antiderivative(tab: &[[f64; 2]], t: f64) -> f64 {
    let t0 = tab[0][0];
    if t <= t0 {
        return tab[0][1] * (t - t0);
    }
    let mut acc = 0.0;
    for w in tab.windows(2) {
        let (a, b) = (w[0], w[1]);
        if t <= b[0] {
            let (v, _) = interp(tab, t);
            return acc + 0.5 * (a[1] + v) * (t - a[0]);
        }
        acc += 0.5 * (a[1] + b[1]) * (b[0] - a[0]);
    }
    let last = tab[tab.len() - 1];
    acc + last[1] * (t - last[0])
}

impl Rule {
    /// (u, v) at time t, given the captured displacement u0 and capture time t0.
    pub fn eval(&self, t: f64, u0: f64, t0: f64) -> (f64, f64) {
        match self {
            Rule::Linear { value, rate } => (value + rate * t, *rate),
            Rule::Hold => (u0, 0.0),
            Rule::DisplacementTable(tab) => interp(tab, t),
            Rule::VelocityTable(tab) => {
                let (v, _) = interp(tab, t);
                (u0 + antiderivative(tab, t) - antiderivative(tab, t0), v)
            }
        }
    }

    fn needs_capture(&self) -> bool {
        matches!(self, Rule::Hold | Rule::VelocityTable(_))
    }
}

/// One constrained dof.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Constraint {
    /// Dof index (particle·dim + component).
    pub dof: u32,
    /// Index into [`Constraints::rules`].
    pub rule: u32,
    /// Captured displacement (hold, velocity), m.
    pub u0: f64,
}

/// All constraints of a model.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Constraints {
    /// Rules.
    pub rules: Vec<Rule>,
    /// Constrained dofs, sorted by dof.
    pub list: Vec<Constraint>,
    /// Capture time (set at the first [`Constraints::apply`]).
    pub t0: Option<f64>,
}

/// What [`build_constraints`] produces.
#[derive(Debug, Clone, Default)]
pub struct BoundarySetup {
    /// Dof constraints.
    pub constraints: Constraints,
    /// Body force density, `dim` per particle, N/m^3 (None when no `body_force`).
    pub body_force: Option<Vec<f64>>,
    /// Initial velocity entries (particle, vector), later entries win.
    pub initial_velocity: Vec<(usize, Vec<f64>)>,
}

/// The particles boundary `bi` selects, ascending: by reference position in the inclusive
/// `region` box widened by `tol` (m), or by block (`block_names[id]`). An empty set is an
/// error naming `boundary[bi].region` (or `.block`).
pub fn select(
    dim: usize,
    positions: &[f64],
    block_ids: &[u32],
    block_names: &[String],
    bi: usize,
    b: &BoundaryConfig,
    tol: f64,
) -> Result<Vec<usize>, ConfigError> {
    let n = positions.len() / dim;
    if dim == 2 && b.region.as_ref().is_some_and(|r| r.z.is_some()) {
        return Err(ConfigError::new(
            format!("boundary[{bi}].region"),
            "`z` is only allowed in 3D (this model is 2D)",
        ));
    }
    let block = b
        .block
        .as_ref()
        .map(|name| block_names.iter().position(|s| s == name).map(|k| k as u32));
    let selected: Vec<usize> = (0..n)
        .filter(|&i| match (&b.region, block) {
            (Some(r), _) => r.contains(&positions[i * dim..(i + 1) * dim], tol),
            (None, Some(Some(id))) => block_ids[i] == id,
            _ => false,
        })
        .collect();
    if selected.is_empty() {
        let k = if b.region.is_some() {
            "region"
        } else {
            "block"
        };
        return Err(ConfigError::new(
            format!("boundary[{bi}].{k}"),
            format!("selects no particle (boundary `{}`)", b.name),
        ));
    }
    Ok(selected)
}

/// Builds the constraints, body forces and initial velocities (traction and pressure are
/// [`crate::traction`]'s). Particles are selected by [`select`]. Boundaries apply in
/// order; where sets overlap, the later entry wins per component. A set that selects no
/// particle is an error naming `boundary[i].region` (or `.block`).
pub fn build_constraints(
    dim: usize,
    positions: &[f64],
    block_ids: &[u32],
    block_names: &[String],
    boundaries: &[BoundaryConfig],
    tol: f64,
) -> Result<BoundarySetup, ConfigError> {
    let n = positions.len() / dim;
    let mut rule_of = vec![u32::MAX; n * dim];
    let mut rules = Vec::new();
    let mut body: Option<Vec<f64>> = None;
    let mut init_v = Vec::new();
    for (bi, b) in boundaries.iter().enumerate() {
        let selected = select(dim, positions, block_ids, block_names, bi, b, tol)?;
        let comp = || -> Result<usize, ConfigError> {
            b.component.map(|c| c.index()).ok_or_else(|| {
                ConfigError::new(
                    format!("boundary[{bi}].component"),
                    "required with this kind",
                )
            })
        };
        let mut set = |rule: Rule, comps: &[usize]| {
            rules.push(rule);
            let r = (rules.len() - 1) as u32;
            for &i in &selected {
                for &c in comps {
                    rule_of[i * dim + c] = r;
                }
            }
        };
        let all: Vec<usize> = (0..dim).collect();
        // The config check cannot know a Gmsh mesh's dimension; the model can.
        let vector = || -> Result<Vec<f64>, ConfigError> {
            let v = b.vector.clone().unwrap_or_default();
            if v.len() != dim {
                return Err(ConfigError::new(
                    format!("boundary[{bi}].vector"),
                    format!("needs {dim} values for this {dim}D model, got {}", v.len()),
                ));
            }
            Ok(v)
        };
        match b.kind {
            BoundaryKind::Fixed => set(
                Rule::Linear {
                    value: 0.0,
                    rate: 0.0,
                },
                &all,
            ),
            BoundaryKind::Roller => set(
                Rule::Linear {
                    value: 0.0,
                    rate: 0.0,
                },
                &[comp()?],
            ),
            BoundaryKind::Hold => set(Rule::Hold, &all),
            BoundaryKind::Displacement => {
                let rule = match &b.table {
                    Some(t) => Rule::DisplacementTable(t.clone()),
                    None => Rule::Linear {
                        value: b.value.unwrap_or(0.0),
                        rate: b.rate.unwrap_or(0.0),
                    },
                };
                set(rule, &[comp()?])
            }
            BoundaryKind::Velocity => {
                let tab = match &b.table {
                    Some(t) => t.clone(),
                    None => vec![[0.0, b.rate.unwrap_or(0.0)]],
                };
                set(Rule::VelocityTable(tab), &[comp()?])
            }
            BoundaryKind::BodyForce => {
                let v = vector()?;
                let bf = body.get_or_insert_with(|| vec![0.0; n * dim]);
                for &i in &selected {
                    bf[i * dim..(i + 1) * dim].copy_from_slice(&v);
                }
            }
            BoundaryKind::InitialVelocity => {
                let v = vector()?;
                for &i in &selected {
                    init_v.push((i, v.clone()));
                }
            }
            BoundaryKind::Traction | BoundaryKind::Pressure | BoundaryKind::RigidPlate => {}
        }
    }
    let list = rule_of
        .iter()
        .enumerate()
        .filter(|(_, &r)| r != u32::MAX)
        .map(|(dof, &rule)| Constraint {
            dof: dof as u32,
            rule,
            u0: 0.0,
        })
        .collect();
    Ok(BoundarySetup {
        constraints: Constraints {
            rules,
            list,
            t0: None,
        },
        body_force: body,
        initial_velocity: init_v,
    })
}

impl Constraints {
    /// Sets the constrained components at time `t` (s), capturing u0 at the first call;
    /// returns true if any value of `u` or `v` changed bitwise.
    pub fn apply(&mut self, t: f64, u: &mut [f64], v: &mut [f64]) -> bool {
        if self.t0.is_none() {
            self.t0 = Some(t);
            for c in &mut self.list {
                if self.rules[c.rule as usize].needs_capture() {
                    c.u0 = u[c.dof as usize];
                }
            }
        }
        let t0 = self.t0.unwrap_or(t);
        let mut changed = false;
        for c in &self.list {
            let (un, vn) = self.rules[c.rule as usize].eval(t, c.u0, t0);
            let k = c.dof as usize;
            changed |= un.to_bits() != u[k].to_bits() || vn.to_bits() != v[k].to_bits();
            u[k] = un;
            v[k] = vn;
        }
        changed
    }

    /// Sets only the velocities of constrained dofs at time `t` (after a kick).
    pub fn apply_velocity(&self, t: f64, v: &mut [f64]) {
        let t0 = self.t0.unwrap_or(t);
        for c in &self.list {
            v[c.dof as usize] = self.rules[c.rule as usize].eval(t, c.u0, t0).1;
        }
    }

    /// Replaces the rule of `dof` by u = value + rate·t (tests, scripted loading).
    pub fn prescribe(&mut self, dof: usize, value: f64, rate: f64) {
        self.rules.push(Rule::Linear { value, rate });
        let r = (self.rules.len() - 1) as u32;
        match self.list.binary_search_by_key(&(dof as u32), |c| c.dof) {
            Ok(k) => self.list[k].rule = r,
            Err(k) => self.list.insert(
                k,
                Constraint {
                    dof: dof as u32,
                    rule: r,
                    u0: 0.0,
                },
            ),
        }
    }

    /// Mask of constrained dofs (true = constrained), length `ndof`.
    pub fn mask(&self, ndof: usize) -> Vec<bool> {
        let mut m = vec![false; ndof];
        for c in &self.list {
            m[c.dof as usize] = true;
        }
        m
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{Component, RegionConfig};

    fn bc(name: &str, x: [f64; 2], y: [f64; 2], kind: BoundaryKind) -> BoundaryConfig {
        BoundaryConfig {
            name: name.into(),
            region: Some(RegionConfig {
                x,
                y,
                z: None,
                r: None,
            }),
            block: None,
            kind,
            component: None,
            value: None,
            rate: None,
            table: None,
            vector: None,
            normal: None,
            pore_pressure_of: None,
        }
    }

    #[test]
    fn boxes_select_and_later_entries_win() {
        let x = vec![0.5, 0.5, 1.5, 0.5, 2.5, 0.5];
        let mut b = bc("b", [1.5, 3.0], [0.5, 0.5], BoundaryKind::Displacement);
        b.component = Some(Component::Y);
        b.value = Some(1.0);
        b.rate = Some(2.0);
        let bcs = vec![bc("a", [0.0, 1.5], [0.0, 1.0], BoundaryKind::Fixed), b];
        let names = vec!["default".to_string()];
        let s = build_constraints(2, &x, &[0; 3], &names, &bcs, 1e-12).expect("ok");
        let mut c = s.constraints;
        let dofs: Vec<u32> = c.list.iter().map(|c| c.dof).collect();
        assert_eq!(dofs, vec![0, 1, 2, 3, 5]);
        let (mut u, mut v) = (vec![0.0; 6], vec![0.0; 6]);
        assert!(c.apply(0.5, &mut u, &mut v));
        assert_eq!(u, vec![0.0, 0.0, 0.0, 2.0, 0.0, 2.0]);
        assert_eq!(v, vec![0.0, 0.0, 0.0, 2.0, 0.0, 2.0]);
        assert!(!c.apply(0.5, &mut u, &mut v));

        let mut empty = bcs.clone();
        empty[1].region.as_mut().expect("box").y = [5.0, 6.0];
        let err = build_constraints(2, &x, &[0; 3], &names, &empty, 1e-12).expect_err("empty");
        assert_eq!(err.key, "boundary[1].region");
    }

    #[test]
    fn tables_hold_and_velocity() {
        let tab = vec![[0.0, 0.0], [1.0, 2.0], [3.0, 2.0]];
        assert_eq!(interp(&tab, 0.5), (1.0, 2.0));
        assert_eq!(interp(&tab, 5.0), (2.0, 0.0));
        // ∫ v: 1 (ramp) + 2·(t − 1).
        assert!((antiderivative(&tab, 2.0) - 3.0).abs() < 1e-15);
        assert!((antiderivative(&tab, 4.0) - 7.0).abs() < 1e-15);
        let r = Rule::VelocityTable(tab);
        let (u, v) = r.eval(2.0, 0.5, 1.0);
        assert!((u - (0.5 + 2.0)).abs() < 1e-15 && v == 2.0);
        assert_eq!(Rule::Hold.eval(7.0, 0.25, 0.0), (0.25, 0.0));
    }
}
