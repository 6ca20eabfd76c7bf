//! Traction and pressure loads (`kind = "traction" | "pressure"` of `[[boundary]]`),
//! applied as a body-force density on the particles of the boundary's set.
//!
//! Peridynamics has no surface, so a surface load is spread over the set's particles.
//! Every scheme is built from the particles' families at construction (all bonds of the
//! initial family, broken ones included: a pre-notch is not a loaded surface; with
//! `interface = "none"` a block interface is a surface):
//!
//! - the **first moment** M_i = Σ_j (X_j − X_i) V_j of particle i's family: 0 in the bulk
//!   (to round-off, which [`MOMENT_REL_TOL`] removes), pointing away from the missing
//!   neighbours (inwards) near a free surface;
//! - **layer scheme** (`traction`, and `pressure` with `normal = "face"`): the set's
//!   outward normal N̂ = −Σ_i V_i M_i / |…| (on a lattice snapped to the nearest coordinate
//!   axis), its thickness d along N̂ — on a lattice the number of distinct lattice layers
//!   along that axis times the spacing, for mesh particles the spread of X_i·N̂ over the
//!   set plus the set's mean particle size (Σ V_i / n)^(1/dim) (exact for a layer of
//!   equal cubic / square cells, an estimate otherwise) — and on every particle
//!   b_i = t / d (pressure: t = −p N̂). The total force Σ V_i b_i = t · (Σ V_i / d) is
//!   t × the face area exactly for a lattice slab of whole layers;
//! - **first-moment scheme** (`pressure` with `normal = "particle"`, for curved surfaces
//!   such as a borehole): b_i = p M_i / C with C = (1/(2·dim)) Σ_j |ξ_j|² V_j of a complete
//!   family (on a lattice the exact lattice sum over the offsets within the horizon; for
//!   mesh particles the largest such sum over the model's particles, a bulk particle's,
//!   which is exact on a uniform grid of squares / cubes and otherwise an estimate; a body
//!   thinner than 2δ has no complete family and is then overloaded). For a flat lattice
//!   face normal to an axis, the particles of a column through the layer of depth δ
//!   receive exactly p × its face area along −N (Σ_k Σ_{p ≥ k+1} p = Σ_p p² and the cubic
//!   symmetry Σ ξ_x² V = Σ |ξ|² V / dim); a surface curved with radius R is overloaded by
//!   about 0.15 δ/R (continuum integral: +5.5 % at R = 2.65 δ, +4.0 % at 4 δ, +1.8 % at
//!   10 δ; measured +5.5 % on a lattice hole of R = 2.65 δ). Bulk particles get nothing,
//!   so the set may be generous (a box around a hole), but it must contain the whole layer
//!   within δ of the loaded surface and no particle within δ of another free surface
//!   (which would be loaded as well).
//!
//! - **surface-layer scheme** (`pressure` with `normal = "surface_layer"`, lattice only,
//!   for a curved surface one particle layer thick, such as the inner wall of a cylinder
//!   beside a gas-filled void): b_i = p M̂_i / a, M̂_i the unit first moment (inwards) and
//!   a the spacing, so a layer of n particles carries p · n a² ≈ p × its area.
//!
//! A load's magnitude is a constant, a time table (piecewise linear, constant beyond
//! its ends), or (`pore_pressure_of`, a pressure only) the volume-weighted mean pore
//! pressure of the particles in a box: the gas pressure of a void (an ullage) that the
//! particles beside it carry, which loads the void's walls. A constant or a table depends
//! on time only: the model evaluates it at the time of each force
//! pass and keeps that time in its state ([`crate::SolidState::load_time`]), so a restored
//! model continues with the same bits. Loads add up where sets overlap, and add to
//! `body_force`.

use crate::bond_list::BondList;
use crate::boundary::{interp, select};
use crate::config::{BoundaryConfig, BoundaryKind, ConfigError, LoadNormal};
use crate::neighbors::HORIZON_REL_TOL;

/// A first moment below this fraction of Σ_j |ξ_ij| V_j is round-off (a complete family).
pub const MOMENT_REL_TOL: f64 = 1.0e-10;

