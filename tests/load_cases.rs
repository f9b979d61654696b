//! The load cases beyond three-point bending (`[load] case`, docs/LOAD_CASES.md): each case's
//! exact small-strain answer against its closed form (`theory::loadcase`) on small beams of both
//! bond models, with the tolerance of the closed form's error terms; the conservation laws the
//! measures obey (the torque through a section equals the applied couple); native-newton and
//! native-explicit on torsion; the symmetry reductions used only where exact; the scene's new
//! keys checked.
//!
//! `cargo test --release --test load_cases -- --nocapture` prints every comparison.

use bbr_dem::engine::{self, RunOptions};
use bbr_dem::measure::Measures;
use bbr_dem::model::lattice::BondKind;
use bbr_dem::model::spec::Scene;
use bbr_dem::model::symmetry::Reduction;
use bbr_dem::model::Model;
use bbr_dem::result::RunResult;
use bbr_dem::solver::implicit;
use bbr_dem::theory::loadcase::CaseTheory;
use bbr_dem::theory::periodic::{periodic_column, Imposed};

const PARALLEL: &str = "model=\"parallel-bond\"\nalpha=1.0941\nparallel_shear_ratio=0.75";
const CENTRAL: &str = "model=\"central\"\ndiagonal_ratio=1.0";

fn scene(bond: &str, nx: usize, ny: usize, nz: usize, load: &str) -> Scene {
    Scene::from_toml(
        &format!(
            "[lattice]\nnx={nx}\nny={ny}\nnz={nz}\nspacing_m=0.0005\n[material]\n\
             youngs_modulus_pa=1.928e8\n[bond]\n{bond}\n[load]\n{load}\n"
        ),
        "load_cases",
    )
    .unwrap()
}

fn model(bond: &str, nx: usize, ny: usize, nz: usize, load: &str) -> Model {
    Model::from_scene(&scene(bond, nx, ny, nz, load)).unwrap()
}

/// Decay of a self-equilibrated load over a distance x into a strip of depth h: the slowest
/// Papkovich-Fadle mode, exp(-4.2124 x / h) (the first root of sin 2z + 2z = 0, z = 2.1062 +
/// 1.1254 i, over the half-depth; Timoshenko & Goodier, Theory of Elasticity, on Saint-Venant's
/// principle in the strip). The interior measures are held to it, with h the section's larger
/// side: it bounds what the ends' and the loads' local fields leave there.
fn saint_venant_decay(x_m: f64, m: &Model) -> f64 {
    (-4.2124 * x_m / m.beam.width_m.max(m.beam.height_m)).exp()
}

/// Deflection bound of the discrete beam theory inside its range (tests/beam_theory.rs).
const DEFLECTION_BOUND: f64 = 1e-2;

fn rel(a: f64, b: f64) -> f64 {
    (a - b) / b
}

fn check(what: &str, measured: Option<f64>, expected: Option<f64>, tol: f64) -> f64 {
    let (m, e) = (measured.unwrap(), expected.unwrap());
    let r = rel(m, e);
    println!("{what:<55} measured {m:+.6e} theory {e:+.6e} rel {r:+.3e} (tol {tol:.1e})");
    assert!(r.abs() <= tol, "{what}: {m:e} vs {e:e}: {r:e} > {tol:e}");
    r
}

fn solve(m: &Model) -> (RunResult, Measures, CaseTheory) {
    let r = implicit::solve(m).unwrap();
    let meas = Measures::of(m, &r);
    let t = CaseTheory::of(m).unwrap();
    (r, meas, t)
}

#[test]
fn three_point_has_no_case_theory_and_no_case_measures() {
    let m = model(PARALLEL, 21, 3, 3, "total_force_n=0.1");
    assert!(CaseTheory::of(&m).is_none());
    let meas = Measures::of(&m, &implicit::solve(&m).unwrap());
    assert!(meas.case.named().iter().all(|(_, v)| v.is_none()));
    // Unchanged groups: the documented three-point constraints.
    assert_eq!(m.fixed_dofs(), 2 * 3 + 3);
}

