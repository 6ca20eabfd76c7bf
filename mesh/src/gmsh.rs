//! Gmsh MSH 4.1 import (ASCII and binary).
//!
//! Parsing is done by `mshio`; the `$PhysicalNames` section (which `mshio` skips) is parsed
//! here. It is ASCII even in binary files.
//!
//! How a file becomes a [`Mesh`]:
//! - The highest element dimension present (2 or 3) is the mesh dimension; its elements are
//!   the cells. Supported cells: 2 triangle (`Tri3`), 3 quadrangle (`Quad4`), 4 tetrahedron
//!   (`Tet4`), 5 hexahedron (`Hex8`; Gmsh's node order is ours). One kind per mesh: mixed
//!   kinds are an error.
//! - Regions: a cell's region is the first (lowest-tag) physical group of its entity, named
//!   from `$PhysicalNames`, else `"region_<tag>"`; cells on entities without a physical group
//!   go to region `"domain"` (last). Region ids follow ascending physical tags.
//! - Boundaries: elements of dimension `dim − 1` on entities with physical groups, one
//!   boundary per physical group (ascending tag), named from `$PhysicalNames`, else
//!   `"boundary_<tag>"`. Each facet is re-oriented outward by matching it to the cell facet
//!   it belongs to (for an interior facet: the orientation seen from the first such cell).
//!   Lower-dimensional elements (points, and lines in 3D) are ignored.
//! - Nodes: only nodes used by cells are kept, renumbered 0-based in file order; unused
//!   nodes (e.g. geometry points not in any cell) are dropped.
//! - 2D: z is dropped; every kept node must have z = 0.
//! - 2D cells that Gmsh wrote clockwise are re-oriented counter-clockwise; degenerate 2D
//!   cells and inverted or degenerate 3D cells are errors naming the Gmsh element tag.
//!
//! Limitation (from `mshio`): when the file's node tags are dense (max − min = count − 1,
//! the usual Gmsh output) `mshio` does not keep them, and the k-th node in file order is
//! taken to have tag `min + k` (Gmsh writes nodes in tag order).

use std::collections::{BTreeMap, BTreeSet, HashMap};

use mshio::error::MshParserErrorKind;
use mshio::ElementType;
use nalgebra::Vector2;

use crate::topology::facet_key;
use crate::{Boundary, CellKind, Mesh, MeshError};

fn format_err<T>(reason: impl Into<String>) -> Result<T, MeshError> {
    Err(MeshError::GmshFormat {
        reason: reason.into(),
    })
}

/// Checks the `$MeshFormat` header; returns whether the file is binary.
fn check_header(bytes: &[u8]) -> Result<bool, MeshError> {
    let text = String::from_utf8_lossy(&bytes[..bytes.len().min(256)]);
    let mut lines = text.trim_start().lines();
    if lines.next().map(str::trim_end) != Some("$MeshFormat") {
        return format_err("the file does not start with `$MeshFormat`");
    }
    let fmt = lines.next().unwrap_or("");
    let tokens: Vec<&str> = fmt.split_whitespace().collect();
    let version = tokens.first().copied().unwrap_or("");
    if version.parse::<f64>().ok() != Some(4.1) {
        return format_err(format!(
            "MSH version `{version}`; only version 4.1 is supported (export with `gmsh -format msh41`)"
        ));
    }
    Ok(tokens.get(1) == Some(&"1"))
}

/// Parses the `$PhysicalNames` section: `(dim, tag) → name`.
fn physical_names(bytes: &[u8]) -> Result<HashMap<(i32, i32), String>, MeshError> {
    let mut names = HashMap::new();
    let find = |pat: &[u8], from: usize| {
        bytes[from..]
            .windows(pat.len())
            .position(|w| w == pat)
            .map(|p| p + from)
    };
    // The section precedes $Entities/$Nodes; do not search binary data after them.
    let limit = find(b"$Entities", 0)
        .or_else(|| find(b"$Nodes", 0))
        .unwrap_or(bytes.len());
    let Some(start) = find(b"$PhysicalNames", 0).filter(|&s| s < limit) else {
        return Ok(names);
    };
    let Some(end) = find(b"$EndPhysicalNames", start) else {
        return format_err("`$PhysicalNames` without `$EndPhysicalNames`");
    };
    let text = String::from_utf8_lossy(&bytes[start + b"$PhysicalNames".len()..end]);
    let mut lines = text.lines().map(str::trim).filter(|l| !l.is_empty());
    let count: usize = match lines.next().map(str::parse) {
        Some(Ok(n)) => n,
        _ => return format_err("`$PhysicalNames`: missing count"),
    };
    for _ in 0..count {
        let Some(line) = lines.next() else {
            return format_err(format!("`$PhysicalNames`: fewer than {count} names"));
        };
        let bad = || MeshError::GmshFormat {
            reason: format!("`$PhysicalNames`: cannot parse line `{line}`"),
        };
        let mut it = line.splitn(3, char::is_whitespace);
        let dim: i32 = it.next().and_then(|s| s.parse().ok()).ok_or_else(bad)?;
        let tag: i32 = it.next().and_then(|s| s.parse().ok()).ok_or_else(bad)?;
        let rest = it.next().ok_or_else(bad)?.trim();
        let name = rest
            .strip_prefix('"')
            .and_then(|r| r.strip_suffix('"'))
            .ok_or_else(bad)?;
        names.insert((dim, tag), name.to_string());
    }
    Ok(names)
}

