//! `fields.xdmf`: the XDMF 3 light data over `fields.h5` that ParaView opens.
//!
//! Shape (one `Domain`, a temporal collection per role that has a geometry and records):
//!
//! ```text
//! <Xdmf Version="3.0">
//!   <Domain>
//!     <Grid Name="flow" GridType="Collection" CollectionType="Temporal">
//!       <Grid Name="flow_00000012" GridType="Uniform">          one per record with flow fields
//!         <Time Value="..."/>
//!         <Topology TopologyType="Quadrilateral" NumberOfElements=".." NodesPerElement="4">
//!           <DataItem ..>./fields.h5:/flow/cells/quad4</DataItem>      (Mixed: /flow/mixed_topology)
//!         </Topology>
//!         <Geometry GeometryType="XYZ"><DataItem ..>./fields.h5:/flow/points</DataItem></Geometry>
//!         <Attribute Name="pressure" AttributeType="Scalar" Center="Node">
//!           <DataItem Dimensions="n" ..>./fields.h5:/records/00000012/flow/pressure</DataItem>
//!         </Attribute>                                    (vectors: AttributeType="Vector", "n 3")
//!       </Grid>
//!     </Grid>
//!     <Grid Name="solid" GridType="Collection" CollectionType="Temporal">
//!       <Grid Name="solid_00000012" GridType="Uniform">
//!         <Time Value="..."/>
//!         <Topology TopologyType="Polyvertex" NumberOfElements="n" NodesPerElement="1">
//!           <DataItem ..>./fields.h5:/solid/vertices</DataItem>
//!         </Topology>
//!         <Geometry GeometryType="XYZ"><DataItem ..>./fields.h5:/solid/points</DataItem></Geometry>
//!         <Attribute Name="displacement" AttributeType="Vector" Center="Node">..</Attribute>
//!       </Grid>
//!     </Grid>
//!   </Domain>
//! </Xdmf>
//! ```
//!
//! Every grid repeats the mesh `DataItem`s, pointing at the same datasets: the layout
//! that works in both of ParaView 5.11's XDMF readers (XDMFReader and Xdmf3ReaderS;
//! `Reference=` and `xi:include` each break one of them). The heavy-data paths are
//! relative to the XDMF file's directory and carry a directory part (`./fields.h5:/...`).
//! The file is written to a temporary file in the same directory and renamed over the
//! old one, so a reader never sees half a file.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use proto::{CellKind, Location, Role};

use crate::h5::{GeometryIndex, RecordIndex};
use crate::{window_name, RecorderError};

/// XDMF topology type of a single-kind block.
fn topology_type(kind: CellKind) -> &'static str {
    match kind {
        CellKind::Tri3 => "Triangle",
        CellKind::Quad4 => "Quadrilateral",
        CellKind::Tet4 => "Tetrahedron",
        CellKind::Hex8 => "Hexahedron",
    }
}

/// Escapes the five XML special characters.
fn esc(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&apos;"),
            c => o.push(c),
        }
    }
    o
}

fn data_item(out: &mut String, indent: &str, dims: &str, number: &str, h5: &str, object: &str) {
    let _ = writeln!(
        out,
        "{indent}<DataItem Dimensions=\"{dims}\" NumberType=\"{number}\" Precision=\"8\" Format=\"HDF\">./{}:{}</DataItem>",
        esc(h5),
        esc(object)
    );
}

