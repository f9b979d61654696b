//! The explicit solver against independent answers: the exact small-strain solve in the linear
//! regime, energy conservation without damping, the analytic frequency of one bond, the
//! stability bound, and bit-identical results at any thread count.

use bbr_dem::engine::RunOptions;
use bbr_dem::measure::Measures;
use bbr_dem::model::lattice::BondKind;
use bbr_dem::model::stiffness::BondStiffness;
use bbr_dem::model::{Bond, Model, Particle};
use bbr_dem::result::RunResult;
use bbr_dem::solver::{explicit, implicit};
use bbr_dem::testkit::Beam;
use bbr_dem::Error;

fn beam(model: &str, nx: usize, ny: usize, nz: usize) -> Model {
    beam_loaded(model, nx, ny, nz, 1.0)
}

fn beam_loaded(model: &str, nx: usize, ny: usize, nz: usize, force_n: f64) -> Model {
    Beam::unit(model, nx, ny, nz)
        .density_kg_m3(1000.0)
        .force_n(force_n)
        .model()
}

fn opts(pairs: &[(&str, &str)]) -> RunOptions {
    let mut o = RunOptions::default();
    for (k, v) in pairs {
        o.settings.insert(k.to_string(), v.to_string());
    }
    o
}

fn run(model: &Model, pairs: &[(&str, &str)]) -> bbr_dem::Result<RunResult> {
    let o = opts(pairs);
    let s = explicit::Settings::from_settings(&o.settings, explicit::NAME)?;
    explicit::solve(model, &s, &o.control())
}

fn rel(a: f64, b: f64) -> f64 {
    ((a - b) / b).abs()
}

/// Converged explicit answer at a load small enough for the geometric nonlinearity to be below
/// 1e-8, scaled back, against the exact small-strain solve at full load.
fn linear_regime(model_name: &str, damping: &str) {
    let full = beam(model_name, 14, 3, 4);
    let scale = 1e-5;
    let small = full.with_load_scale(scale);
    let exact = implicit::solve(&full).unwrap();
    let want = Measures::of(&full, &exact);
    let got_r = run(&small, &[("damping", damping), ("tolerance", "1e-12")]).unwrap();
    assert!(got_r.convergence.converged, "{:?}", got_r.convergence);
    let got = Measures::of(&small, &got_r);
    let d = rel(got.deflection_m / scale, want.deflection_m);
    let s = rel(got.sigma11_bottom_pa / scale, want.sigma11_bottom_pa);
    assert!(d < 1e-6, "{model_name}/{damping}: deflection off by {d:e}");
    assert!(
        s < 1e-6,
        "{model_name}/{damping}: bottom sigma11 off by {s:e}"
    );
    assert_eq!(
        got_r.kinematics,
        bbr_dem::result::Kinematics::GeometricallyExact
    );
    assert_eq!(got_r.rotation_rad.is_some(), model_name != "central");
}

#[test]
fn central_matches_the_exact_solve_in_the_linear_regime() {
    linear_regime("central", "fire2");
}

#[test]
fn bonded_matches_the_exact_solve_in_the_linear_regime() {
    linear_regime("parallel-bond", "fire2");
}

#[test]
fn viscous_and_local_damping_reach_the_same_answer() {
    let full = beam("central", 10, 2, 3);
    let scale = 1e-5;
    let small = full.with_load_scale(scale);
    let want = Measures::of(&full, &implicit::solve(&full).unwrap()).deflection_m;
    for d in ["viscous", "local", "fire"] {
        let r = run(&small, &[("damping", d), ("tolerance", "1e-11")]).unwrap();
        let got = Measures::of(&small, &r).deflection_m / scale;
        assert!(rel(got, want) < 1e-6, "{d}: {got} vs {want}");
    }
}

