//! The explicit solver against independent answers: the exact small-strain solve in the linear
//! regime, energy conservation without damping, the analytic frequency of one bond, the
//! stability bound, and bit-identical results at any thread count.

use bbr_dem::engine::RunOptions;
use bbr_dem::measure::Measures;
use bbr_dem::model::lattice::BondKind;
use bbr_dem::model::spec::Scene;
use bbr_dem::model::stiffness::BondStiffness;
use bbr_dem::model::{Bond, Model, Particle};
use bbr_dem::result::RunResult;
use bbr_dem::solver::{explicit, implicit};
use bbr_dem::Error;

fn beam(model: &str, nx: usize, ny: usize, nz: usize) -> Model {
    beam_loaded(model, nx, ny, nz, 1.0)
}

fn beam_loaded(model: &str, nx: usize, ny: usize, nz: usize, force_n: f64) -> Model {
    let bond = if model == "central" {
        "model = \"central\"".to_string()
    } else {
        "model = \"parallel-bond\"\nalpha = 1.0941".to_string()
    };
    let s = Scene::from_toml(
        &format!(
            "[lattice]\nnx = {nx}\nny = {ny}\nnz = {nz}\nspacing_m = 0.001\n[material]\n\
             youngs_modulus_pa = 1e8\ndensity_kg_m3 = 1000.0\n[bond]\n{bond}\n[load]\ntotal_force_n = {force_n}\n"
        ),
        "test",
    )
    .unwrap();
    Model::from_scene(&s).unwrap()
}

fn opts(pairs: &[(&str, &str)]) -> RunOptions {
    let mut o = RunOptions::default();
    for (k, v) in pairs {
        o.settings.insert(k.to_string(), v.to_string());
    }
    o
}

fn run(model: &Model, pairs: &[(&str, &str)]) -> bbr_dem::Result<RunResult> {
    explicit::solve(model, &opts(pairs))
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
    // Geometric nonlinearity grows with the load: at full load the answer departs from the
    // linear one by far more than at 1e-5 of it, and the departure is small (< 1 %).
    let m = beam("central", 14, 3, 4);
    let exact = Measures::of(&m, &implicit::solve(&m).unwrap()).deflection_m;
    let r = run(&m, &[("tolerance", "1e-10")]).unwrap();
    let got = Measures::of(&m, &r).deflection_m;
    let d = rel(got, exact);
    assert!(d > 1e-5 && d < 1e-2, "nonlinear departure {d:e}");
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
    let s = explicit::Settings::from_options(&o, explicit::NAME).unwrap();
    explicit::solve_observed(&m, &s, &o, &mut obs).unwrap();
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
    let s = explicit::Settings::from_options(&o, explicit::NAME).unwrap();
    explicit::solve_observed(m, &s, &o, &mut obs).unwrap();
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
    let s = explicit::Settings::from_options(&opts(&[]), explicit::NAME).unwrap();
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
        let s = explicit::Settings::from_options(&opts(&[]), explicit::NAME).unwrap();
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

#[test]
fn the_mode_estimate_bounds_the_lowest_frequency_from_above() {
    // The viscous run tracks omega_1 by the Rayleigh quotient of the displacement; it ends
    // below the two-shape Ritz estimate and both stay upper bounds of the true omega_1 of a
    // simply supported Timoshenko beam with the lattice's homogenised moduli, which is softer.
    let m = beam("central", 20, 3, 4);
    let r = run(&m, &[("damping", "viscous"), ("tolerance", "1e-9")]).unwrap();
    let ritz = r.info["omega1_estimate_rad_s"].as_f64().unwrap();
    let tracked = r.info["viscous_omega1_final_rad_s"].as_f64().unwrap();
    assert!(tracked <= ritz, "{tracked} > {ritz}");
    assert!(tracked > 0.3 * ritz, "{tracked} vs {ritz}");
}