/// The XDMF text for the records of `records`, over the HDF5 file named `h5_name` in the
/// same directory.
pub fn render_xdmf(
    h5_name: &str,
    flow: Option<&GeometryIndex>,
    solid: Option<&GeometryIndex>,
    records: &[RecordIndex],
) -> String {
    let mut out = String::new();
    out.push_str("<?xml version=\"1.0\" encoding=\"utf-8\"?>\n");
    out.push_str("<Xdmf Version=\"3.0\">\n  <Domain>\n");
    for (role, geometry) in [(Role::Flow, flow), (Role::Solid, solid)] {
        let Some(geometry) = geometry else { continue };
        let grids: Vec<&RecordIndex> = records
            .iter()
            .filter(|r| r.fields.iter().any(|f| f.role == role))
            .collect();
        if grids.is_empty() || geometry.cells() == 0 {
            continue;
        }
        let key = role.key();
        let _ = writeln!(
            out,
            "    <Grid Name=\"{key}\" GridType=\"Collection\" CollectionType=\"Temporal\">"
        );
        for r in grids {
            let _ = writeln!(
                out,
                "      <Grid Name=\"{key}_{}\" GridType=\"Uniform\">",
                window_name(r.window)
            );
            let _ = writeln!(out, "        <Time Value=\"{:?}\"/>", r.time);
            let nodes = write_topology(&mut out, h5_name, key, geometry);
            out.push_str("        <Geometry GeometryType=\"XYZ\">\n");
            data_item(
                &mut out,
                "          ",
                &format!("{nodes} 3"),
                "Float",
                h5_name,
                &format!("/{key}/points"),
            );
            out.push_str("        </Geometry>\n");
            for f in r.fields.iter().filter(|f| f.role == role) {
                // Particles are the nodes of the Polyvertex topology.
                let center = match f.location {
                    Location::Cells => "Cell",
                    Location::Nodes | Location::Particles => "Node",
                };
                let cols = f.stored_components();
                let (kind, dims) = match cols {
                    1 => ("Scalar", format!("{}", f.entities)),
                    3 => ("Vector", format!("{} 3", f.entities)),
                    6 => ("Tensor6", format!("{} 6", f.entities)),
                    9 => ("Tensor", format!("{} 9", f.entities)),
                    c => ("Matrix", format!("{} {c}", f.entities)),
                };
                let _ = writeln!(
                    out,
                    "        <Attribute Name=\"{}\" AttributeType=\"{kind}\" Center=\"{center}\">",
                    esc(&f.name)
                );
                data_item(&mut out, "          ", &dims, "Float", h5_name, &f.dataset);
                out.push_str("        </Attribute>\n");
            }
            out.push_str("      </Grid>\n");
        }
        out.push_str("    </Grid>\n");
    }
    out.push_str("  </Domain>\n</Xdmf>\n");
    out
}

/// Writes the `Topology` element; returns the number of geometry nodes.
fn write_topology(out: &mut String, h5: &str, key: &str, geometry: &GeometryIndex) -> usize {
    match geometry {
        GeometryIndex::Mesh {
            nodes,
            blocks,
            mixed_len,
            ..
        } => {
            match (blocks.as_slice(), mixed_len) {
                ([b], _) => {
                    let npc = b.kind.nodes_per_cell();
                    let _ = writeln!(
                        out,
                        "        <Topology TopologyType=\"{}\" NumberOfElements=\"{}\" NodesPerElement=\"{npc}\">",
                        topology_type(b.kind),
                        b.cells
                    );
                    data_item(
                        out,
                        "          ",
                        &format!("{} {npc}", b.cells),
                        "Int",
                        h5,
                        &b.dataset,
                    );
                }
                (_, Some(len)) => {
                    let _ = writeln!(
                        out,
                        "        <Topology TopologyType=\"Mixed\" NumberOfElements=\"{}\">",
                        geometry.cells()
                    );
                    data_item(
                        out,
                        "          ",
                        &len.to_string(),
                        "Int",
                        h5,
                        &format!("/{key}/mixed_topology"),
                    );
                }
                // No cells: not called (the collection is left out).
                _ => out.push_str("        <Topology TopologyType=\"NoTopology\">\n"),
            }
            out.push_str("        </Topology>\n");
            *nodes
        }
        GeometryIndex::Particles { particles, .. } => {
            let _ = writeln!(
                out,
                "        <Topology TopologyType=\"Polyvertex\" NumberOfElements=\"{particles}\" NodesPerElement=\"1\">"
            );
            data_item(
                out,
                "          ",
                &particles.to_string(),
                "Int",
                h5,
                &format!("/{key}/vertices"),
            );
            out.push_str("        </Topology>\n");
            *particles
        }
    }
}

fn io_err(file: &Path, action: &str) -> impl FnOnce(std::io::Error) -> RecorderError {
    let file = file.to_path_buf();
    let action = action.to_string();
    move |error| RecorderError::Io {
        file,
        action,
        error,
    }
}