#[test]
fn axial_pull_parallel_bond_is_exact() {
    // No Poisson coupling: every x-chain carries P / (ny nz) through nx - 1 springs KN in
    // series, so the elongation is P (nx - 1) / (ny nz KN) exactly, and nothing contracts.
    let (nx, ny, nz) = (21, 3, 4);
    let m = model(
        PARALLEL,
        nx,
        ny,
        nz,
        "case=\"axial-pull\"\ntotal_force_n=0.1",
    );
    let kn = m
        .bonds
        .iter()
        .find(|b| b.kind == BondKind::Axis)
        .unwrap()
        .stiffness
        .kn_n_per_m;
    let hand = 0.1 * (nx - 1) as f64 / ((ny * nz) as f64 * kn);
    let (_, meas, t) = solve(&m);
    check(
        "parallel pull: elongation vs chains in series",
        meas.case.elongation_m,
        Some(hand),
        1e-9,
    );
    check(
        "parallel pull: elongation vs P L / EA_d",
        meas.case.elongation_m,
        t.expected.elongation_m,
        1e-9,
    );
    check(
        "parallel pull: strain vs P / EA_d",
        meas.case.axial_strain_m_per_m,
        t.expected.axial_strain_m_per_m,
        1e-9,
    );
    let lat = meas.case.lateral_strain_m_per_m.unwrap();
    assert!(
        lat.abs() < 1e-9 * meas.case.axial_strain_m_per_m.unwrap(),
        "{lat:e}"
    );
    // EA_d of the periodic column against the section's KN count (independent of the solve).
    let ea = (ny * nz) as f64 * kn * 0.0005;
    check(
        "parallel EA_d vs ny nz KN d",
        t.axial_stiffness_n,
        Some(ea),
        1e-12,
    );
}

#[test]
fn axial_pull_central_against_the_periodic_column() {
    let (nx, ny, nz) = (41, 4, 4);
    let m = model(
        CENTRAL,
        nx,
        ny,
        nz,
        "case=\"axial-pull\"\ntotal_force_n=0.1",
    );
    let (_, meas, t) = solve(&m);
    let d = m.lattice.spacing_m;
    // Interior: the end zones have decayed at a quarter length (column 10 of 41).
    let quarter = saint_venant_decay(10.0 * d, &m);
    check(
        "central pull: interior strain vs P / EA_d",
        meas.case.axial_strain_m_per_m,
        t.expected.axial_strain_m_per_m,
        quarter,
    );
    check(
        "central pull: lateral strain vs periodic column",
        meas.case.lateral_strain_m_per_m,
        t.expected.lateral_strain_m_per_m,
        saint_venant_decay(20.0 * d, &m),
    );
    // The elongation includes the two end zones, about a width b each, where the uniform load
    // per ball is not the periodic column's force distribution: the surface balls carry
    // 1 - EA_d / (E b h) less in the periodic state. Bound: that share times 2 b / L.
    let e_bulk = m.homogenised.e_x_pa * m.beam.width_m * m.beam.height_m;
    let share = 1.0 - t.axial_stiffness_n.unwrap() / e_bulk;
    let end = share * 2.0 * (ny as f64) / (nx as f64 - 1.0);
    check(
        "central pull: elongation vs P L / EA_d",
        meas.case.elongation_m,
        t.expected.elongation_m,
        end,
    );
    // The bulk lattice with k_diag = k_axis has Poisson ratio 1/4 and E = 2.5 k / d; a small
    // section's surface balls miss diagonals, so EA_d < E b h and the ratio differs.
    println!(
        "central EA_d {:.6e} vs bulk E b h {e_bulk:.6e}; nu_d {:.4}",
        t.axial_stiffness_n.unwrap(),
        -t.expected.lateral_strain_m_per_m.unwrap() / t.expected.axial_strain_m_per_m.unwrap()
    );
    assert!(t.axial_stiffness_n.unwrap() < e_bulk);
}

