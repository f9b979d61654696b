use super::*;
use crate::model::law::bond_stiffness_matrix;
use nalgebra::DMatrix;

fn beam(model: &str, nx: usize, ny: usize, nz: usize) -> Model {
    crate::testkit::Beam::paper(model, nx, ny, nz).model()
}

/// Largest eigenvalue of M^-1/2 K M^-1/2 on the free DOFs, by a dense symmetric solve.
fn exact_max_omega_sq(m: &Model) -> f64 {
    let mass: Vec<f64> = m.particles.iter().map(|p| p.mass_kg).collect();
    let inertia: Vec<f64> = m.particles.iter().map(|p| p.inertia_kg_m2).collect();
    exact_max_omega_sq_with(m, &mass, &inertia)
}

/// As `exact_max_omega_sq`, with the given masses and inertias.
fn exact_max_omega_sq_with(m: &Model, mass_kg: &[f64], inertia_kg_m2: &[f64]) -> f64 {
    let ndof = m.dofs_per_particle();
    let mut index = vec![usize::MAX; m.particles.len() * ndof];
    let mut n = 0;
    for p in 0..m.particles.len() {
        for a in 0..ndof {
            if !m.fixed[p][a] {
                index[p * ndof + a] = n;
                n += 1;
            }
        }
    }
    let mut k = DMatrix::<f64>::zeros(n, n);
    for b in &m.bonds {
        let kb = bond_stiffness_matrix(m, b, ndof);
        let global = |l: usize| {
            if l < ndof {
                b.i * ndof + l
            } else {
                b.j * ndof + l - ndof
            }
        };
        for r in 0..2 * ndof {
            for c in 0..2 * ndof {
                let (gr, gc) = (index[global(r)], index[global(c)]);
                if gr != usize::MAX && gc != usize::MAX {
                    k[(gr, gc)] += kb[r][c];
                }
            }
        }
    }
    let mut inv_sqrt_m = vec![0.0; n];
    for p in 0..m.particles.len() {
        for a in 0..ndof {
            let g = index[p * ndof + a];
            if g != usize::MAX {
                let mass = if a < 3 { mass_kg[p] } else { inertia_kg_m2[p] };
                inv_sqrt_m[g] = 1.0 / mass.sqrt();
            }
        }
    }
    for r in 0..n {
        for c in 0..n {
            k[(r, c)] *= inv_sqrt_m[r] * inv_sqrt_m[c];
        }
    }
    k.symmetric_eigen().eigenvalues.max()
}

#[test]
fn frequency_bound_is_above_the_exact_highest_frequency_and_not_far() {
    for model in ["parallel-bond", "central"] {
        let m = beam(model, 5, 3, 3);
        let exact = exact_max_omega_sq(&m).sqrt();
        let bound = max_frequency_bound_rad_s(&m);
        assert!(bound >= exact * (1.0 - 1e-12), "{model}: {bound} < {exact}");
        // Gershgorin overestimates, but not wildly on a lattice of equal bonds.
        assert!(bound < 2.0 * exact, "{model}: {bound} vs {exact}");
        // The step for D = 0, safety 1, is within the leapfrog limit 2 / omega_max.
        assert!(stable_time_step_s(&m, 0.0, 1.0) <= 2.0 / exact);
    }
}

#[test]
fn damping_shrinks_the_step_by_sqrt_one_plus_d() {
    let m = beam("parallel-bond", 4, 2, 2);
    let dt0 = stable_time_step_s(&m, 0.0, 1.0);
    let dt = stable_time_step_s(&m, 0.8, 0.5);
    assert!((dt / dt0 - 0.5 / 1.8f64.sqrt()).abs() < 1e-14);
}

#[test]
fn blocked_dofs_follow_the_fixed_flags() {
    let m = beam("parallel-bond", 4, 2, 2);
    for p in 0..m.particles.len() {
        let s = blocked_dofs(&m, p);
        for (a, c) in "xyzXYZ".chars().enumerate() {
            assert_eq!(s.contains(c), m.fixed[p][a], "particle {p} dof {c}");
        }
    }
    let c = beam("central", 4, 2, 2);
    assert!((0..c.particles.len()).all(|p| blocked_dofs(&c, p).ends_with("XYZ")));
}