/// Converts an `mshio` error; an unknown element type is reported with its number and the
/// first element tag of its block, read from the bytes where `mshio` stopped.
fn convert_error(e: &mshio::MshParserError<&[u8]>, binary: bool) -> MeshError {
    let first = e.begin_msh_errors().next();
    if let Some((at, MshParserErrorKind::UnknownElement)) = first {
        // Block header from the type on: elementType(int) numElementsInBlock(size_t), then
        // elementTag(size_t) nodeTags...
        let parsed = if binary {
            let get = |r: std::ops::Range<usize>| at.get(r);
            get(0..4).zip(get(12..20)).map(|(t, g)| {
                (
                    i64::from(i32::from_le_bytes(t.try_into().expect("4 bytes"))),
                    u64::from_le_bytes(g.try_into().expect("8 bytes")),
                )
            })
        } else {
            let text = String::from_utf8_lossy(&at[..at.len().min(200)]);
            let t: Vec<&str> = text.split_ascii_whitespace().take(3).collect();
            match t.as_slice() {
                [ty, _, tag] => ty.parse().ok().zip(tag.parse().ok()),
                _ => None,
            }
        };
        if let Some((type_number, element)) = parsed {
            return MeshError::GmshElementType {
                type_number,
                type_name: "unknown to Gmsh 4.1".into(),
                element,
            };
        }
    }
    let mut reason =
        first.map_or_else(|| "unknown parse error".to_string(), |(_, k)| k.to_string());
    let contexts: Vec<String> = e
        .filter_msh_errors()
        .filter_map(|(_, k)| k.context().map(str::to_string))
        .collect();
    if !contexts.is_empty() {
        reason.push_str(&format!(
            " (in {})",
            contexts.into_iter().rev().collect::<Vec<_>>().join(" / ")
        ));
    }
    MeshError::GmshFormat { reason }
}

fn cell_kind(dim: i32, t: ElementType) -> Option<CellKind> {
    match (dim, t) {
        (2, ElementType::Tri3) => Some(CellKind::Tri3),
        (2, ElementType::Qua4) => Some(CellKind::Quad4),
        (3, ElementType::Tet4) => Some(CellKind::Tet4),
        (3, ElementType::Hex8) => Some(CellKind::Hex8),
        _ => None,
    }
}

fn facet_type_ok(dim: i32, t: ElementType) -> bool {
    matches!(
        (dim, t),
        (1, ElementType::Lin2) | (2, ElementType::Tri3) | (2, ElementType::Qua4)
    )
}

