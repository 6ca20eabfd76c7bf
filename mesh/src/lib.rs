//! Finite-element mesh data shared by the flow server and the orchestrator.
//!
//! What is here, by module:
//! - the mesh container [`Mesh`] (nodes, cells, cell regions, tagged [`Boundary`]s):
//!   construction and validation in `mesh.rs`, facet topology (boundary facets matched to
//!   cell facets) in `topology.rs`, volumes, centroids and facet measures in `geometry.rs`;
//!   the error type [`MeshError`] in `error.rs`;
//! - the reference elements: [`shape`] (shape functions, gradients, quadrature, Jacobians as
//!   fixed-size nalgebra matrices) and [`facet`] (boundary-facet quadrature and normals);
//! - mesh sources: the generators ([`generate`]), their serde description ([`MeshSpec`]),
//!   Gmsh MSH 4.1 import from bytes ([`gmsh`]), and [`io`], the only module that reads files;
//! - point location ([`PointLocator`]: which cell contains a point, and the shape-function
//!   weights there).
//! - [`wire`]: a mesh as the protocol's `MeshGeometry` and back (data conversion only;
//!   sending it is the servers' business).
//!
//! Why a separate crate: the flow server assembles with these shape functions, and the
//! orchestrator's field mapping (FE nodal field → particles) interpolates with the very same
//! shape functions and point location. One implementation keeps the two consistent.
//!
//! What must not be here: process I/O or IPC, and physics. This crate knows geometry only;
//! files are read in [`io`] only. Small fixed-size linear algebra (Jacobians, inverses,
//! determinants, cross products) goes through nalgebra's fixed-size types, never through
//! heap-allocated matrices: [`shape::physical_gradients`] runs per quadrature point.
//!
//! Conventions: coordinates are flat (`dim` values per node), cells are flat
//! (`nodes_per_cell` node indices per cell; counter-clockwise in 2D, positive Jacobian in 3D),
//! and boundary facets are flat (`nodes_per_facet` node indices per facet). In 2D a facet
//! `a → b` has the domain on its left, i.e. the outward normal is `(t_y, −t_x)` for
//! `t = b − a`. In 3D a facet's outward normal follows the right-hand rule
//! (`(x1 − x0) × (x2 − x0)` points out of the domain). [`CellKind::local_facets`] lists every
//! cell's facets in exactly this outward orientation.

// `!(a > b)` is the NaN-safe comparison idiom here: NaN fails the check.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

mod error;
pub mod facet;
pub mod generate;
mod geometry;
pub mod gmsh;
pub mod io;
mod locate;
mod mesh;
pub mod shape;
pub mod spec;
mod topology;
pub mod wire;

pub use error::MeshError;
pub use locate::PointLocator;
pub use mesh::{Boundary, Mesh};
pub use spec::MeshSpec;

/// Largest number of nodes per cell over all supported kinds (hexahedra).
pub const MAX_NODES_PER_CELL: usize = 8;
/// Largest spatial dimension.
pub const MAX_DIM: usize = 3;

pub use proto::cell::{CellKind, FacetKind};
