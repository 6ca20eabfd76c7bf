//! Tests of the Newton solver over force callbacks (not a peridynamic model).

use super::*;

#[test]
fn a_linear_spring_chain_is_solved_in_one_update() {
    // The solver over a force callback (not a peridynamic model): six particles on
    // the x axis bonded to their neighbours, springs along x, particle 0 and every y
    // component fixed, a unit load on the last: u_k = k / stiffness.
    let n = 6;
    let positions: Vec<f64> = (0..n).flat_map(|k| [k as f64, 0.0]).collect();
    let bonds = crate::bond_list::build_bond_list(2, &positions, 1.0, &|_, _| true);
    let mut solver = NewtonSolver::new(&bonds, 2);
    assert_eq!(
        solver.colours(),
        5,
        "a chain's two-bond rows: particles four apart may share a colour"
    );
    let k = 10.0;
    let force = |u: &[f64], f: &mut [f64]| {
        f.iter_mut().for_each(|x| *x = 0.0);
        for i in 0..n - 1 {
            let t = k * (u[2 * (i + 1)] - u[2 * i]);
            f[2 * i] += t;
            f[2 * (i + 1)] -= t;
        }
        f[2 * (n - 1)] += 1.0;
    };
    let fixed: Vec<bool> = (0..2 * n).map(|d| d == 0 || d % 2 == 1).collect();
    let has_bond = vec![true; n];
    // (The factor's diagonal shift of 1e-8 leaves a residual of about that size.)
    let settings = NewtonSettings {
        max_iterations: 5,
        tolerance: 1e-6,
        force_scale: None,
    };
    let mut solve = |u: &mut [f64]| {
        solver
            .solve(u, &fixed, &has_bond, bonds.intact_masks(), &settings, force)
            .unwrap()
    };
    let mut u = vec![0.0; 2 * n];
    let report = solve(&mut u);
    assert!(report.converged && report.factorised, "{report:?}");
    assert_eq!(
        report.iterations, 1,
        "a linear problem: one Newton update: {report:?}"
    );
    for i in 0..n {
        assert!(
            (u[2 * i] - i as f64 / k).abs() < 1e-6,
            "u[{i}] = {}",
            u[2 * i]
        );
    }
    // The same bonds again: the factor is reused.
    let mut u2 = vec![0.0; 2 * n];
    let report = solve(&mut u2);
    assert!(!report.factorised && report.converged);
    assert_eq!(u, u2);
}

#[test]
fn a_linear_two_bond_problem_is_solved_in_one_update() {
    // A 12 x 12 lattice with bonds to the 8 nearest particles, springs along the bonds
    // plus an energy of each particle's linear dilatation θ_i = Σ_j (u_j − u_i)·n_ij
    // (so the forces couple particles two bonds apart, as LPS's do), the left column
    // held, a load on the right column. The coloured differences' Jacobian solves it
    // in one update, to the dense solution within the residual's 1e-6 times the
    // condition. (A star colouring, which uses the Jacobian's symmetry, needed 27
    // colours here against the distance-2 colouring's 25: on the square of a
    // lattice's bond graph it gains nothing.)
    let side = 12;
    let n = side * side;
    let positions: Vec<f64> = (0..n)
        .flat_map(|p| [(p % side) as f64, (p / side) as f64])
        .collect();
    let bonds = crate::bond_list::build_bond_list(2, &positions, 1.5, &|_, _| true);
    let mut solver = NewtonSolver::new(&bonds, 2);
    let force = band::tests::two_bond_force(&positions, &bonds, side);
    let fixed: Vec<bool> = (0..2 * n).map(|d| (d / 2) % side == 0).collect();
    let has_bond = vec![true; n];
    let settings = NewtonSettings {
        max_iterations: 5,
        tolerance: 1e-6,
        force_scale: None,
    };
    let mut u = vec![0.0; 2 * n];
    let report = solver
        .solve(
            &mut u,
            &fixed,
            &has_bond,
            bonds.intact_masks(),
            &settings,
            &force,
        )
        .unwrap();
    assert!(report.converged, "{report:?}");
    assert_eq!(report.iterations, 1, "a linear problem: {report:?}");
    // The dense solution: the stiffness column by column from the (linear) force.
    let free: Vec<usize> = (0..2 * n).filter(|&d| !fixed[d]).collect();
    let m = free.len();
    let zero = vec![0.0; 2 * n];
    let mut f0 = vec![0.0; 2 * n];
    force(&zero, &mut f0);
    let mut k = nalgebra::DMatrix::<f64>::zeros(m, m);
    for (c, &dc) in free.iter().enumerate() {
        let mut e = zero.clone();
        e[dc] = 1.0;
        let mut fe = vec![0.0; 2 * n];
        force(&e, &mut fe);
        for (r, &dr) in free.iter().enumerate() {
            k[(r, c)] = f0[dr] - fe[dr];
        }
    }
    let rhs = nalgebra::DVector::from_iterator(m, free.iter().map(|&d| f0[d]));
    let dense = k.lu().solve(&rhs).expect("regular");
    let scale = dense.amax();
    for (r, &d) in free.iter().enumerate() {
        assert!(
            (u[d] - dense[r]).abs() < 1e-4 * scale,
            "dof {d}: {} against the dense {}",
            u[d],
            dense[r]
        );
    }
}