#[test]
fn periodic_column_tends_to_the_bulk_central_lattice() {
    // A wide, deep section: EA_d / (E b h) -> 1 and the lateral ratio -> -1/4 as the surface
    // share ~ 1/ny + 1/nz falls.
    let m = model(CENTRAL, 4, 24, 24, "total_force_n=0.1");
    let c = periodic_column(&m, Imposed::Axial);
    let e_bulk = m.homogenised.e_x_pa * m.beam.width_m * m.beam.height_m;
    println!(
        "24 x 24 central: EA_d / E b h = {:.5}, lateral/axial = {:.5}",
        c.stiffness / e_bulk,
        c.lateral_per_axial
    );
    assert!((c.stiffness / e_bulk - 1.0).abs() < 0.1);
    assert!((c.lateral_per_axial + 0.25).abs() < 0.02);
}

#[test]
fn torsion_against_discrete_saint_venant() {
    for (bond, name) in [(PARALLEL, "parallel"), (CENTRAL, "central")] {
        let (nx, ny, nz) = (41, 4, 4);
        let m = model(bond, nx, ny, nz, "case=\"torsion\"\ntorque_nm=1e-4");
        let (_, meas, t) = solve(&m);
        let d = m.lattice.spacing_m;
        // Equilibrium of the part beyond the mid-length plane: exact.
        check(
            &format!("{name} torsion: torque through mid-length vs applied"),
            meas.case.torque_nm,
            Some(1e-4),
            1e-9,
        );
        let quarter = saint_venant_decay(10.0 * d, &m);
        check(
            &format!("{name} torsion: interior twist rate vs T / GJ_d"),
            meas.case.twist_rate_rad_per_m,
            t.expected.twist_rate_rad_per_m,
            quarter,
        );
        // The clamped root holds the warping and the couple enters as forces proportional to
        // the radius, not as the Saint-Venant shear flow: two end zones of about a width b
        // each, over which the twist rate differs from T / GJ_d by less than itself: b / L.
        let end = ny as f64 / (nx as f64 - 1.0);
        check(
            &format!("{name} torsion: tip twist vs T L / GJ_d"),
            meas.case.twist_angle_rad,
            t.expected.twist_angle_rad,
            end,
        );
        println!(
            "{name} GJ_d {:.6e} homogenised {:.6e}",
            t.torsional_stiffness_nm2.unwrap(),
            t.homogenised_torsional_stiffness_nm2.unwrap()
        );
    }
}

#[test]
fn torsion_on_newton_and_explicit() {
    // The same torsion beam on the geometrically exact Newton solve and on explicit DEM: the
    // twist rate against the discrete Saint-Venant value (small load: geometric terms ~1e-6).
    let m = model(PARALLEL, 21, 3, 3, "case=\"torsion\"\ntorque_nm=1e-5");
    let t = CaseTheory::of(&m).unwrap();
    let opts = RunOptions::default();
    // Newton: the geometric terms at a twist of ~1e-3 rad are ~1e-6 of the answer; explicit:
    // its stop at 1e-8 of the load, times the measure's sensitivity (~1e2 on this beam).
    for (name, tol) in [("native-newton", 1e-5), ("native-explicit", 1e-5)] {
        let e = engine::by_name(name).unwrap();
        let r = engine::run(e.as_ref(), &m, &opts).unwrap();
        assert!(r.convergence.converged, "{name}");
        let meas = Measures::of(&m, &r);
        check(
            &format!("{name} torsion: twist rate vs T / GJ_d"),
            meas.case.twist_rate_rad_per_m,
            t.expected.twist_rate_rad_per_m,
            tol,
        );
        check(
            &format!("{name} torsion: torque vs applied"),
            meas.case.torque_nm,
            Some(1e-5),
            1e-5,
        );
    }
}

