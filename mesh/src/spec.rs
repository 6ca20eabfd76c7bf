//! [`MeshSpec`]: the serde description of a mesh source, shared by the flow server's
//! `[flow.mesh]` and the solid server's `[solid.mesh]` tables.
//!
//! The enum is selected by `generator` and denies unknown fields, so a misspelt key is an
//! error naming it. [`MeshSpec::validate`] checks ranges without building the mesh and
//! reports the offending key relative to the mesh table (`nx`, `layers[1].cells`); callers
//! prefix their own path (`mesh.`).

use config_check::{finite, positive};

use crate::generate::{self, Layer};
use crate::{CellKind, Mesh, MeshError};
use serde::{Deserialize, Serialize};

/// Mesh source, selected by `generator`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "generator", rename_all = "snake_case", deny_unknown_fields)]
pub enum MeshSpec {
    /// Structured mesh of a rectangle; boundary tags `left`, `right`, `bottom`, `top`.
    Rectangle {
        /// Cell kind: `"tri3"` or `"quad4"`.
        cell: CellKind,
        /// x range `[x0, x1]`, m.
        x: [f64; 2],
        /// y range `[y0, y1]`, m.
        y: [f64; 2],
        /// Number of cells along x (≥ 1).
        nx: usize,
        /// Number of cells along y (≥ 1).
        ny: usize,
    },
    /// Rectangle of horizontal layers stacked upwards from `y0`; one region per layer.
    LayeredRectangle {
        /// Cell kind: `"tri3"` or `"quad4"`.
        cell: CellKind,
        /// x range, m.
        x: [f64; 2],
        /// Bottom, m.
        y0: f64,
        /// Cells along x.
        nx: usize,
        /// Layers bottom to top.
        layers: Vec<Layer>,
    },
    /// Box; tags `left`, `right` (x), `front`, `back` (y), `bottom`, `top` (z).
    Box {
        /// Cell kind: `"tet4"` or `"hex8"`.
        cell: CellKind,
        /// x range, m.
        x: [f64; 2],
        /// y range, m.
        y: [f64; 2],
        /// z range, m.
        z: [f64; 2],
        /// Cells along x.
        nx: usize,
        /// Cells along y.
        ny: usize,
        /// Cells along z.
        nz: usize,
    },
    /// Box of horizontal layers stacked upwards from `z0`; one region per layer.
    LayeredBox {
        /// Cell kind: `"tet4"` or `"hex8"`.
        cell: CellKind,
        /// x range, m.
        x: [f64; 2],
        /// y range, m.
        y: [f64; 2],
        /// Bottom, m.
        z0: f64,
        /// Cells along x.
        nx: usize,
        /// Cells along y.
        ny: usize,
        /// Layers bottom to top.
        layers: Vec<Layer>,
    },
    /// Quarter annulus in the first quadrant; tags `inner`, `outer`, `bottom` (y = 0),
    /// `left` (x = 0).
    QuarterAnnulus {
        /// Cell kind: `"tri3"` or `"quad4"`.
        cell: CellKind,
        /// Inner radius, m.
        r_inner: f64,
        /// Outer radius, m.
        r_outer: f64,
        /// Cells along the radius.
        n_radial: usize,
        /// Cells along the quarter circle.
        n_angular: usize,
        /// Spacing of the node circles: `"uniform"` (default), `"logarithmic"` (radii in
        /// geometric progression from `r_inner` to `r_outer`, so every cell has the same
        /// aspect ratio: fine at a borehole, coarse far away) or `"geometric"` (radial cell
        /// sizes in geometric progression with `radial_ratio`).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        radial_grading: Option<generate::RadialGrading>,
        /// `"geometric"` grading: size of the outermost radial cell over the innermost
        /// (> 0; 1 is uniform, > 1 grows outward).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        radial_ratio: Option<f64>,
    },
    /// Hex8 cylinder along z; tags `side`, `bottom`, `top`; regions `charge` (+ `gap`).
    Cylinder {
        /// Radius, m.
        radius: f64,
        /// Height, m.
        height: f64,
        /// Cells along the radius.
        n_radial: usize,
        /// Cells along the axis.
        n_axial: usize,
        /// Height of an ullage gap at the top, m.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        top_gap: Option<f64>,
    },
    /// Gmsh `.msh` file; physical groups give boundary tags and regions. The file is read
    /// by [`crate::io::load`], relative to the directory of the config file.
    Gmsh {
        /// Path of the `.msh` file.
        file: String,
    },
}