#[test]
fn full_load_is_stiffer_or_softer_only_by_geometry() {
    // The departure from the linear answer is geometric: odd in the load and, to first order,
    // proportional to it. Held to that scaling law (independent of the code's own numbers):
    // halving the load halves it, reversing the load reverses it, and it stays small (< 1 %).
    let m = beam("central", 14, 3, 4);
    let exact = Measures::of(&m, &implicit::solve(&m).unwrap()).deflection_m;
    let departure = |scale: f64| {
        let ms = m.with_load_scale(scale);
        let r = run(&ms, &[("tolerance", "1e-12")]).unwrap();
        assert!(r.convergence.converged, "{:?}", r.convergence);
        (Measures::of(&ms, &r).deflection_m - scale * exact) / (scale * exact)
    };
    let (full, half, reversed) = (departure(1.0), departure(0.5), departure(-1.0));
    assert!(
        full.abs() > 1e-5 && full.abs() < 1e-2,
        "nonlinear departure {full:e}"
    );
    assert!(
        (full / half - 2.0).abs() < 0.05,
        "{full:e} vs {half:e} at half the load"
    );
    assert!(
        (full + reversed).abs() < 0.05 * full.abs(),
        "{full:e} vs {reversed:e} under the reversed load"
    );
}

/// Total energy (kinetic, averaged over the two half steps around each force pass, plus bond
/// energy minus the work of the loads) over 10,000 undamped steps from rest: it starts at zero
/// and must stay bounded, with no drift between the first and the last thousand steps.
fn energy_drift(model_name: &str) {
    let m = beam(model_name, 8, 2, 3).with_load_scale(1e-3);
    let mut kin = Vec::new();
    let mut pot = Vec::new();
    let mut work = Vec::new();
    let mut obs = |x: &explicit::Sample| {
        kin.push(x.kinetic_half_j);
        pot.push(x.potential_j.expect("energy every step"));
        work.push(x.work_j);
    };
    let o = opts(&[
        ("damping", "none"),
        ("max_steps", "10000"),
        ("energy_every", "1"),
        ("mass_scaling", "false"),
        ("dt_safety", "0.5"),
    ]);
    let s = explicit::Settings::from_settings(&o.settings, explicit::NAME).unwrap();
    explicit::solve_observed(&m, &s, &o.control(), &mut obs).unwrap();
    let n = kin.len() - 1;
    let total: Vec<f64> = (0..n)
        .map(|k| 0.5 * (kin[k] + kin[k + 1]) + pot[k] - work[k])
        .collect();
    let scale = work.iter().fold(0.0f64, |a, w| a.max(w.abs()));
    let worst = total.iter().fold(0.0f64, |a, e| a.max(e.abs()));
    let mean = |r: std::ops::Range<usize>| total[r.clone()].iter().sum::<f64>() / r.len() as f64;
    let drift = (mean(n - 1000..n) - mean(0..1000)).abs();
    assert!(
        worst < 0.05 * scale,
        "{model_name}: energy error {worst:e} of {scale:e}"
    );
    assert!(
        drift < 0.01 * scale,
        "{model_name}: drift {drift:e} of {scale:e}"
    );
}

#[test]
fn central_energy_is_conserved_without_damping() {
    energy_drift("central");
}

#[test]
fn bonded_energy_is_conserved_without_damping() {
    energy_drift("parallel-bond");
}

/// Two balls on the z axis, ball 0 held, ball 1 pulled down by a constant force: ball 1
/// oscillates about F/k with omega = sqrt(k/m) (leapfrog: (2/dt) asin(omega dt/2)).
fn two_balls(model_name: &str, k: BondStiffness, hold_rotation: bool) -> Model {
    let mut m = beam(model_name, 3, 1, 1);
    let p = |z: f64| Particle {
        position_m: [0.0, 0.0, z],
        radius_m: 0.5e-3,
        mass_kg: 2.0e-3,
        inertia_kg_m2: 0.4 * 2.0e-3 * 0.25e-6,
        grid: [0, 0, 0],
    };
    m.particles = vec![p(0.0), p(1e-3)];
    m.bonds = vec![Bond {
        i: 0,
        j: 1,
        kind: BondKind::Axis,
        stiffness: k,
        rest_length_m: 1e-3,
    }];
    // Ball 1 moves along z only (its sideways motion would be a mechanism of a lone bond).
    m.fixed = vec![
        [true; 6],
        [
            true,
            true,
            false,
            hold_rotation,
            hold_rotation,
            hold_rotation,
        ],
    ];
    m.loads = vec![(1, [0.0, 0.0, -1e-3])];
    m.total_load_n = 1e-3;
    m.groups.supports = vec![0];
    m.groups.load = vec![1];
    m.groups.deflection = vec![1];
    m.groups.section = Vec::new();
    m
}