#[test]
fn a_load_step_solved_again_starts_from_its_last_solution() {
    // A chain of nonlinear springs (t = k d + k3 d³) under an end load, solved to
    // 1e-12, then the same load step with the load changed by 1e-6, as an implicit
    // coupling's next pass: from the last solution it takes fewer updates than from
    // the window's start; another load step's solution is not used.
    let n = 6;
    let positions: Vec<f64> = (0..n).flat_map(|k| [k as f64, 0.0]).collect();
    let bonds = crate::bond_list::build_bond_list(2, &positions, 1.0, &|_, _| true);
    let mut solver = NewtonSolver::new(&bonds, 2);
    let force_with = |load: f64| {
        move |u: &[f64], f: &mut [f64]| {
            f.iter_mut().for_each(|x| *x = 0.0);
            for i in 0..n - 1 {
                let d = u[2 * (i + 1)] - u[2 * i];
                let t = 10.0 * d + 50.0 * d * d * d;
                f[2 * i] += t;
                f[2 * (i + 1)] -= t;
            }
            f[2 * (n - 1)] += load;
        }
    };
    let fixed: Vec<bool> = (0..2 * n).map(|d| d == 0 || d % 2 == 1).collect();
    let has_bond = vec![true; n];
    let key = bonds.intact_masks();
    let settings = NewtonSettings {
        max_iterations: 50,
        tolerance: 1e-12,
        force_scale: Some(1.0),
    };
    let mut u = vec![0.0; 2 * n];
    assert!(
        !solver.warm_start((0.0, 0.5), &fixed, key, &mut u),
        "nothing kept yet"
    );
    let first = solver
        .solve(&mut u, &fixed, &has_bond, key, &settings, force_with(1.0))
        .unwrap();
    assert!(first.converged, "{first:?}");
    solver.remember((0.0, 0.5), &fixed, key, &u);
    let cold = {
        let mut u = vec![0.0; 2 * n];
        solver
            .solve(
                &mut u,
                &fixed,
                &has_bond,
                key,
                &settings,
                force_with(1.0 + 1e-6),
            )
            .unwrap()
    };
    let mut warm_u = vec![0.0; 2 * n];
    assert!(solver.warm_start((0.0, 0.5), &fixed, key, &mut warm_u));
    assert_eq!(warm_u, u, "the free dofs start from the kept solution");
    let warm = solver
        .solve(
            &mut warm_u,
            &fixed,
            &has_bond,
            key,
            &settings,
            force_with(1.0 + 1e-6),
        )
        .unwrap();
    assert!(cold.converged && warm.converged, "{cold:?} {warm:?}");
    assert!(
        warm.iterations < cold.iterations,
        "warm {warm:?} against cold {cold:?}"
    );
    let mut other = vec![0.0; 2 * n];
    assert!(
        !solver.warm_start((0.0, 0.6), &fixed, key, &mut other),
        "another load step"
    );
    assert!(other.iter().all(|&x| x == 0.0));
    assert!(
        !solver.warm_start((0.1, 0.5), &fixed, key, &mut other),
        "a load step to the same time from another start"
    );
}