/// Parses MSH 4.1 bytes (ASCII or binary) into a mesh; see the module documentation.
pub fn parse(bytes: &[u8]) -> Result<Mesh, MeshError> {
    let binary = check_header(bytes)?;
    let names = physical_names(bytes)?;
    let msh = mshio::parse_msh_bytes(bytes).map_err(|e| convert_error(&e, binary))?;
    let Some(nodes) = msh.data.nodes else {
        return format_err("no `$Nodes` section");
    };
    let Some(elements) = msh.data.elements else {
        return format_err("no `$Elements` section");
    };

    // Physical tags per entity (dim, tag).
    let mut physical: HashMap<(i32, i32), Vec<i32>> = HashMap::new();
    if let Some(ent) = &msh.data.entities {
        for c in &ent.curves {
            physical.insert((1, c.tag), c.physical_tags.clone());
        }
        for s in &ent.surfaces {
            physical.insert((2, s.tag), s.physical_tags.clone());
        }
        for v in &ent.volumes {
            physical.insert((3, v.tag), v.physical_tags.clone());
        }
    }
    let physical_of = |dim: i32, tag: i32| -> Vec<i32> {
        let mut p: Vec<i32> = physical
            .get(&(dim, tag))
            .map(|v| v.iter().map(|t| t.abs()).collect())
            .unwrap_or_default();
        p.sort_unstable();
        p.dedup();
        p
    };

    // Node coordinates in file order and tag → file index.
    let mut coords: Vec<[f64; 3]> = Vec::new();
    let mut tag_index: HashMap<u64, usize> = HashMap::new();
    let sparse = nodes.node_blocks.iter().any(|b| b.node_tags.is_some());
    for b in &nodes.node_blocks {
        let offset = coords.len();
        if let Some(tags) = &b.node_tags {
            for (&t, &i) in tags {
                tag_index.insert(t, offset + i);
            }
        }
        coords.extend(b.nodes.iter().map(|n| [n.x, n.y, n.z]));
    }
    let min_tag = nodes.min_node_tag;
    let lookup = |t: u64| -> Option<usize> {
        if sparse {
            tag_index.get(&t).copied()
        } else {
            t.checked_sub(min_tag)
                .map(|i| i as usize)
                .filter(|&i| i < coords.len())
        }
    };

    // Mesh dimension and cell kind.
    let dim = elements
        .element_blocks
        .iter()
        .map(|b| b.entity_dim)
        .max()
        .unwrap_or(0);
    if dim < 2 {
        return format_err(format!(
            "no 2D or 3D elements (highest element dimension {dim})"
        ));
    }
    let mut kinds: BTreeMap<&'static str, (CellKind, usize)> = BTreeMap::new();
    for b in &elements.element_blocks {
        let first = b.elements.first().map_or(0, |e| e.element_tag);
        if b.entity_dim == dim {
            let Some(kind) = cell_kind(dim, b.element_type) else {
                return Err(MeshError::GmshElementType {
                    type_number: b.element_type as i64,
                    type_name: format!("{:?}", b.element_type),
                    element: first,
                });
            };
            kinds.entry(kind.name()).or_insert((kind, 0)).1 += b.elements.len();
        } else if b.entity_dim == dim - 1
            && !physical_of(b.entity_dim, b.entity_tag).is_empty()
            && !facet_type_ok(b.entity_dim, b.element_type)
        {
            return Err(MeshError::GmshElementType {
                type_number: b.element_type as i64,
                type_name: format!("{:?}", b.element_type),
                element: first,
            });
        }
    }
    if kinds.len() > 1 {
        return Err(MeshError::GmshMixedCells {
            kinds: kinds
                .iter()
                .map(|(n, (_, c))| format!("{c} {n}"))
                .collect::<Vec<_>>()
                .join(", "),
        });
    }
    let Some(&(kind, _)) = kinds.values().next() else {
        return format_err("no cells");
    };
    let npc = kind.nodes_per_cell();
    let d = dim as usize;

    // Region ids: ascending physical tags of cell entities, then "domain" if needed.
    let mut region_tags = BTreeSet::new();
    let mut needs_domain = false;
    for b in elements
        .element_blocks
        .iter()
        .filter(|b| b.entity_dim == dim)
    {
        match physical_of(dim, b.entity_tag).first() {
            Some(&t) => {
                region_tags.insert(t);
            }
            None => needs_domain = true,
        }
    }
    let region_tags: Vec<i32> = region_tags.into_iter().collect();
    let mut region_names: Vec<String> = region_tags
        .iter()
        .map(|&t| {
            names
                .get(&(dim, t))
                .cloned()
                .unwrap_or_else(|| format!("region_{t}"))
        })
        .collect();
    if needs_domain {
        region_names.push("domain".into());
    }

    // Cells: file node indices, tags, regions.
    let mut raw_cells: Vec<usize> = Vec::new();
    let mut cell_tags: Vec<u64> = Vec::new();
    let mut cell_regions: Vec<u32> = Vec::new();
    for b in elements
        .element_blocks
        .iter()
        .filter(|b| b.entity_dim == dim)
    {
        let region = match physical_of(dim, b.entity_tag).first() {
            Some(t) => region_tags.binary_search(t).expect("collected above") as u32,
            None => region_tags.len() as u32,
        };
        for e in &b.elements {
            if e.nodes.len() != npc {
                return Err(MeshError::GmshElement {
                    element: e.element_tag,
                    reason: format!("{} nodes, expected {npc}", e.nodes.len()),
                });
            }
            for &t in &e.nodes {
                raw_cells.push(lookup(t).ok_or_else(|| MeshError::GmshElement {
                    element: e.element_tag,
                    reason: format!("refers to node tag {t}, which is not in `$Nodes`"),
                })?);
            }
            cell_tags.push(e.element_tag);
            cell_regions.push(region);
        }
    }

    // Keep the nodes used by cells, in file order.
    let mut new_index = vec![u32::MAX; coords.len()];
    for &n in &raw_cells {
        new_index[n] = 0;
    }
    let mut points = Vec::new();
    let mut next = 0u32;
    for (i, slot) in new_index.iter_mut().enumerate() {
        if *slot == 0 {
            *slot = next;
            next += 1;
            let p = coords[i];
            if d == 2 && p[2] != 0.0 {
                return format_err(format!(
                    "2D mesh with a node at z = {} (file node {}): only 2D meshes in the z = 0 plane are supported",
                    p[2],
                    i + 1
                ));
            }
            points.extend_from_slice(&p[..d]);
        }
    }
    let mut cells: Vec<u32> = raw_cells.iter().map(|&n| new_index[n]).collect();

    // 2D: reverse clockwise cells; reject degenerate ones.
    if d == 2 {
        for (c, cell) in cells.chunks_exact_mut(npc).enumerate() {
            let p = |i: usize| {
                let n = cell[i % npc] as usize;
                Vector2::new(points[2 * n], points[2 * n + 1])
            };
            let (mut twice, mut h2) = (0.0f64, 0.0f64);
            for i in 0..npc {
                let (a, b) = (p(i), p(i + 1));
                twice += a.perp(&b);
                h2 = h2.max((b - a).norm_squared());
            }
            if !(twice.abs() > 2e-12 * h2) {
                return Err(MeshError::GmshElement {
                    element: cell_tags[c],
                    reason: format!("degenerate {} (area {:e})", kind.name(), 0.5 * twice),
                });
            }
            if twice < 0.0 {
                cell[1..].reverse();
            }
        }
    }

    let mut mesh = Mesh::new(d, kind, points, cells, Vec::new()).map_err(|e| match e {
        MeshError::InvalidCell { cell, .. } => MeshError::GmshElement {
            element: cell_tags[cell],
            reason: e.to_string(),
        },
        e => e,
    })?;

    // Boundaries.
    let npf = kind.nodes_per_facet();
    let mut groups: BTreeMap<i32, Vec<u32>> = BTreeMap::new();
    let facet_blocks: Vec<_> = elements
        .element_blocks
        .iter()
        .filter(|b| b.entity_dim == dim - 1 && !physical_of(b.entity_dim, b.entity_tag).is_empty())
        .collect();
    if !facet_blocks.is_empty() {
        let map = mesh.facet_map();
        for b in facet_blocks {
            let phys = physical_of(b.entity_dim, b.entity_tag);
            for e in &b.elements {
                let not_face = || MeshError::GmshElement {
                    element: e.element_tag,
                    reason: format!(
                        "boundary element of physical group {} is not a facet of any {} cell",
                        phys[0],
                        kind.name()
                    ),
                };
                if e.nodes.len() != npf {
                    return Err(not_face());
                }
                let mut f = [0u32; 4];
                for (k, &t) in e.nodes.iter().enumerate() {
                    let n =
                        lookup(t)
                            .map(|i| new_index[i])
                            .ok_or_else(|| MeshError::GmshElement {
                                element: e.element_tag,
                                reason: format!("refers to node tag {t}, which is not in `$Nodes`"),
                            })?;
                    if n == u32::MAX {
                        return Err(not_face());
                    }
                    f[k] = n;
                }
                let &(cell, lf) = map.get(&facet_key(&f[..npf])).ok_or_else(not_face)?;
                let oriented = mesh.cell_facet(cell as usize, lf as usize);
                for &t in &phys {
                    groups.entry(t).or_default().extend_from_slice(&oriented);
                }
            }
        }
    }
    let mut boundaries: Vec<Boundary> = Vec::new();
    for (t, facets) in groups {
        let name = names
            .get(&(dim - 1, t))
            .cloned()
            .unwrap_or_else(|| format!("boundary_{t}"));
        if boundaries.iter().any(|b| b.name == name) {
            return Err(MeshError::DuplicateBoundary { name });
        }
        boundaries.push(Boundary { name, facets });
    }
    mesh.boundaries = boundaries;
    mesh.with_regions(cell_regions, region_names)
}