fn dir_of(path: &Path) -> PathBuf {
    match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// Writes `xdmf_path` (via a temporary file in its directory and a rename) for the
/// records of the HDF5 file `h5_path`, which must be in the same directory.
pub fn write_xdmf(
    xdmf_path: &Path,
    h5_path: &Path,
    flow: Option<&GeometryIndex>,
    solid: Option<&GeometryIndex>,
    records: &[RecordIndex],
) -> Result<(), RecorderError> {
    let xdir = dir_of(xdmf_path);
    let hdir = dir_of(h5_path);
    let same = match (xdir.canonicalize(), hdir.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => xdir == hdir,
    };
    if !same {
        return Err(RecorderError::Invalid {
            file: xdmf_path.to_path_buf(),
            object: "-".into(),
            reason: format!(
                "the XDMF must be written beside its HDF5 file {} (its paths are relative)",
                h5_path.display()
            ),
        });
    }
    let Some(h5_name) = h5_path.file_name().and_then(|n| n.to_str()) else {
        return Err(RecorderError::Invalid {
            file: h5_path.to_path_buf(),
            object: "-".into(),
            reason: "the HDF5 file name is not valid UTF-8".into(),
        });
    };
    let text = render_xdmf(h5_name, flow, solid, records);
    let xname = xdmf_path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "fields.xdmf".into());
    let tmp = xdir.join(format!(".{xname}.tmp"));
    std::fs::write(&tmp, text).map_err(io_err(&tmp, "writing the temporary XDMF"))?;
    std::fs::rename(&tmp, xdmf_path).map_err(io_err(
        xdmf_path,
        &format!("renaming {} over it", tmp.display()),
    ))
}

#[cfg(test)]
mod tests {
    use proto::{Geometry, Role};

    use crate::testdata;
    use crate::{FieldsFile, FIELDS_H5, FIELDS_XDMF};

    /// A tiny XML element tree (enough to check the XDMF is well formed).
    #[derive(Debug)]
    struct Element {
        name: String,
        attrs: Vec<(String, String)>,
        children: Vec<Element>,
        text: String,
    }