/// Angular frequency of the deflection of ball 1 from its zero crossings about the mean.
fn measured_omega(m: &Model, steps: u64, dt: f64) -> f64 {
    let mut series = Vec::new();
    let mut obs = |x: &explicit::Sample| series.push(x.deflection_m);
    let o = opts(&[
        ("damping", "none"),
        ("max_steps", &steps.to_string()),
        ("dt", &format!("{dt:e}")),
        ("mass_scaling", "false"),
    ]);
    let s = explicit::Settings::from_settings(&o.settings, explicit::NAME).unwrap();
    explicit::solve_observed(m, &s, &o.control(), &mut obs).unwrap();
    let mean = series.iter().sum::<f64>() / series.len() as f64;
    let mut crossings = Vec::new();
    for k in 1..series.len() {
        let (a, b) = (series[k - 1] - mean, series[k] - mean);
        if a < 0.0 && b >= 0.0 {
            crossings.push((k - 1) as f64 + a / (a - b));
        }
    }
    let periods = (crossings.len() - 1) as f64;
    let period_steps = (crossings[crossings.len() - 1] - crossings[0]) / periods;
    2.0 * std::f64::consts::PI / (period_steps * dt)
}

#[test]
fn one_bond_vibrates_at_the_analytic_frequency() {
    let kn: f64 = 50.0;
    let mass = 2.0e-3;
    let omega = (kn / mass).sqrt();
    let dt = 0.01 / omega;
    let leapfrog = 2.0 / dt * (omega * dt / 2.0).asin();
    for model_name in ["central", "parallel-bond"] {
        let k = BondStiffness {
            kn_n_per_m: kn,
            ks_n_per_m: 20.0,
            kb_nm_per_rad: 1e-6,
            kt_nm_per_rad: 1e-6,
        };
        let m = two_balls(model_name, k, false);
        let got = measured_omega(&m, 20_000, dt);
        assert!(
            rel(got, leapfrog) < 1e-4,
            "{model_name}: {got} vs {leapfrog}"
        );
    }
}

#[test]
fn a_shear_spring_vibrates_at_its_frequency() {
    // Pulled sideways with its rotation held, ball 1 sees the shear spring alone.
    let ks: f64 = 30.0;
    let k = BondStiffness {
        kn_n_per_m: 100.0,
        ks_n_per_m: ks,
        kb_nm_per_rad: 1e-6,
        kt_nm_per_rad: 1e-6,
    };
    // The bond along x, ball 1 pulled along -z (the deflection reads -u_z).
    // A small force keeps the bond's turn (F/ks over the length) at 3e-5 rad, so that the
    // geometric stiffness of the normal spring stays below 1e-8 of ks.
    let mut m = two_balls("parallel-bond", k, true);
    m.particles[1].position_m = [1e-3, 0.0, 0.0];
    m.loads = vec![(1, [0.0, 0.0, -1e-6])];
    let omega = (ks / 2.0e-3).sqrt();
    let dt = 0.01 / omega;
    let leapfrog = 2.0 / dt * (omega * dt / 2.0).asin();
    let got = measured_omega(&m, 20_000, dt);
    assert!(rel(got, leapfrog) < 1e-4, "{got} vs {leapfrog}");
}

#[test]
fn a_step_above_the_bound_is_refused() {
    let m = beam("parallel-bond", 6, 2, 2);
    let s = explicit::Settings::from_settings(&opts(&[]).settings, explicit::NAME).unwrap();
    let limit = explicit::plan(&m, &s).unwrap().dt_limit_s;
    let too_big = format!("{:e}", 1.2 * limit);
    let err = run(&m, &[("dt", &too_big)]).unwrap_err();
    assert_eq!(err.field(), Some("dt"), "{err}");
    assert!(err.to_string().contains("stability bound"), "{err}");
    // Just below the bound it runs.
    let ok = format!("{:e}", 0.99 * limit);
    run(&m, &[("dt", &ok), ("max_steps", "50")]).unwrap();
}

