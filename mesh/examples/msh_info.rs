//! Prints a summary of a Gmsh MSH 4.1 file as imported: `cargo run -p mesh --example msh_info -- FILE`.
fn main() {
    for arg in std::env::args().skip(1) {
        match mesh::io::read_gmsh(std::path::Path::new(&arg)) {
            Ok(m) => {
                println!(
                    "{arg}: dim {} kind {} nodes {} cells {} volume {}",
                    m.dim,
                    m.kind.name(),
                    m.num_nodes(),
                    m.num_cells(),
                    m.total_volume()
                );
                for (i, r) in m.region_names().iter().enumerate() {
                    let n = m.cell_regions.iter().filter(|&&x| x as usize == i).count();
                    println!("  region {i} `{r}`: {n} cells");
                }
                for b in &m.boundaries {
                    println!(
                        "  boundary `{}`: {} facets, measure {}",
                        b.name,
                        b.num_facets(m.kind),
                        m.boundary_measure(&b.name).unwrap()
                    );
                }
            }
            Err(e) => println!("error: {e}"),
        }
    }
}