    impl Element {
        fn attr(&self, name: &str) -> Option<&str> {
            self.attrs
                .iter()
                .find(|(k, _)| k == name)
                .map(|(_, v)| v.as_str())
        }
        fn all<'a>(&'a self, name: &str, out: &mut Vec<&'a Element>) {
            if self.name == name {
                out.push(self);
            }
            for c in &self.children {
                c.all(name, out);
            }
        }
        fn find_all(&self, name: &str) -> Vec<&Element> {
            let mut v = Vec::new();
            self.all(name, &mut v);
            v
        }
    }

    fn unescape(s: &str) -> String {
        s.replace("&lt;", "<")
            .replace("&gt;", ">")
            .replace("&quot;", "\"")
            .replace("&apos;", "'")
            .replace("&amp;", "&")
    }

    /// Parses `text` (one root element after an optional `<?xml ...?>` declaration);
    /// panics on anything malformed: unbalanced or misnested tags, bad attributes.
    fn parse(text: &str) -> Element {
        let mut s = text.trim_start();
        if s.starts_with("<?xml") {
            s = &s[s.find("?>").expect("unterminated declaration") + 2..];
        }
        let mut stack: Vec<Element> = vec![Element {
            name: String::new(),
            attrs: vec![],
            children: vec![],
            text: String::new(),
        }];
        while !s.is_empty() {
            let lt = s.find('<').unwrap_or(s.len());
            stack.last_mut().unwrap().text.push_str(&unescape(&s[..lt]));
            s = &s[lt..];
            if s.is_empty() {
                break;
            }
            let gt = s.find('>').expect("unterminated tag");
            let tag = &s[1..gt];
            s = &s[gt + 1..];
            if let Some(name) = tag.strip_prefix('/') {
                let e = stack.pop().unwrap();
                assert_eq!(e.name, name.trim(), "misnested tags");
                stack.last_mut().unwrap().children.push(e);
                continue;
            }
            let self_closing = tag.ends_with('/');
            let tag = tag.trim_end_matches('/');
            let (name, mut rest) = tag.split_once(char::is_whitespace).unwrap_or((tag, ""));
            assert!(!name.is_empty() && name.chars().all(|c| c.is_alphanumeric() || c == ':'));
            let mut attrs = Vec::new();
            loop {
                rest = rest.trim_start();
                if rest.is_empty() {
                    break;
                }
                let (k, r) = rest.split_once("=\"").expect("attribute without =\"");
                let end = r.find('"').expect("unterminated attribute");
                assert!(!r[..end].contains('<'));
                attrs.push((k.trim().to_string(), unescape(&r[..end])));
                rest = &r[end + 1..];
            }
            let e = Element {
                name: name.to_string(),
                attrs,
                children: vec![],
                text: String::new(),
            };
            if self_closing {
                stack.last_mut().unwrap().children.push(e);
            } else {
                stack.push(e);
            }
        }
        assert_eq!(stack.len(), 1, "unclosed elements");
        let mut doc = stack.pop().unwrap();
        assert_eq!(doc.children.len(), 1, "one root element");
        assert!(doc.text.trim().is_empty());
        doc.children.pop().unwrap()
    }

    /// Checks every DataItem: `./fields.h5:` path, the dataset exists, sizes agree.
    fn check_data_items(root: &Element, h5: &std::path::Path) -> usize {
        let file = hdf5::File::open(h5).unwrap();
        let items = root.find_all("DataItem");
        for d in &items {
            assert_eq!(d.attr("Format"), Some("HDF"));
            let object = d
                .text
                .strip_prefix("./fields.h5:")
                .unwrap_or_else(|| panic!("DataItem path {:?}", d.text));
            let ds = file
                .dataset(object)
                .unwrap_or_else(|e| panic!("{object}: {e}"));
            let dims: Vec<usize> = d
                .attr("Dimensions")
                .unwrap()
                .split_whitespace()
                .map(|x| x.parse().unwrap())
                .collect();
            assert_eq!(dims, ds.shape(), "{object}");
        }
        items.len()
    }

    #[test]
    fn xdmf_has_one_grid_per_record_and_relative_paths() {
        let _files = testdata::files_guard();
        let dir = tempfile::tempdir().unwrap();
        testdata::write_run(dir.path()).close().unwrap();
        let text = std::fs::read_to_string(dir.path().join(FIELDS_XDMF)).unwrap();
        let root = parse(&text);
        assert_eq!(root.name, "Xdmf");
        assert_eq!(root.attr("Version"), Some("3.0"));
        assert_eq!(root.children.len(), 1);
        let domain = &root.children[0];
        assert_eq!(domain.name, "Domain");
        let names: Vec<_> = domain.children.iter().map(|c| c.attr("Name")).collect();
        assert_eq!(names, vec![Some("flow"), Some("solid")]);
        for (c, want_topology) in domain.children.iter().zip(["Quadrilateral", "Polyvertex"]) {
            assert_eq!(c.attr("GridType"), Some("Collection"));
            assert_eq!(c.attr("CollectionType"), Some("Temporal"));
            assert_eq!(c.children.len(), 3, "one grid per record");
            for (g, w) in c.children.iter().zip([2u64, 4, 6]) {
                assert_eq!(g.attr("GridType"), Some("Uniform"));
                let time: f64 = g.find_all("Time")[0]
                    .attr("Value")
                    .unwrap()
                    .parse()
                    .unwrap();
                assert_eq!(time.to_bits(), (w as f64 * 0.1).to_bits());
                let topo = g.find_all("Topology");
                assert_eq!(topo[0].attr("TopologyType"), Some(want_topology));
                assert_eq!(g.find_all("Geometry")[0].attr("GeometryType"), Some("XYZ"));
            }
        }
        let solid = &domain.children[1].children[0];
        let topo = &solid.find_all("Topology")[0];
        assert_eq!(topo.attr("NodesPerElement"), Some("1"));
        let disp = solid
            .find_all("Attribute")
            .into_iter()
            .find(|a| a.attr("Name") == Some("displacement"))
            .unwrap();
        assert_eq!(disp.attr("AttributeType"), Some("Vector"));
        assert_eq!(disp.attr("Center"), Some("Node"));
        assert_eq!(disp.children[0].attr("Dimensions"), Some("5 3"));
        let flow = &domain.children[0].children[0];
        let centers: Vec<_> = flow
            .find_all("Attribute")
            .iter()
            .map(|a| {
                (
                    a.attr("Name").unwrap(),
                    a.attr("Center").unwrap(),
                    a.attr("AttributeType").unwrap(),
                )
            })
            .collect();
        assert_eq!(
            centers,
            vec![
                ("pressure", "Node", "Scalar"),
                ("damage_on_cells", "Cell", "Scalar"),
                ("darcy_velocity", "Cell", "Vector")
            ]
        );
        // 3 records × (flow: topology, geometry, 3 fields; solid: topology, geometry, 2 fields)
        assert_eq!(
            check_data_items(&root, &dir.path().join(FIELDS_H5)),
            3 * (5 + 4)
        );
        // Nothing left of the temporary file.
        let left: Vec<_> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name().into_string().unwrap())
            .collect();
        let mut left = left;
        left.sort();
        assert_eq!(left, vec![FIELDS_H5.to_string(), FIELDS_XDMF.to_string()]);
    }

    #[test]
    fn mixed_mesh_gets_a_mixed_topology() {
        let _files = testdata::files_guard();
        let dir = tempfile::tempdir().unwrap();
        let mut f = FieldsFile::create(dir.path().join(FIELDS_H5), &testdata::info()).unwrap();
        f.write_geometry(Role::Flow, &Geometry::Mesh(testdata::mixed_mesh()))
            .unwrap();
        let xdmf = dir.path().join(FIELDS_XDMF);
        f.write_xdmf(&xdmf).unwrap();
        // No record yet: no grid.
        let root = parse(&std::fs::read_to_string(&xdmf).unwrap());
        assert!(root.find_all("Grid").is_empty());
        let mut rec = testdata::flow_record(2);
        rec.fields.truncate(1);
        rec.fields[0].values.extend([1.0, 2.0]); // 8 nodes
        f.write_record(&testdata::run_record(2, &[1, 2], false), Some(&rec), None)
            .unwrap();
        f.write_xdmf(&xdmf).unwrap();
        f.close().unwrap();
        let root = parse(&std::fs::read_to_string(&xdmf).unwrap());
        let topo = root.find_all("Topology");
        assert_eq!(topo.len(), 1);
        assert_eq!(topo[0].attr("TopologyType"), Some("Mixed"));
        assert_eq!(topo[0].attr("NumberOfElements"), Some("4"));
        assert_eq!(topo[0].children[0].text, "./fields.h5:/flow/mixed_topology");
        assert_eq!(check_data_items(&root, &dir.path().join(FIELDS_H5)), 3);
    }

    #[test]
    fn names_are_escaped() {
        let mut idx = crate::h5::RecordIndex {
            window: 1,
            tick: 1,
            time: 0.5,
            fields: vec![],
        };
        idx.fields.push(crate::h5::FieldIndex {
            role: Role::Solid,
            name: "a<b>&\"c\"".into(),
            unit: "-".into(),
            location: proto::Location::Particles,
            components: 1,
            entities: 2,
            dataset: "/records/00000001/solid/a<b>&\"c\"".into(),
        });
        let g = crate::h5::GeometryIndex::Particles {
            dim: 2,
            particles: 2,
        };
        let text = super::render_xdmf("fields.h5", None, Some(&g), &[idx]);
        let root = parse(&text);
        let a = &root.find_all("Attribute")[0];
        assert_eq!(a.attr("Name"), Some("a<b>&\"c\""));
        assert_eq!(
            a.children[0].text,
            "./fields.h5:/records/00000001/solid/a<b>&\"c\""
        );
    }

    #[test]
    fn xdmf_elsewhere_than_the_h5_is_refused() {
        let _files = testdata::files_guard();
        let dir = tempfile::tempdir().unwrap();
        let other = tempfile::tempdir().unwrap();
        let f = FieldsFile::create(dir.path().join(FIELDS_H5), &testdata::info()).unwrap();
        let e = f
            .write_xdmf(other.path().join(FIELDS_XDMF))
            .unwrap_err()
            .to_string();
        assert!(e.contains("beside"), "{e}");
        assert_eq!(f.default_xdmf_path(), dir.path().join(FIELDS_XDMF));
    }
}