#[test]
fn a_forced_unstable_step_is_caught_within_a_few_steps() {
    for model_name in ["central", "parallel-bond"] {
        let m = beam(model_name, 8, 2, 3);
        let s = explicit::Settings::from_settings(&opts(&[]).settings, explicit::NAME).unwrap();
        let limit = explicit::plan(&m, &s).unwrap().dt_limit_s;
        let dt = format!("{:e}", 1.5 * limit);
        let err = run(
            &m,
            &[("dt", &dt), ("force_dt", "true"), ("damping", "none")],
        )
        .unwrap_err();
        let text = err.to_string();
        assert!(matches!(err, Error::Numerical(_)), "{text}");
        assert!(text.contains("above the stability bound"), "{text}");
        let step: u64 = text
            .split("diverged at step ")
            .nth(1)
            .and_then(|t| t.split_whitespace().next())
            .and_then(|t| t.parse().ok())
            .expect("step number");
        assert!(step < 100, "{model_name}: caught only at step {step}");
    }
}

/// `max_steps` of fire2 on a pool of `threads`, with a tolerance no run reaches.
fn run_on_threads(threads: usize, m: &Model, max_steps: &str) -> RunResult {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(|| run(m, &[("max_steps", max_steps), ("tolerance", "1e-14")]).unwrap())
}

#[test]
fn results_are_bit_identical_at_any_thread_count() {
    // Long enough for several chunks and for FIRE's branches to matter; the deep beam's chunks
    // at three threads have balls beyond their edges (more than twice a 96-ball layer plus two
    // blocks), which the pass updates in its own sweep rather than in the edge phase.
    for (model_name, nx, ny, nz) in [
        ("central", 40, 4, 4),
        ("parallel-bond", 40, 4, 4),
        ("parallel-bond", 24, 4, 40),
    ] {
        let m = beam(model_name, nx, ny, nz);
        let one = |threads: usize| run_on_threads(threads, &m, "400");
        let (a, b) = (one(1), one(3));
        assert_eq!(a.convergence.steps, b.convergence.steps);
        for (x, y) in a.displacement_m.iter().zip(&b.displacement_m) {
            for c in 0..3 {
                assert_eq!(x[c].to_bits(), y[c].to_bits(), "{model_name}");
            }
        }
        for (x, y) in a.bond_forces.iter().zip(&b.bond_forces) {
            assert_eq!(x, y, "{model_name}");
        }
        assert_eq!(
            a.convergence.residual.map(f64::to_bits),
            b.convergence.residual.map(f64::to_bits)
        );
    }
}

#[test]
fn bit_identical_also_where_bonds_stretch_beyond_the_series() {
    // Eight times the load: the central bonds stretch past 1 %, where the stretch series give
    // way to the exact law, in the runs of a chunk's own slots and of its neighbour's halo alike.
    let m = beam_loaded("central", 64, 4, 4, 8.0);
    let one = |threads: usize| run_on_threads(threads, &m, "300");
    let (a, b) = (one(1), one(3));
    let strain = |r: &RunResult| {
        m.bonds
            .iter()
            .map(|bd| {
                let (pi, pj) = (&m.particles[bd.i], &m.particles[bd.j]);
                let (ui, uj) = (r.displacement_m[bd.i], r.displacement_m[bd.j]);
                let d: Vec<f64> = (0..3)
                    .map(|c| pj.position_m[c] + uj[c] - pi.position_m[c] - ui[c])
                    .collect();
                (d.iter().map(|x| x * x).sum::<f64>().sqrt() / bd.rest_length_m - 1.0).abs()
            })
            .fold(0.0f64, f64::max)
    };
    assert!(strain(&a) > 0.011, "largest strain {}", strain(&a));
    for (x, y) in a.displacement_m.iter().zip(&b.displacement_m) {
        for c in 0..3 {
            assert_eq!(x[c].to_bits(), y[c].to_bits());
        }
    }
}

#[test]
fn bad_settings_are_refused_with_the_field_named() {
    let m = beam("central", 6, 2, 2);
    for (k, v) in [
        ("damping", "magic"),
        ("tolerance", "-1"),
        ("max_steps", "1.5"),
        ("dt_safety", "2"),
        ("no_such_key", "1"),
        ("local_coefficient", "1.5"),
    ] {
        let err = run(&m, &[(k, v)]).unwrap_err();
        assert_eq!(err.field(), Some(k), "{k}={v}: {err}");
    }
    let err = run(&m, &[("force_dt", "true")]).unwrap_err();
    assert_eq!(err.field(), Some("force_dt"));
}