#[test]
fn cantilever_against_beam_theory() {
    for (bond, name) in [(PARALLEL, "parallel"), (CENTRAL, "central")] {
        let m = model(bond, 41, 4, 4, "case=\"cantilever\"\ntotal_force_n=1e-2");
        let (_, meas, t) = solve(&m);
        // The theory's error terms: Timoshenko's shear term (its coefficient is the continuum's,
        // BEAM_THEORY.md: up to its whole size off on the central lattice) and the clamp, which
        // holds the root section's contraction and warping over about a width: a plate strip's
        // stiffening of order (b / L)^2 (BEAM_THEORY.md, "Range").
        let l = m.beam.span_m;
        let shear =
            1e-2 * l / (t.shear_stiffness_n.unwrap() * t.expected.tip_deflection_m.unwrap());
        let tol = shear + (m.beam.width_m / l).powi(2);
        check(
            &format!("{name} cantilever: tip deflection vs PL^3/3EI + PL/GA"),
            meas.case.tip_deflection_m,
            t.expected.tip_deflection_m,
            tol,
        );
        check(
            &format!("{name} cantilever: root sigma11 top"),
            meas.case.root_sigma11_top_pa,
            t.expected.root_sigma11_top_pa,
            tol,
        );
        check(
            &format!("{name} cantilever: root sigma11 bottom"),
            meas.case.root_sigma11_bottom_pa,
            t.expected.root_sigma11_bottom_pa,
            tol,
        );
    }
}

#[test]
fn four_point_against_beam_theory() {
    for (bond, name) in [(PARALLEL, "parallel"), (CENTRAL, "central")] {
        // Loads at columns 14 and 28, curvature read between columns 18 and 24, sigma11 at 21.
        let m = model(bond, 43, 4, 4, "case=\"four-point\"\ntotal_force_n=1e-2");
        let (_, meas, t) = solve(&m);
        let d = m.lattice.spacing_m;
        assert_eq!(m.case_groups.curvature_columns, Some([18, 24]));
        check(
            &format!("{name} four-point: curvature vs M / EI_d"),
            meas.case.curvature_per_m,
            t.expected.curvature_per_m,
            saint_venant_decay(4.0 * d, &m),
        );
        let mid = saint_venant_decay(7.0 * d, &m);
        check(
            &format!("{name} four-point: midspan sigma11 bottom"),
            Some(meas.sigma11_bottom_pa),
            t.sigma11_bottom_pa,
            mid,
        );
        check(
            &format!("{name} four-point: midspan sigma11 top"),
            Some(meas.sigma11_top_pa),
            t.sigma11_top_pa,
            mid,
        );
        check(
            &format!("{name} four-point: midspan deflection"),
            Some(meas.deflection_m),
            t.deflection_m,
            DEFLECTION_BOUND,
        );
    }
}

#[test]
fn eccentric_against_torsion_and_bending() {
    for (bond, name) in [(PARALLEL, "parallel"), (CENTRAL, "central")] {
        let m = model(
            bond,
            41,
            5,
            4,
            "case=\"eccentric\"\noffset_m=0.001\ntotal_force_n=1e-2",
        );
        let (_, meas, t) = solve(&m);
        // The end sections are held against twist only by their bottom row's supports (they
        // rack) and the load is a point, not a shear flow: an end zone of about a width b at the
        // support and at the load, over which the twist rate is taken to differ from (T/2) / GJ_d
        // by at most a quarter of itself: 2 b / 4 over the half span (an estimate, not a
        // derived bound; measured 0.4 % parallel, 2.9 % central on 41 x 5 x 4).
        let tol = 0.5 * m.beam.width_m / (0.5 * m.beam.span_m);
        check(
            &format!("{name} eccentric: midspan twist vs (T/2) a / GJ_d"),
            meas.case.twist_angle_rad,
            t.expected.twist_angle_rad,
            tol,
        );
        check(
            &format!("{name} eccentric: midspan deflection vs discrete beam"),
            Some(meas.deflection_m),
            t.deflection_m,
            DEFLECTION_BOUND,
        );
    }
}