/// A load's magnitude over time (Pa, or 1 for a traction given by `vector`).
#[derive(Debug, Clone, PartialEq)]
pub enum Magnitude {
    /// The same at every time.
    Constant(f64),
    /// Piecewise linear through `[t, value]` rows, constant beyond the ends.
    Table(Vec<[f64; 2]>),
    /// The volume-weighted mean pore pressure of some particles (`pore_pressure_of`):
    /// `value` = Σ w_k p_k, refreshed by [`Loads::set_pore_pressure`].
    PoreMean {
        /// The particles, ascending.
        particles: Vec<u32>,
        /// V_k / Σ V, one per particle.
        weights: Vec<f64>,
        /// The mean of the last pore pressure set, Pa.
        value: f64,
    },
}

impl Magnitude {
    /// The value at time `t` (s).
    pub fn at(&self, t: f64) -> f64 {
        match self {
            Magnitude::Constant(v) => *v,
            Magnitude::Table(tab) => interp(tab, t).0,
            Magnitude::PoreMean { value, .. } => *value,
        }
    }
}

/// One traction or pressure boundary: b_i = magnitude(t) · `unit[i]`.
#[derive(Debug, Clone, PartialEq)]
pub struct LoadTerm {
    /// Index of the `[[boundary]]` entry.
    pub boundary: usize,
    /// Magnitude over time.
    pub magnitude: Magnitude,
    /// Loaded particles, ascending.
    pub particles: Vec<u32>,
    /// Force density per unit magnitude, `dim` per loaded particle, N/m^3 per Pa (per unit
    /// traction for a `vector`).
    pub unit: Vec<f64>,
    /// Outward normal used by the layer scheme (`None` for per-particle normals).
    pub normal: Option<Vec<f64>>,
    /// Layer thickness d of the layer scheme, m (`None` for per-particle normals).
    pub thickness: Option<f64>,
}

/// Every traction / pressure load of a model, and the body force values they sit on.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Loads {
    dim: usize,
    /// The loads, in config order.
    pub terms: Vec<LoadTerm>,
    /// Particles some term loads, ascending.
    touched: Vec<u32>,
    /// `body_force` at the touched particles, `dim` each.
    base: Vec<f64>,
    /// The magnitudes the body force holds now.
    current: Vec<f64>,
}

/// Σ_j (X_j − X_i) V_j over particle i's family, and Σ_j |X_j − X_i| V_j.
fn first_moment(dim: usize, x: &[f64], vol: &[f64], bonds: &BondList, i: usize) -> (Vec<f64>, f64) {
    let mut m = vec![0.0; dim];
    let mut scale = 0.0;
    bonds.for_each(i, |b| {
        let mut r2 = 0.0;
        for k in 0..dim {
            let xi = x[b.j * dim + k] - x[i * dim + k];
            m[k] += xi * vol[b.j];
            r2 += xi * xi;
        }
        scale += r2.sqrt() * vol[b.j];
    });
    if m.iter().map(|v| v * v).sum::<f64>().sqrt() <= MOMENT_REL_TOL * scale {
        m.iter_mut().for_each(|v| *v = 0.0);
    }
    (m, scale)
}

/// C = (1/(2·dim)) Σ_j |ξ_j|² V_j of a complete family: the lattice sum over the offsets
/// within the horizon (the families' own cut) for `spacing` Some, else the continuum
/// integral (π δ⁴/8 in 2D, 2π δ⁵/15 in 3D; [`Loads::build`] uses the particles' largest
/// family sum for mesh particles instead).
pub fn moment_constant(dim: usize, horizon: f64, spacing: Option<f64>) -> f64 {
    let Some(a) = spacing else {
        return if dim == 3 {
            2.0 * std::f64::consts::PI * horizon.powi(5) / 15.0
        } else {
            std::f64::consts::PI * horizon.powi(4) / 8.0
        };
    };
    let cut2 = (horizon * (1.0 + HORIZON_REL_TOL)).powi(2);
    let k = (horizon / a).floor() as i64 + 1;
    let zs = if dim == 3 { -k..=k } else { 0..=0 };
    let mut sum = 0.0;
    for z in zs {
        for y in -k..=k {
            for x in -k..=k {
                let r2 = ((x * x + y * y + z * z) as f64) * a * a;
                if r2 > 0.0 && r2 <= cut2 {
                    sum += r2;
                }
            }
        }
    }
    sum * a.powi(dim as i32) / (2.0 * dim as f64)
}

