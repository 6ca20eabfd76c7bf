//! The LAMMPS peri/lps anchor problem (`shared/bench/lammps/in.lps_plate`) as a `[solid]`
//! table: one definition shared by the anchor tests and the `solid-bench` benchmark.
//! Simple cubic lattice of spacing a = 0.5 mm, n x (n+1) x nz sites, the notch row
//! deleted, δ = 3.015a, ω = 1/r, LAMMPS's partial volume, plain LPS (`correction =
//! "none"`, for parity), K = 12 GPa, μ = 9 GPa,
//! s0 = 5e-4, the uniaxial-stress pre-strain ε0 = 4e-4 about the lattice centre, grips
//! (3 rows at each end) held, velocity Verlet with Δt = 5e-8 s.

/// The `[solid]` table of the LAMMPS notched plate (`shared/bench/lammps/in.lps_plate`).
pub fn lammps_plate(n: usize, nz: usize) -> String {
    let a = 5.0e-4;
    let nf = n as f64;
    let h = a / 2.0;
    let (x0, x1) = (-h, (nf - 0.5) * a);
    let (y0, y1) = (-h, (nf + 0.5) * a);
    let (z0, z1) = (-h, (nz as f64 - 0.5) * a);
    let (k, g) = (12.0e9, 9.0e9);
    let nu = (3.0 * k - 2.0 * g) / (2.0 * (3.0 * k + g));
    let eps0 = 0.8 * 5.0e-4;
    let (xc, yc, zc) = (
        (nf - 1.0) * a / 2.0,
        nf * a / 2.0,
        (nz as f64 - 1.0) * a / 2.0,
    );
    let jm = (n / 2) as f64;
    let mnu = -nu * eps0;
    format!(
        r#"[lattice]
x = [{x0:e}, {x1:e}]
y = [{y0:e}, {y1:e}]
z = [{z0:e}, {z1:e}]
spacing = {a:e}
[[lattice.remove]]
x = [{x0:e}, {nx:e}]
y = [{ry0:e}, {ry1:e}]
z = [{z0:e}, {z1:e}]
[material]
density = 2200.0
bulk_modulus = {k:e}
shear_modulus = {g:e}
critical_stretch = 5.0e-4
[model]
horizon = {delta:e}
influence = "inverse_distance"
partial_volume = "lammps"
correction = "none"
[integrator]
kind = "verlet"
time_step = 5.0e-8
[initial]
displacement_gradient = [[{mnu:e}, 0.0, 0.0], [0.0, {eps0:e}, 0.0], [0.0, 0.0, {mnu:e}]]
center = [{xc:e}, {yc:e}, {zc:e}]
[[boundary]]
name = "bottom_grip"
region = {{ x = [{x0:e}, {x1:e}], y = [{y0:e}, {gb:e}], z = [{z0:e}, {z1:e}] }}
kind = "hold"
[[boundary]]
name = "top_grip"
region = {{ x = [{x0:e}, {x1:e}], y = [{gt:e}, {y1:e}], z = [{z0:e}, {z1:e}] }}
kind = "hold"
"#,
        nx = (nf / 4.0 - 0.5) * a,
        ry0 = (jm - 0.5) * a,
        ry1 = (jm + 0.5) * a,
        delta = 3.015 * a,
        gb = 2.5 * a,
        gt = (nf - 2.5) * a,
    )
}