#[test]
fn progress_lines_parse_and_other_lines_do_not() {
    let p = parse_progress(
            "bbr-yade progress step=1201 max_steps=5000 residual=3.5e-07 deflection_m=1.25e-05 elapsed_s=2.000",
        )
        .unwrap();
    assert_eq!(
        p,
        Progress {
            step: 1201,
            residual: 3.5e-7,
            deflection_m: 1.25e-5
        }
    );
    assert!(parse_progress("bbr-yade phase name=setup").is_none());
    assert!(parse_progress("Using python version: 3.11").is_none());
    assert!(parse_progress("bbr-yade progress step=x residual=1 deflection_m=1").is_none());
}

#[test]
fn integer_settings_accept_whole_numbers_only() {
    let mut opts = RunOptions::default();
    opts.settings.insert("max_steps".into(), "2e5".into());
    assert_eq!(Settings::from_options(&opts).unwrap().max_steps, 200_000);
    opts.settings.insert("max_steps".into(), "2.5".into());
    assert_eq!(
        Settings::from_options(&opts).unwrap_err().field(),
        Some("max_steps")
    );
    assert_eq!(
        Settings::from_options(&RunOptions::default()).unwrap(),
        Settings::default()
    );
}

fn settings_with(pairs: &[(&str, &str)]) -> Result<Settings> {
    let mut opts = RunOptions::default();
    for (k, v) in pairs {
        opts.settings.insert((*k).into(), (*v).into());
    }
    Settings::from_options(&opts)
}

#[test]
fn scaled_masses_keep_the_step_inside_the_exact_leapfrog_limit() {
    for model in ["parallel-bond", "central"] {
        let m = beam(model, 6, 2, 3);
        let s = Settings {
            dt_safety: 1.0,
            ..Settings::default()
        };
        assert!(s.mass_scaling && s.scheme == Scheme::Kinetic);
        let step = Step::of(&m, &s);
        let exact = exact_max_omega_sq_with(&m, &step.mass_kg, &step.inertia_kg_m2).sqrt();
        // Leapfrog (kinetic damping runs it undamped) is stable below 2 / omega_max.
        assert!(
            step.dt_s <= 2.0 / exact,
            "{model}: {} > {}",
            step.dt_s,
            2.0 / exact
        );
        // The bound is not wildly low either (nodal blocks: at most a factor 2 in lambda).
        assert!(
            step.dt_s > 0.5 * 2.0 / exact,
            "{model}: {} vs {}",
            step.dt_s,
            2.0 / exact
        );
        // The scaling changes the masses (the point of it) but never the count.
        assert_eq!(step.mass_kg.len(), m.particles.len());
        assert!(step
            .mass_kg
            .iter()
            .zip(&m.particles)
            .any(|(a, p)| (a / p.mass_kg - 1.0).abs() > 1e-3));
        // Local damping shrinks the scaled step by sqrt(1 + D).
        let local = Step::of(
            &m,
            &Settings {
                scheme: Scheme::Local,
                ..s
            },
        );
        assert!((local.dt_s * 1.8f64.sqrt() / step.dt_s - 1.0).abs() < 1e-12);
        assert_eq!(local.mass_kg, step.mass_kg);
    }
}

#[test]
fn physical_masses_are_the_model_s_and_kinetic_runs_undamped() {
    let m = beam("parallel-bond", 4, 2, 2);
    let s = settings_with(&[("mass_scaling", "false")]).unwrap();
    let step = Step::of(&m, &s);
    assert_eq!(step.dt_s, stable_time_step_s(&m, 0.0, s.dt_safety));
    assert!(step
        .mass_kg
        .iter()
        .zip(&m.particles)
        .all(|(a, p)| *a == p.mass_kg));
    let local = settings_with(&[("mass_scaling", "false"), ("scheme", "local")]).unwrap();
    assert_eq!(local.integrator_damping(), 0.8);
    assert_eq!(s.integrator_damping(), 0.0);
    assert_eq!(
        Step::of(&m, &local).dt_s,
        stable_time_step_s(&m, 0.8, local.dt_safety)
    );
}

#[test]
fn scheme_and_mass_scaling_are_validated_naming_the_key() {
    for (k, v) in [("scheme", "fire"), ("mass_scaling", "yes")] {
        let e = settings_with(&[(k, v)]).unwrap_err();
        assert_eq!(e.field(), Some(k), "{e}");
    }
    assert_eq!(
        settings_with(&[("scheme", "local")]).unwrap().scheme,
        Scheme::Local
    );
}