#[test]
fn reductions_only_where_exact() {
    // Four-point: both mirrors (or the plane row) hold and the reduced answer is the full one.
    // Eccentric: the midspan mirror only. Cantilever, axial pull, torsion: nothing.
    let cases = [
        ("case=\"four-point\"\ntotal_force_n=1e-2", 2usize),
        ("case=\"eccentric\"\noffset_m=0.0005\ntotal_force_n=1e-2", 1),
        ("case=\"cantilever\"\ntotal_force_n=1e-2", 0),
        ("case=\"axial-pull\"\ntotal_force_n=1e-2", 0),
        ("case=\"torsion\"\ntorque_nm=1e-5", 0),
    ];
    for bond in [PARALLEL, CENTRAL] {
        for (load, planes) in cases {
            let m = model(bond, 21, 3, 4, load);
            let red = Reduction::analyse(&m);
            println!("{load:?}: {:?} / {:?}", red.planes, red.notes);
            assert_eq!(red.planes.len(), planes, "{load}: {:?}", red.planes);
            if planes > 0 {
                let full = implicit::solve_with(&m, false).unwrap();
                let reduced = implicit::solve_with(&m, true).unwrap();
                let scale = full
                    .displacement_m
                    .iter()
                    .flatten()
                    .fold(0.0f64, |a, x| a.max(x.abs()));
                for (a, b) in full.displacement_m.iter().zip(&reduced.displacement_m) {
                    for k in 0..3 {
                        assert!((a[k] - b[k]).abs() <= 1e-9 * scale, "{load}");
                    }
                }
            }
        }
    }
}

#[test]
fn scene_keys_are_checked() {
    let bad = [
        ("case=\"shear\"\ntotal_force_n=0.1", "load.case"),
        (
            "case=\"eccentric\"\noffset_m=0.0003\ntotal_force_n=0.1",
            "load.offset_m",
        ),
        ("case=\"eccentric\"\ntotal_force_n=0.1", "load.offset_m"),
        ("offset_m=0.0005\ntotal_force_n=0.1", "load.offset_m"),
        (
            "case=\"four-point\"\nload_spacing_m=0.00125\ntotal_force_n=0.1",
            "load.load_spacing_m",
        ),
        (
            "case=\"torsion\"\ntotal_force_n=0.1\ntorque_nm=1e-4",
            "load.total_force_n",
        ),
        ("case=\"torsion\"", "load.torque_nm"),
        ("case=\"torsion\"\ntorque_nm=0.0", "load.torque_nm"),
        (
            "case=\"cantilever\"\ntorque_nm=1e-4\ntotal_force_n=0.1",
            "load.torque_nm",
        ),
    ];
    for (load, field) in bad {
        let text = format!(
            "[lattice]\nnx=21\nny=3\nnz=3\nspacing_m=0.0005\n[material]\nyoungs_modulus_pa=1e8\n\
             [bond]\n{PARALLEL}\n[load]\n{load}\n"
        );
        let e = Scene::from_toml(&text, "bad").unwrap_err().to_string();
        assert!(e.contains(field), "{load}: {e}");
    }
    // A four-point spacing of k d with nx - 1 - k even is accepted and puts the loads there.
    let m = model(
        PARALLEL,
        21,
        3,
        3,
        "case=\"four-point\"\nload_spacing_m=0.004\ntotal_force_n=0.1",
    );
    let cols: std::collections::BTreeSet<usize> = m
        .groups
        .load
        .iter()
        .map(|&p| m.particles[p].grid[0])
        .collect();
    assert_eq!(cols.into_iter().collect::<Vec<_>>(), vec![6, 14]);
}