#[test]
fn a_run_that_hits_max_steps_says_so() {
    let m = beam("central", 10, 2, 3);
    let r = run(&m, &[("max_steps", "20")]).unwrap();
    assert!(!r.convergence.converged);
    assert_eq!(r.convergence.steps, Some(20));
    assert!(r.convergence.criterion.contains("max_steps"));
    assert!(r.convergence.history.len() >= 2);
}

/// The lowest omega (rad/s) of K u = omega^2 M u by inverse iteration with the exact solver's
/// factorization `k`, from `x`: u <- K^-1 M u, whose Rayleigh quotient u.M x / u.M u falls to
/// omega_1^2 of the modes `x` and `k` reach.
fn inverse_iteration(m: &Model, k: &implicit::Factored, mass: &[f64], mut x: Vec<[f64; 3]>) -> f64 {
    let times_mass = |u: &[[f64; 3]]| -> Vec<[f64; 3]> {
        u.iter()
            .zip(mass)
            .map(|(u, &mp)| [mp * u[0], mp * u[1], mp * u[2]])
            .collect()
    };
    let dot = |a: &[[f64; 3]], b: &[[f64; 3]]| -> f64 {
        a.iter()
            .zip(b)
            .map(|(p, q)| p[0] * q[0] + p[1] * q[1] + p[2] * q[2])
            .sum()
    };
    let mut lambda = f64::INFINITY;
    for _ in 0..500 {
        let mx = times_mass(&x);
        let (y, _) = k.solve_forces(m, &mx, None, 1.0);
        let my = times_mass(&y);
        let next = dot(&y, &mx) / dot(&y, &my);
        let norm = dot(&y, &my).sqrt();
        x = y
            .iter()
            .map(|u| [u[0] / norm, u[1] / norm, u[2] / norm])
            .collect();
        let done = (lambda - next).abs() <= 1e-13 * next;
        lambda = next;
        if done {
            break;
        }
    }
    lambda.sqrt()
}

#[test]
fn the_mode_estimate_bounds_the_lowest_frequency_from_above() {
    // The viscous run starts from the two-shape Ritz estimate of the lowest vertical bending
    // mode and then tracks the Rayleigh quotient of its displacement. By Rayleigh's principle
    // both are upper bounds: the Ritz value (symmetric trial shapes) of the lowest symmetric
    // mode, every Rayleigh quotient of the lowest mode of all. The true ones by a second method,
    // inverse iteration with the exact solver's factorization: on the symmetry-reduced one
    // (vertical bending) and on the full model (this narrow beam bends sideways lower still).
    let m = beam("central", 20, 3, 4);
    let pairs = [
        ("damping", "viscous"),
        ("tolerance", "1e-9"),
        ("mass_scaling", "false"),
    ];
    let r = run(&m, &pairs).unwrap();
    let ritz = r.info["omega1_estimate_rad_s"].as_f64().unwrap();
    let tracked = r.info["viscous_omega1_final_rad_s"].as_f64().unwrap();
    let s = explicit::Settings::from_settings(&opts(&pairs).settings, explicit::NAME).unwrap();
    let mass = explicit::plan(&m, &s).unwrap().mass;
    let start = implicit::solve(&m).unwrap().displacement_m;
    let symmetric = inverse_iteration(
        &m,
        &implicit::Factored::new(&m).unwrap(),
        &mass,
        start.clone(),
    );
    // A start with an antisymmetric part, so that the full model's lowest mode is reached.
    let tilted: Vec<[f64; 3]> = start
        .iter()
        .zip(&m.particles)
        .map(|(u, p)| [u[0], u[1] + 1e-3 * u[2].abs() * p.position_m[1], u[2]])
        .collect();
    let full = implicit::Factored::with_reduction(&m, false).unwrap();
    let lowest = inverse_iteration(&m, &full, &mass, tilted);
    eprintln!(
        "omega: lowest {lowest}, lowest symmetric {symmetric}, tracked {tracked}, Ritz {ritz}"
    );
    let slack = 1.0 + 1e-9;
    assert!(lowest <= symmetric * slack, "{lowest} > {symmetric}");
    assert!(
        symmetric <= ritz * slack,
        "lowest symmetric {symmetric} > Ritz {ritz}"
    );
    assert!(
        lowest <= tracked * slack,
        "lowest {lowest} > tracked {tracked}"
    );
    assert!(tracked <= ritz * slack, "tracked {tracked} > Ritz {ritz}");
}