/// A validation failure: the key relative to the mesh table (e.g. `nx`) and the reason.
type Invalid = config_check::ConfigError;

// `positive` and `finite` are config-check's. `range` stays here: it reads as "upper bound 0
// must exceed lower bound 1", also for `r_outer` against `r_inner`, where config-check's
// `interval` would say "needs min < max, got [1, 0]" of a pair the user never wrote; and
// config-check has no helper for a count ≥ 1.

fn range(key: &str, r: &[f64; 2]) -> Result<(), Invalid> {
    finite(key, r[0])?;
    finite(key, r[1])?;
    if !(r[1] > r[0]) {
        return Err(Invalid::new(
            key,
            format!("upper bound {} must exceed lower bound {}", r[1], r[0]),
        ));
    }
    Ok(())
}

fn count(key: &str, n: usize) -> Result<(), Invalid> {
    if n == 0 {
        Err(Invalid::new(key, "must be at least 1"))
    } else {
        Ok(())
    }
}

fn layers(ls: &[Layer]) -> Result<(), Invalid> {
    if ls.is_empty() {
        return Err(Invalid::new("layers", "needs at least one layer"));
    }
    for (i, l) in ls.iter().enumerate() {
        positive(&format!("layers[{i}].thickness"), l.thickness)?;
        count(&format!("layers[{i}].cells"), l.cells)?;
        if l.name.is_empty() {
            return Err(Invalid::new(
                format!("layers[{i}].name"),
                "must not be empty",
            ));
        }
    }
    Ok(())
}

fn cell2(c: CellKind) -> Result<(), Invalid> {
    if c.dim() == 2 {
        Ok(())
    } else {
        Err(Invalid::new(
            "cell",
            format!("`{}` is not a 2D cell (use tri3 or quad4)", c.name()),
        ))
    }
}

fn cell3(c: CellKind) -> Result<(), Invalid> {
    if c.dim() == 3 {
        Ok(())
    } else {
        Err(Invalid::new(
            "cell",
            format!("`{}` is not a 3D cell (use tet4 or hex8)", c.name()),
        ))
    }
}

impl MeshSpec {
    /// Generates the mesh of a generator spec. A `gmsh` spec names a file, which this
    /// function does not read (it is an error here): use [`crate::io::load`].
    pub fn generate(&self) -> Result<Mesh, MeshError> {
        match self {
            MeshSpec::Rectangle { cell, x, y, nx, ny } => {
                generate::rectangle(*x, *y, *nx, *ny, *cell)
            }
            MeshSpec::LayeredRectangle {
                cell,
                x,
                y0,
                nx,
                layers,
            } => generate::layered_rectangle(*x, *y0, *nx, layers, *cell),
            MeshSpec::Box {
                cell,
                x,
                y,
                z,
                nx,
                ny,
                nz,
            } => generate::box_mesh(*x, *y, *z, *nx, *ny, *nz, *cell),
            MeshSpec::LayeredBox {
                cell,
                x,
                y,
                z0,
                nx,
                ny,
                layers,
            } => generate::layered_box(*x, *y, *z0, *nx, *ny, layers, *cell),
            MeshSpec::QuarterAnnulus {
                cell,
                r_inner,
                r_outer,
                n_radial,
                n_angular,
                radial_grading,
                radial_ratio,
            } => generate::quarter_annulus_graded(
                *r_inner,
                *r_outer,
                *n_radial,
                *n_angular,
                *cell,
                generate::RadialSpacing::from_keys(*radial_grading, *radial_ratio)
                    .map_err(|(name, reason)| MeshError::InvalidParameter { name, reason })?,
            ),
            MeshSpec::Cylinder {
                radius,
                height,
                n_radial,
                n_axial,
                top_gap,
            } => generate::cylinder(*radius, *height, *n_radial, *n_axial, *top_gap),
            MeshSpec::Gmsh { file } => Err(MeshError::File {
                path: file.clone(),
                source: Box::new(MeshError::Io {
                    message: "a Gmsh mesh is read by `mesh::io::load`, not generated".into(),
                }),
            }),
        }
    }