#[test]
fn every_case_loads_sum_as_documented() {
    let total = |m: &Model| -> [f64; 3] {
        let mut s = [0.0; 3];
        for (_, f) in &m.loads {
            for k in 0..3 {
                s[k] += f[k];
            }
        }
        s
    };
    let m = model(PARALLEL, 21, 3, 4, "case=\"axial-pull\"\ntotal_force_n=0.1");
    assert!((total(&m)[0] - 0.1).abs() < 1e-15);
    let m = model(PARALLEL, 21, 3, 4, "case=\"cantilever\"\ntotal_force_n=0.1");
    assert!((total(&m)[2] + 0.1).abs() < 1e-15);
    // The couple: no net force, moment T about the tip section's centre.
    let m = model(PARALLEL, 21, 3, 4, "case=\"torsion\"\ntorque_nm=2e-4");
    let s = total(&m);
    assert!(s.iter().all(|c| c.abs() < 1e-15), "{s:?}");
    let (yc, zc) = (1.5 * 0.0005, 2.0 * 0.0005);
    let t: f64 = m
        .loads
        .iter()
        .map(|&(p, f)| {
            let x = m.particles[p].position_m;
            (x[1] - yc) * f[2] - (x[2] - zc) * f[1]
        })
        .sum();
    assert!((t - 2e-4).abs() < 1e-15, "{t:e}");
}

#[test]
fn displacement_gradients_reproduce_the_measures() {
    // m = sum g . u for every displacement-linear case measure (the adjoint bound's gradient,
    // `measure::loadcase::displacement_gradient`, against the measure's own formula); the
    // bond-force-linear ones (root sigma11, torque) have none, nor the measures a case lacks.
    use bbr_dem::measure::loadcase::displacement_gradient;
    use bbr_dem::measure::Measure;
    let loads = [
        "case=\"four-point\"\ntotal_force_n=1e-2",
        "case=\"eccentric\"\noffset_m=0.0005\ntotal_force_n=1e-2",
        "case=\"cantilever\"\ntotal_force_n=1e-2",
        "case=\"axial-pull\"\ntotal_force_n=1e-2",
        "case=\"torsion\"\ntorque_nm=1e-5",
    ];
    for bond in [PARALLEL, CENTRAL] {
        for load in loads {
            let m = model(bond, 21, 3, 4, load);
            let r = implicit::solve(&m).unwrap();
            let meas = Measures::of(&m, &r);
            for k in Measure::CASE {
                let value = k.of_case(&meas.case);
                match displacement_gradient(&m, k) {
                    Some(g) => {
                        let v =
                            value.unwrap_or_else(|| panic!("{load}: {k} has a gradient, no value"));
                        let dot: f64 = g
                            .iter()
                            .zip(&r.displacement_m)
                            .map(|(a, b)| a[0] * b[0] + a[1] * b[1] + a[2] * b[2])
                            .sum();
                        assert!(
                            (dot - v).abs() <= 1e-12 * v.abs(),
                            "{load} {k}: {dot:e} vs {v:e}"
                        );
                    }
                    None => assert!(
                        matches!(
                            k,
                            Measure::RootSigma11Bottom | Measure::RootSigma11Top | Measure::Torque
                        ) || value.is_none(),
                        "{load}: {k} has a value and no gradient"
                    ),
                }
            }
        }
    }
}

#[test]
fn the_quick_suite_holds_one_case_per_load_case() {
    // compare/quick.toml: every load case other than three-point has a case (the eccentric
    // one two: the 21-ball beam and ESyS's short one), with the case measures' names accepted
    // as tolerance keys.
    use bbr_dem::crosscheck::suite::Suite;
    use bbr_dem::measure::Measure;
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut suite = Suite::load(&root.join("compare/quick.toml")).unwrap();
    suite.cases.retain(|c| {
        !bbr_dem::crosscheck::case_model(c)
            .unwrap()
            .load_case
            .is_three_point()
    });
    let mut kinds: Vec<std::mem::Discriminant<_>> = Vec::new();
    for c in &suite.cases {
        let k = std::mem::discriminant(&bbr_dem::crosscheck::case_model(c).unwrap().load_case);
        if !kinds.contains(&k) {
            kinds.push(k);
        }
    }
    assert_eq!((kinds.len(), suite.cases.len()), (5, 6));
    let torsion = suite
        .cases
        .iter()
        .find(|c| c.id == "torsion_parallel_full")
        .unwrap();
    assert_eq!(torsion.tolerance.get(&Measure::Torque), Some(&1e-6));
    for c in &suite.cases {
        let m = bbr_dem::crosscheck::case_model(c).unwrap();
        assert!(!m.load_case.is_three_point(), "{}", c.id);
    }
}