/// max_i Σ_j |X_j − X_i|² V_j over every particle's family (all bonds).
fn largest_second_moment(site: &LoadSite) -> f64 {
    let (dim, x, vol) = (site.dim, site.positions, site.volumes);
    (0..vol.len())
        .map(|i| {
            let mut s = 0.0;
            site.bonds.for_each(i, |b| {
                let r2: f64 = (0..dim)
                    .map(|k| (x[b.j * dim + k] - x[i * dim + k]).powi(2))
                    .sum();
                s += r2 * vol[b.j];
            });
            s
        })
        .fold(0.0, f64::max)
}

/// What [`Loads::build`] reads of the model under construction.
pub struct LoadSite<'a> {
    /// Dimension.
    pub dim: usize,
    /// Reference positions, `dim` per particle, m.
    pub positions: &'a [f64],
    /// Volumes, m^dim.
    pub volumes: &'a [f64],
    /// Families.
    pub bonds: &'a BondList,
    /// Block id per particle, and the block names by id.
    pub block_ids: &'a [u32],
    /// Block names by id.
    pub block_names: &'a [String],
    /// Lattice spacing (`None` for mesh particles), m.
    pub spacing: Option<f64>,
    /// Horizon, m.
    pub horizon: f64,
    /// Widening of the selection boxes, m.
    pub tol: f64,
}

impl Loads {
    /// The traction / pressure loads of `boundaries` on `site`, their values at t = 0
    /// added to `body` (created, zero, if it is `None` and some load exists). Refused,
    /// naming `boundary[i].<key>`: an empty set, a set whose normal is undefined (no free
    /// surface in it), a vector or component the model's dimension lacks.
    pub fn build(
        site: &LoadSite,
        boundaries: &[BoundaryConfig],
        body: &mut Option<Vec<f64>>,
    ) -> Result<Loads, ConfigError> {
        let dim = site.dim;
        let mut terms = Vec::new();
        for (bi, b) in boundaries.iter().enumerate() {
            if !matches!(b.kind, BoundaryKind::Traction | BoundaryKind::Pressure) {
                continue;
            }
            let sel = select(
                dim,
                site.positions,
                site.block_ids,
                site.block_names,
                bi,
                b,
                site.tol,
            )?;
            terms.push(term(site, bi, b, &sel)?);
        }
        let mut touched: Vec<u32> = terms.iter().flat_map(|t| t.particles.clone()).collect();
        touched.sort_unstable();
        touched.dedup();
        let mut loads = Loads {
            dim,
            terms,
            touched,
            base: Vec::new(),
            current: Vec::new(),
        };
        if loads.terms.is_empty() {
            return Ok(loads);
        }
        let bf = body.get_or_insert_with(|| vec![0.0; site.volumes.len() * dim]);
        loads.base = loads
            .touched
            .iter()
            .flat_map(|&i| bf[i as usize * dim..(i as usize + 1) * dim].to_vec())
            .collect();
        loads.write(0.0, bf);
        Ok(loads)
    }

    /// Evaluates the loads at time `t` (s) into `body`; true if the body force changed
    /// (some magnitude differs bitwise from the one it holds).
    pub fn set_time(&mut self, t: f64, body: &mut Option<Vec<f64>>) -> bool {
        if self.terms.is_empty() {
            return false;
        }
        let same = self
            .terms
            .iter()
            .zip(&self.current)
            .all(|(term, c)| term.magnitude.at(t).to_bits() == c.to_bits());
        if same {
            return false;
        }
        let bf = body.as_mut().expect("a body force exists with loads");
        self.write(t, bf);
        true
    }

    fn write(&mut self, t: f64, bf: &mut [f64]) {
        let d = self.dim;
        for (k, &i) in self.touched.iter().enumerate() {
            let i = i as usize;
            bf[i * d..(i + 1) * d].copy_from_slice(&self.base[k * d..(k + 1) * d]);
        }
        self.current = self.terms.iter().map(|term| term.magnitude.at(t)).collect();
        for (term, &s) in self.terms.iter().zip(&self.current) {
            for (p, &i) in term.particles.iter().enumerate() {
                for c in 0..d {
                    bf[i as usize * d + c] += s * term.unit[p * d + c];
                }
            }
        }
    }