    /// The key, relative to the table holding the spec, that a failure to build the mesh
    /// is reported under: `mesh.file` for a Gmsh file, `mesh` for a generator.
    pub fn source_key(&self) -> &'static str {
        match self {
            MeshSpec::Gmsh { .. } => "mesh.file",
            _ => "mesh",
        }
    }

    /// Spatial dimension (`None` for a Gmsh file: known once read).
    pub fn dim(&self) -> Option<usize> {
        match self {
            MeshSpec::Rectangle { .. }
            | MeshSpec::LayeredRectangle { .. }
            | MeshSpec::QuarterAnnulus { .. } => Some(2),
            MeshSpec::Box { .. } | MeshSpec::LayeredBox { .. } | MeshSpec::Cylinder { .. } => {
                Some(3)
            }
            MeshSpec::Gmsh { .. } => None,
        }
    }

    /// Boundary tags the mesh source provides, when known without building the mesh
    /// (`None` for layered generators and Gmsh files: checked against the mesh instead).
    pub fn tags(&self) -> Option<&'static [&'static str]> {
        match self {
            MeshSpec::Rectangle { .. } => Some(&generate::RECTANGLE_TAGS),
            MeshSpec::Box { .. } => Some(&generate::BOX_TAGS),
            MeshSpec::QuarterAnnulus { .. } => Some(&generate::ANNULUS_TAGS),
            MeshSpec::Cylinder { .. } => Some(&generate::CYLINDER_TAGS),
            MeshSpec::LayeredRectangle { .. }
            | MeshSpec::LayeredBox { .. }
            | MeshSpec::Gmsh { .. } => None,
        }
    }

    /// Generator name as written in the config.
    pub fn generator(&self) -> &'static str {
        match self {
            MeshSpec::Rectangle { .. } => "rectangle",
            MeshSpec::LayeredRectangle { .. } => "layered_rectangle",
            MeshSpec::Box { .. } => "box",
            MeshSpec::LayeredBox { .. } => "layered_box",
            MeshSpec::QuarterAnnulus { .. } => "quarter_annulus",
            MeshSpec::Cylinder { .. } => "cylinder",
            MeshSpec::Gmsh { .. } => "gmsh",
        }
    }

    /// Checks ranges, counts and cell kinds without building the mesh. The error's
    /// key is relative to the mesh table (`x`, `layers[0].cells`).
    pub fn validate(&self) -> Result<(), Invalid> {
        match self {
            MeshSpec::Rectangle { cell, x, y, nx, ny } => {
                cell2(*cell)?;
                range("x", x)?;
                range("y", y)?;
                count("nx", *nx)?;
                count("ny", *ny)?;
                if (nx + 1)
                    .checked_mul(ny + 1)
                    .is_none_or(|n| n > u32::MAX as usize)
                {
                    return Err(Invalid::new("nx", "too many nodes for u32 indices"));
                }
            }
            MeshSpec::LayeredRectangle {
                cell,
                x,
                y0,
                nx,
                layers: ls,
            } => {
                cell2(*cell)?;
                range("x", x)?;
                finite("y0", *y0)?;
                count("nx", *nx)?;
                layers(ls)?;
            }
            MeshSpec::Box {
                cell,
                x,
                y,
                z,
                nx,
                ny,
                nz,
            } => {
                cell3(*cell)?;
                range("x", x)?;
                range("y", y)?;
                range("z", z)?;
                count("nx", *nx)?;
                count("ny", *ny)?;
                count("nz", *nz)?;
            }
            MeshSpec::LayeredBox {
                cell,
                x,
                y,
                z0,
                nx,
                ny,
                layers: ls,
            } => {
                cell3(*cell)?;
                range("x", x)?;
                range("y", y)?;
                finite("z0", *z0)?;
                count("nx", *nx)?;
                count("ny", *ny)?;
                layers(ls)?;
            }
            MeshSpec::QuarterAnnulus {
                cell,
                r_inner,
                r_outer,
                n_radial,
                n_angular,
                radial_grading,
                radial_ratio,
            } => {
                cell2(*cell)?;
                positive("r_inner", *r_inner)?;
                range("r_outer", &[*r_inner, *r_outer])?;
                count("n_radial", *n_radial)?;
                count("n_angular", *n_angular)?;
                generate::RadialSpacing::from_keys(*radial_grading, *radial_ratio)
                    .map_err(|(key, reason)| Invalid::new(key, reason))?;
            }
            MeshSpec::Cylinder {
                radius,
                height,
                n_radial,
                n_axial,
                top_gap,
            } => {
                positive("radius", *radius)?;
                positive("height", *height)?;
                count("n_radial", *n_radial)?;
                count("n_axial", *n_axial)?;
                if let Some(g) = top_gap {
                    positive("top_gap", *g)?;
                    if !(*g < *height) {
                        return Err(Invalid::new(
                            "top_gap",
                            format!("must be less than the height {height}, got {g}"),
                        ));
                    }
                }
            }
            MeshSpec::Gmsh { file } => {
                if file.is_empty() {
                    return Err(Invalid::new("file", "must not be empty"));
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const RECTANGLE: &str = r#"
generator = "rectangle"
cell = "quad4"
x = [0.0, 0.1]
y = [0.0, 0.05]
nx = 40
ny = 20
"#;

    fn parse(text: &str) -> Result<MeshSpec, toml::de::Error> {
        toml::from_str(text)
    }

    #[test]
    fn every_generator_parses_round_trips_and_builds() {
        let cases = [
            (RECTANGLE.to_string(), "rectangle", Some(2)),
            (
                "generator = \"layered_rectangle\"\ncell = \"tri3\"\nx = [0.0, 1.0]\ny0 = -1.0\nnx = 4\n\
                 [[layers]]\nname = \"a\"\nthickness = 0.5\ncells = 2\n\
                 [[layers]]\nname = \"b\"\nthickness = 0.5\ncells = 1\n"
                    .into(),
                "layered_rectangle",
                Some(2),
            ),
            (
                "generator = \"box\"\ncell = \"tet4\"\nx = [0.0, 1.0]\ny = [0.0, 1.0]\nz = [0.0, 1.0]\nnx = 2\nny = 2\nnz = 2\n".into(),
                "box",
                Some(3),
            ),
            (
                "generator = \"layered_box\"\ncell = \"hex8\"\nx = [0.0, 1.0]\ny = [0.0, 1.0]\nz0 = 0.0\nnx = 2\nny = 2\n\
                 [[layers]]\nname = \"a\"\nthickness = 1.0\ncells = 2\n"
                    .into(),
                "layered_box",
                Some(3),
            ),
            (
                "generator = \"quarter_annulus\"\ncell = \"quad4\"\nr_inner = 0.1\nr_outer = 1.0\nn_radial = 4\nn_angular = 4\n".into(),
                "quarter_annulus",
                Some(2),
            ),
            (
                "generator = \"cylinder\"\nradius = 0.5\nheight = 1.0\nn_radial = 2\nn_axial = 4\ntop_gap = 0.25\n".into(),
                "cylinder",
                Some(3),
            ),
        ];
        for (text, generator, dim) in cases {
            let spec = parse(&text).unwrap_or_else(|e| panic!("{generator}: {e}"));
            assert_eq!(spec.generator(), generator);
            assert_eq!(spec.dim(), dim);
            spec.validate().unwrap();
            let back = parse(&toml::to_string(&spec).unwrap()).unwrap();
            assert_eq!(back, spec);
            let mesh = spec
                .generate()
                .unwrap_or_else(|e| panic!("{generator}: {e}"));
            assert_eq!(Some(mesh.dim), dim);
            if let Some(tags) = spec.tags() {
                assert_eq!(mesh.boundary_names(), tags.to_vec(), "{generator}");
            }
        }
        let cyl = parse(
            "generator = \"cylinder\"\nradius = 0.5\nheight = 1.0\nn_radial = 2\nn_axial = 4\n",
        )
        .unwrap();
        assert!(!toml::to_string(&cyl).unwrap().contains("top_gap"));
        let g = parse("generator = \"gmsh\"\nfile = \"a.msh\"\n").unwrap();
        assert_eq!((g.generator(), g.dim(), g.tags()), ("gmsh", None, None));
    }

    #[test]
    fn unknown_keys_and_generators_are_rejected_naming_them() {
        for (bad, key) in [
            (RECTANGLE.replace("nx = 40", "nx = 40\nnz = 3"), "nz"),
            (
                "generator = \"layered_rectangle\"\ncell = \"tri3\"\nx = [0.0, 1.0]\ny0 = 0.0\nnx = 4\n\
                 [[layers]]\nname = \"a\"\nthickness = 0.5\ncells = 2\ncolour = 1\n"
                    .into(),
                "colour",
            ),
            (RECTANGLE.replace("\"rectangle\"", "\"hexagon\""), "hexagon"),
        ] {
            let err = parse(&bad).unwrap_err().to_string();
            assert!(err.contains(&format!("`{key}`")), "{key}: {err}");
        }
    }

    fn with(f: impl FnOnce(&mut MeshSpec)) -> (String, String) {
        let e = with_err(f);
        (e.key, e.reason)
    }

    fn with_err(f: impl FnOnce(&mut MeshSpec)) -> Invalid {
        let mut spec = parse(RECTANGLE).unwrap();
        f(&mut spec);
        spec.validate().unwrap_err()
    }

    #[test]
    fn validate_names_the_offending_key() {
        let (key, reason) = with(|s| {
            if let MeshSpec::Rectangle { x, .. } = s {
                *x = [1.0, 0.0];
            }
        });
        assert_eq!(key, "x");
        assert_eq!(reason, "upper bound 0 must exceed lower bound 1");
        assert_eq!(
            with(|s| {
                if let MeshSpec::Rectangle { ny, .. } = s {
                    *ny = 0;
                }
            })
            .0,
            "ny"
        );
        assert_eq!(
            with(|s| {
                if let MeshSpec::Rectangle { cell, .. } = s {
                    *cell = CellKind::Hex8;
                }
            }),
            (
                "cell".to_string(),
                "`hex8` is not a 2D cell (use tri3 or quad4)".to_string()
            )
        );
        assert_eq!(
            with(|s| {
                if let MeshSpec::Rectangle { nx, ny, .. } = s {
                    *nx = usize::MAX / 2;
                    *ny = usize::MAX / 2;
                }
            })
            .0,
            "nx"
        );
        let layered = |ls: Vec<Layer>| MeshSpec::LayeredBox {
            cell: CellKind::Hex8,
            x: [0.0, 1.0],
            y: [0.0, 1.0],
            z0: 0.0,
            nx: 1,
            ny: 1,
            layers: ls,
        };
        assert_eq!(layered(vec![]).validate().unwrap_err().key, "layers");
        assert_eq!(
            layered(vec![Layer::new("a", 1.0, 1), Layer::new("b", -1.0, 1)])
                .validate()
                .unwrap_err()
                .key,
            "layers[1].thickness"
        );
        assert_eq!(
            layered(vec![Layer::new("a", 1.0, 0)])
                .validate()
                .unwrap_err()
                .key,
            "layers[0].cells"
        );
        assert_eq!(
            layered(vec![Layer::new("", 1.0, 1)])
                .validate()
                .unwrap_err()
                .key,
            "layers[0].name"
        );
        let cyl = MeshSpec::Cylinder {
            radius: 1.0,
            height: 1.0,
            n_radial: 1,
            n_axial: 1,
            top_gap: Some(1.0),
        };
        assert_eq!(cyl.validate().unwrap_err().key, "top_gap");
        let annulus = MeshSpec::QuarterAnnulus {
            cell: CellKind::Quad4,
            r_inner: 1.0,
            r_outer: 0.5,
            n_radial: 1,
            n_angular: 1,
            radial_grading: None,
            radial_ratio: None,
        };
        assert_eq!(annulus.validate().unwrap_err().key, "r_outer");
        let graded = |g, q| MeshSpec::QuarterAnnulus {
            cell: CellKind::Quad4,
            r_inner: 0.5,
            r_outer: 1.0,
            n_radial: 4,
            n_angular: 4,
            radial_grading: g,
            radial_ratio: q,
        };
        use generate::RadialGrading::*;
        assert!(graded(Some(Logarithmic), None).validate().is_ok());
        assert!(graded(Some(Geometric), Some(3.0)).validate().is_ok());
        for (g, q) in [
            (Some(Geometric), None),
            (Some(Geometric), Some(0.0)),
            (Some(Geometric), Some(f64::NAN)),
            (Some(Uniform), Some(2.0)),
            (None, Some(2.0)),
        ] {
            assert_eq!(
                graded(g, q).validate().unwrap_err().key,
                "radial_ratio",
                "{g:?} {q:?}"
            );
        }
        assert_eq!(
            MeshSpec::Gmsh {
                file: String::new()
            }
            .validate(),
            Err(Invalid::new(
                "file".to_string(),
                "must not be empty".to_string()
            ))
        );
    }
}