#[test]
fn a_load_scale_scales_the_couple_and_its_theory() {
    // Linear regime: the torsion beam at 1e-3 of its couple twists 1e-3 as far, and its theory
    // (which reads the torque from the case) follows.
    let m = model(PARALLEL, 21, 3, 3, "case=\"torsion\"\ntorque_nm=1e-5");
    let s = m.with_load_scale(1e-3);
    let (t, ts) = (CaseTheory::of(&m).unwrap(), CaseTheory::of(&s).unwrap());
    let (a, b) = (
        t.expected.twist_angle_rad.unwrap(),
        ts.expected.twist_angle_rad.unwrap(),
    );
    assert!((b / a - 1e-3).abs() < 1e-15, "{a:e} {b:e}");
    let (_, meas, _) = solve(&s);
    check(
        "scaled torsion: torque vs scaled couple",
        meas.case.torque_nm,
        Some(1e-8),
        1e-9,
    );
}

#[test]
fn the_reports_summary_shows_a_load_cases_own_measures_against_the_reference() {
    // A suite of the axial pull on native-newton and native-explicit: the summary of report.md
    // has the case's elongation and strains, each engine's against native-newton's, and none
    // of the measures the case does not define.
    use bbr_dem::crosscheck::{self, suite::Suite, CrosscheckOptions};
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("compare");
    let text = "name = \"pull\"\n[[case]]\nid = \"pull\"\nscene = \"scenes/cases/axial_pull_central.toml\"\n\
                engines = [\"native-newton\", \"native-explicit\"]\nregime = \"full\"\n";
    let suite = Suite::from_toml(text, "pull.toml", &root).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("r");
    let opts = CrosscheckOptions {
        out: out.clone(),
        final_out: out.clone(),
        jobs: 1,
        shard: None,
        keep: false,
        progress: false,
    };
    let rep = crosscheck::run_suite(&suite, &opts).unwrap();
    assert!(rep.passed);
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    let summary = &md[..md.find("| engine | model run").unwrap_or(md.len())];
    for name in [
        "elongation_m",
        "axial_strain_m_per_m",
        "lateral_strain_m_per_m",
    ] {
        let row = summary
            .lines()
            .find(|l| l.starts_with(&format!("| {name} |")))
            .unwrap_or_else(|| panic!("no {name} row in the summary:\n{summary}"));
        // The row after it: native-newton is the reference, native-explicit a signed difference.
        let next = summary.lines().skip_while(|l| *l != row).nth(1).unwrap();
        let cells: Vec<&str> = next.split('|').map(str::trim).collect();
        assert_eq!(cells[2], "reference", "{next}");
        let d: f64 = cells[3].parse().unwrap_or_else(|_| panic!("{next}"));
        // native-explicit stops at 1e-8 on this hyperelastic lattice: far inside 1e-6.
        assert!(d.abs() < 1e-6, "{next}");
    }
    for absent in ["tip_deflection_m", "twist_angle_rad", "torque_nm"] {
        assert!(!summary.contains(absent), "{absent}:\n{summary}");
    }
}