    /// Refreshes the `pore_pressure_of` magnitudes from the pore pressure `p` (Pa, one
    /// per particle); the next [`Loads::set_time`] writes them into the body force.
    pub fn set_pore_pressure(&mut self, p: &[f64]) {
        for term in &mut self.terms {
            if let Magnitude::PoreMean {
                particles,
                weights,
                value,
            } = &mut term.magnitude
            {
                *value = particles
                    .iter()
                    .zip(weights.iter())
                    .map(|(&i, w)| w * p[i as usize])
                    .sum();
            }
        }
    }

    /// Total force Σ_i V_i b_i of term `k` at time `t`, N (N/m in 2D), `dim` values.
    pub fn term_force(&self, k: usize, t: f64, volumes: &[f64]) -> Vec<f64> {
        let term = &self.terms[k];
        let s = term.magnitude.at(t);
        let d = self.dim;
        let mut f = vec![0.0; d];
        for (&i, unit) in term.particles.iter().zip(term.unit.chunks_exact(d)) {
            for (fc, uc) in f.iter_mut().zip(unit) {
                *fc += volumes[i as usize] * s * uc;
            }
        }
        f
    }
}

/// The load of boundary `bi` on its set `sel`.
fn term(
    site: &LoadSite,
    bi: usize,
    b: &BoundaryConfig,
    sel: &[usize],
) -> Result<LoadTerm, ConfigError> {
    let dim = site.dim;
    let key = |k: &str| format!("boundary[{bi}].{k}");
    let (x, vol) = (site.positions, site.volumes);
    let magnitude = match (&b.table, b.value, &b.vector, &b.pore_pressure_of) {
        (_, _, _, Some(region)) => {
            let particles: Vec<u32> = (0..vol.len())
                .filter(|&i| region.contains(&x[i * dim..(i + 1) * dim], site.tol))
                .map(|i| i as u32)
                .collect();
            let total: f64 = particles.iter().map(|&i| vol[i as usize]).sum();
            if particles.is_empty() {
                return Err(ConfigError::new(
                    key("pore_pressure_of"),
                    "selects no particle (its mean pore pressure would be undefined)",
                ));
            }
            Magnitude::PoreMean {
                weights: particles.iter().map(|&i| vol[i as usize] / total).collect(),
                particles,
                value: 0.0,
            }
        }
        (Some(t), _, _, None) => Magnitude::Table(t.clone()),
        (None, Some(v), _, None) => Magnitude::Constant(v),
        (None, None, Some(_), None) => Magnitude::Constant(1.0),
        _ => return Err(ConfigError::new(key("value"), "missing (validated before)")),
    };
    let moments: Vec<(Vec<f64>, f64)> = sel
        .iter()
        .map(|&i| first_moment(dim, x, vol, site.bonds, i))
        .collect();
    if b.kind == BoundaryKind::Pressure && b.normal == Some(LoadNormal::SurfaceLayer) {
        let Some(a) = site.spacing else {
            return Err(ConfigError::new(
                key("normal"),
                "`surface_layer` needs a lattice (its layer is one lattice spacing thick)",
            ));
        };
        let divisor = |m: &[f64], s: f64| {
            let norm = m.iter().map(|v| v * v).sum::<f64>().sqrt();
            (norm > MOMENT_REL_TOL * s).then_some(norm * a)
        };
        return per_particle_term(bi, magnitude, sel, &moments, divisor, Some(a))
            .ok_or_else(|| no_surface(&key, b, sel));
    }
    if b.kind == BoundaryKind::Pressure && b.normal.unwrap_or_default() == LoadNormal::Particle {
        let c = match site.spacing {
            Some(_) => moment_constant(dim, site.horizon, site.spacing),
            None => largest_second_moment(site) / (2.0 * dim as f64),
        };
        let divisor = |m: &[f64], _: f64| m.iter().any(|v| *v != 0.0).then_some(c);
        return per_particle_term(bi, magnitude, sel, &moments, divisor, None)
            .ok_or_else(|| no_surface(&key, b, sel));
    }
    // Layer scheme: the set's outward normal and thickness.
    let mut n = vec![0.0; dim];
    let mut scale = 0.0;
    for (&i, (m, s)) in sel.iter().zip(&moments) {
        for k in 0..dim {
            n[k] -= vol[i] * m[k];
        }
        scale += vol[i] * s;
    }
    let norm = n.iter().map(|v| v * v).sum::<f64>().sqrt();
    if norm <= MOMENT_REL_TOL * scale {
        return Err(no_surface(&key, b, sel));
    }
    n.iter_mut().for_each(|v| *v /= norm);
    let thickness = match site.spacing {
        Some(a) => {
            let axis = (0..dim)
                .max_by(|&p, &q| n[p].abs().total_cmp(&n[q].abs()))
                .expect("dim > 0");
            let sign = n[axis].signum();
            n.iter_mut().for_each(|v| *v = 0.0);
            n[axis] = sign;
            let lo = sel
                .iter()
                .map(|&i| x[i * dim + axis])
                .fold(f64::INFINITY, f64::min);
            let mut layers: Vec<i64> = sel
                .iter()
                .map(|&i| ((x[i * dim + axis] - lo) / a).round() as i64)
                .collect();
            layers.sort_unstable();
            layers.dedup();
            layers.len() as f64 * a
        }
        None => {
            let proj = |i: usize| (0..dim).map(|k| x[i * dim + k] * n[k]).sum::<f64>();
            let (lo, hi) = sel
                .iter()
                .map(|&i| proj(i))
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), p| {
                    (l.min(p), h.max(p))
                });
            let total: f64 = sel.iter().map(|&i| vol[i]).sum();
            hi - lo + (total / sel.len() as f64).powf(1.0 / dim as f64)
        }
    };
    let per_unit: Vec<f64> = match b.kind {
        BoundaryKind::Pressure => n.iter().map(|v| -v / thickness).collect(),
        _ => match (&b.vector, b.component) {
            (Some(v), _) => {
                if v.len() != dim {
                    return Err(ConfigError::new(
                        key("vector"),
                        format!("needs {dim} values for this {dim}D model, got {}", v.len()),
                    ));
                }
                v.iter().map(|t| t / thickness).collect()
            }
            (None, Some(c)) => {
                if c.index() >= dim {
                    return Err(ConfigError::new(key("component"), "`z` is 3D only"));
                }
                (0..dim)
                    .map(|k| if k == c.index() { 1.0 / thickness } else { 0.0 })
                    .collect()
            }
            (None, None) => return Err(ConfigError::new(key("component"), "required")),
        },
    };
    Ok(LoadTerm {
        boundary: bi,
        magnitude,
        particles: sel.iter().map(|&i| i as u32).collect(),
        unit: sel.iter().flat_map(|_| per_unit.iter().copied()).collect(),
        normal: Some(n),
        thickness: Some(thickness),
    })
}