/// The case profile the report plots (`measure::loadcase::CaseProfile`): the section rotation
/// along a torsion beam rises by T / GJ_d per metre in the interior (the discrete Saint-Venant
/// value), and the axial displacement along a pulled beam by P / EA_d; the bending cases have
/// none.
#[test]
fn the_plotted_profiles_follow_the_periodic_column() {
    use bbr_dem::measure::loadcase::CaseProfile;
    let slope = |p: &CaseProfile, a: usize, b: usize| {
        (p.points[b].1 - p.points[a].1) / (p.points[b].0 - p.points[a].0)
    };
    let (nx, ny, nz) = (41, 4, 4);
    let interior = |m: &Model| saint_venant_decay(10.0 * m.lattice.spacing_m, m);
    let m = model(PARALLEL, nx, ny, nz, "case=\"torsion\"\ntorque_nm=1e-4");
    let r = implicit::solve(&m).unwrap();
    let p = CaseProfile::of(&m, &r.displacement_m).unwrap();
    assert_eq!(p.points.len(), nx);
    assert!(p.quantity.contains("rotation about x"), "{}", p.quantity);
    let gj = periodic_column(&m, Imposed::Twist).stiffness;
    check(
        "torsion profile: interior slope vs T / GJ_d",
        Some(slope(&p, 10, 30)),
        Some(1e-4 / gj),
        interior(&m),
    );
    let m = model(
        CENTRAL,
        nx,
        ny,
        nz,
        "case=\"axial-pull\"\ntotal_force_n=0.01",
    );
    let r = implicit::solve(&m).unwrap();
    let p = CaseProfile::of(&m, &r.displacement_m).unwrap();
    assert!(p.quantity.contains("axial displacement"), "{}", p.quantity);
    let ea = periodic_column(&m, Imposed::Axial).stiffness;
    check(
        "axial pull profile: interior slope vs P / EA_d",
        Some(slope(&p, 10, 30)),
        Some(0.01 / ea),
        interior(&m),
    );
    for case in [
        "case=\"four-point\"\ntotal_force_n=0.01",
        "case=\"cantilever\"\ntotal_force_n=0.01",
    ] {
        let m = model(PARALLEL, 21, 3, 3, case);
        let r = implicit::solve(&m).unwrap();
        assert!(CaseProfile::of(&m, &r.displacement_m).is_none(), "{case}");
    }
}

/// The periodic column's GJ_d of the parallel bond against a hand bound: the section turning
/// rigidly (u_y = -phi x z', u_z = phi x y', theta_x = phi x, no warping, no other rotation)
/// twists each axial bond by phi d and shears it by phi d r (r its distance from the axis),
/// and strains no bond within a section, so its energy per length gives
///   GJ_rigid = d sum over a column's axial bonds of (KT + KS r^2);
/// the true field (warping and ball rotations free) has less energy: GJ_d <= GJ_rigid, with
/// equality where nothing can relax (one chain of balls: GJ_d = d KT).
#[test]
fn the_parallel_bonds_gj_is_under_the_rigid_section_bound() {
    for (ny, nz) in [(1, 1), (2, 2), (3, 3), (4, 6), (5, 3), (9, 2)] {
        // The periodic column reads the bonds alone, not the load.
        let m = model(
            PARALLEL,
            9,
            ny,
            nz,
            "case=\"axial-pull\"\ntotal_force_n=0.01",
        );
        let gj = periodic_column(&m, Imposed::Twist).stiffness;
        let d = m.lattice.spacing_m;
        let c = 3;
        let mut rigid = 0.0;
        for b in &m.bonds {
            let (pi, pj) = (&m.particles[b.i], &m.particles[b.j]);
            if b.kind == BondKind::Axis && pi.grid[0] == c && pj.grid[0] == c + 1 {
                let y = bbr_dem::model::loadcase::row_offset_m(pi.grid[1], ny, d);
                let z = bbr_dem::model::loadcase::layer_offset_m(pi.grid[2], nz, d);
                let s = &b.stiffness;
                rigid += d * (s.kt_nm_per_rad + s.ks_n_per_m * (y * y + z * z));
            }
        }
        let ratio = gj / rigid;
        println!("{ny} x {nz}: GJ_d {gj:.6e} rigid-section bound {rigid:.6e} ratio {ratio:.6}");
        if ny * nz == 1 {
            assert!((ratio - 1.0).abs() < 1e-9, "{ny} x {nz}: {ratio}");
        } else {
            // Strictly under: the balls' rotations about y and z take the axial bonds' shear
            // (turning with it, they leave the bond unsheared) and pass it to the section's own
            // bonds' twisting springs (measured 0.07-0.41 of the bound).
            assert!(ratio < 1.0 - 1e-3 && ratio > 0.0, "{ny} x {nz}: {ratio}");
        }
    }
}