/// A load term with a direction per particle: each particle of `sel` for which `divisor`
/// (of its first moment `m` and that moment's scale `s`) gives a value d carries `m / d`;
/// `None` when no particle does.
fn per_particle_term(
    boundary: usize,
    magnitude: Magnitude,
    sel: &[usize],
    moments: &[(Vec<f64>, f64)],
    divisor: impl Fn(&[f64], f64) -> Option<f64>,
    thickness: Option<f64>,
) -> Option<LoadTerm> {
    let (mut particles, mut unit) = (Vec::new(), Vec::new());
    for (&i, (m, s)) in sel.iter().zip(moments) {
        if let Some(d) = divisor(m, *s) {
            particles.push(i as u32);
            unit.extend(m.iter().map(|v| v / d));
        }
    }
    (!particles.is_empty()).then_some(LoadTerm {
        boundary,
        magnitude,
        particles,
        unit,
        normal: None,
        thickness,
    })
}

fn no_surface(key: &dyn Fn(&str) -> String, b: &BoundaryConfig, sel: &[usize]) -> ConfigError {
    let k = if b.region.is_some() {
        "region"
    } else {
        "block"
    };
    ConfigError::new(
        key(k),
        format!(
            "the {} particles of boundary `{}` have no free surface to load (their families \
             are complete or their missing neighbours balance), so its normal is undefined",
            sel.len(),
            b.name
        ),
    )
}

impl crate::SolidModel {
    /// External force density of the last force pass's load time (body force + traction
    /// + pressure), `dim` per particle, N/m^3; `None` when none is configured.
    pub fn external_force_density(&self) -> Option<&[f64]> {
        self.params.body.as_deref()
    }

    /// The traction / pressure loads.
    pub fn loads(&self) -> &Loads {
        &self.params.loads
    }
}
