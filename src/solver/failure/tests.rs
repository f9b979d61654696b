//! Tests of the failure path against closed forms: two balls breaking in tension, shear and
//! bending, the energy balance of a beam loaded past its peak, and the neighbour search that
//! runs only where a bond can break.

use super::*;
use crate::model::lattice::BondKind;
use crate::model::spec::{LoadControl, LoadHistory, ParallelRadius, Scene, Strength};
use crate::model::stiffness::{self, parallel_bond, parallel_bond_model_parts, BondParts};
use crate::model::Bond;

const E: f64 = 1e8;
const ALPHA: f64 = 1.0;
const D: f64 = 5e-4;

fn parts() -> BondParts {
    parallel_bond_model_parts(E, ALPHA, D / 2.0, D / 2.0, ParallelRadius::BallRadius, 0.75)
}

/// Ball 0 held in all six DOFs, ball 1 at 2R from it along `dir`, pulled in -z by a force that
/// rises at `rate` (N/s) to `total` (N).
fn two_balls(
    dir: [f64; 3],
    hold_rotation: bool,
    strength: Strength,
    rate: f64,
    total: f64,
) -> Model {
    let scene = Scene::from_toml(
        &format!(
            "[lattice]\nnx = 3\nny = 1\nnz = 1\nspacing_m = {D}\n[material]\nyoungs_modulus_pa = {E}\n\
             density_kg_m3 = 1000.0\n[bond]\nmodel = \"parallel-bond\"\nalpha = {ALPHA}\n[load]\ntotal_force_n = 1.0\n"
        ),
        "two-balls",
    )
    .unwrap();
    let mut m = Model::from_scene(&scene).unwrap();
    let p0 = m.particles[0];
    let mut p1 = p0;
    p1.position_m = std::array::from_fn(|a| p0.position_m[a] + D * dir[a]);
    m.particles = vec![p0, p1];
    m.bonds = vec![Bond {
        i: 0,
        j: 1,
        kind: BondKind::Axis,
        stiffness: parts().total(),
        rest_length_m: D,
    }];
    let h = hold_rotation;
    m.fixed = vec![[true; 6], [false, false, false, h, h, h]];
    m.loads = Vec::new();
    m.total_load_n = total;
    m.groups.load = vec![1];
    m.groups.deflection = vec![1];
    m.groups.supports = vec![0];
    m.groups.section = Vec::new();
    m.groups.pins = Vec::new();
    m.modulus_factor = vec![1.0, 1.0];
    m.strength = Some(strength);
    m.history = Some(LoadHistory {
        control: LoadControl::Force { rate_n_per_s: rate },
        final_displacement_m: None,
        steps: Some(2_000_000),
    });
    m
}

fn quiet() -> SettingMap {
    SettingMap::default()
}

fn ctl() -> crate::solver::Control {
    crate::solver::Control::default()
}

/// Runs the two balls with the force reaching `f_break` after about `ramp_steps` steps; returns
/// the run and the load increment of one step (N).
fn ramp_to_break(
    dir: [f64; 3],
    hold_rotation: bool,
    strength: Strength,
    f_break: f64,
) -> (FailureRun, f64) {
    let fs = FailureSettings::from_settings(&quiet()).unwrap();
    let probe = two_balls(dir, hold_rotation, strength, 1.0, 1.5 * f_break);
    let dt = explicit::plan(&probe, &fs.base).unwrap().dt_s;
    let ramp_steps = 20_000.0;
    let rate = f_break / (ramp_steps * dt);
    let m = two_balls(dir, hold_rotation, strength, rate, 1.5 * f_break);
    (run(&m, &fs, &ctl()).unwrap(), rate * dt)
}

/// The part broke at the first step its force (or stress) passed the strength, so by less than
/// what one step adds at most (`value_inc` is the mean increment; the damped vibration of the
/// ramp makes single steps up to about twice it: measured 1.4 and 1.9), and the applied
/// load then is the closed-form breaking load within one step's increment plus 0.1 % (the
/// quasi-static lag of the bond force behind the ramp under local damping).
fn assert_broke_at(b: &BreakEvent, f_break: f64, inc: f64, value_inc: f64) {
    assert!(
        b.value >= b.strength && b.value - b.strength <= 2.5 * value_inc,
        "value {} vs strength {} (one step adds {value_inc})",
        b.value,
        b.strength
    );
    assert!(
        (b.load_n - f_break).abs() <= inc + 1e-3 * f_break,
        "broke at {} N, closed form {f_break} N, one step adds {inc} N",
        b.load_n
    );
}

fn first(run: &FailureRun) -> BreakEvent {
    *run.breaks.first().expect("a part broke")
}

#[test]
fn a_contact_bond_breaks_in_tension_at_its_strength() {
    // Bond along -z: the downward pull is pure tension, shared by the contact bond and the
    // parallel bond in proportion to their normal stiffness (springs in parallel).
    let p = parts();
    let s_n = 0.02;
    let f_break = s_n * (p.contact.kn_n_per_m + p.parallel.kn_n_per_m) / p.contact.kn_n_per_m;
    let strength = Strength {
        contact_normal_n: Some(s_n),
        ..Default::default()
    };
    let (r, inc) = ramp_to_break([0.0, 0.0, -1.0], false, strength, f_break);
    let b = first(&r);
    assert_eq!(
        (b.part, b.mode),
        (strength::Part::ContactBond, strength::Mode::Tension)
    );
    let share = p.contact.kn_n_per_m / (p.contact.kn_n_per_m + p.parallel.kn_n_per_m);
    assert_broke_at(&b, f_break, inc, share * inc);
    // The parallel bond still holds the ball: one break only.
    assert_eq!(r.breaks.len(), 1);
}

#[test]
fn a_contact_bond_breaks_in_shear_at_its_strength() {
    // Bond along x, ball 1 held against rotation: the load is a pure shear force, shared by
    // the two parts in proportion to their shear stiffness.
    let p = parts();
    let s_s = 0.01;
    let f_break = s_s * (p.contact.ks_n_per_m + p.parallel.ks_n_per_m) / p.contact.ks_n_per_m;
    let strength = Strength {
        contact_shear_n: Some(s_s),
        ..Default::default()
    };
    let (r, inc) = ramp_to_break([1.0, 0.0, 0.0], true, strength, f_break);
    let b = first(&r);
    assert_eq!(
        (b.part, b.mode),
        (strength::Part::ContactBond, strength::Mode::Shear)
    );
    let share = p.contact.ks_n_per_m / (p.contact.ks_n_per_m + p.parallel.ks_n_per_m);
    assert_broke_at(&b, f_break, inc, share * inc);
}

#[test]
fn a_parallel_bond_breaks_in_bending_at_its_strength() {
    // Cantilever: ball 1 free to rotate, loaded at its centre a distance R from the contact, so
    // the bond carries M_b = R F and sigma = M_b Rbar / I (Potyondy and Cundall): it breaks at
    // F = sigma_c I / (R Rbar).
    let g = parallel_bond(
        E * ALPHA / (1.0 + ALPHA),
        D / 2.0,
        D / 2.0,
        ParallelRadius::BallRadius,
        0.75,
    );
    let sigma_c = 2e5;
    let f_break = sigma_c * g.inertia_m4 / (D / 2.0 * g.radius_m);
    let strength = Strength {
        parallel_normal_pa: Some(sigma_c),
        ..Default::default()
    };
    let (r, inc) = ramp_to_break([1.0, 0.0, 0.0], false, strength, f_break);
    let b = first(&r);
    assert_eq!(
        (b.part, b.mode),
        (strength::Part::ParallelBond, strength::Mode::Tension)
    );
    // One step's load increment raises the peripheral stress by sigma_c inc / F_break.
    assert_broke_at(&b, f_break, inc, sigma_c * inc / f_break);
}

#[test]
fn the_neighbour_search_makes_a_contact_that_carries_the_load() {
    // Ball 1 starts unbonded, a 5 % gap above ball 0, and is pushed down onto it: the search
    // finds the pair, the contact (Eq. 4's kn) carries the load in compression, and the ball
    // settles at gap + F / kn below its start.
    let f = 0.01;
    let strength = Strength {
        contact_normal_n: Some(1.0),
        friction: 0.5,
        ..Default::default()
    };
    let r = D / 2.0;
    let gap = 0.05 * D;
    let mut m = two_balls([0.0, 0.0, 1.0 + gap / D], true, strength, 1.0, f);
    m.bonds.clear();
    m.fixed[1] = [true, true, false, true, true, true];
    // No bond bounds the step: give one (about 0.1 of the contact's critical step).
    let mut o = quiet();
    o.insert("dt".into(), "2e-7".into());
    let fs = FailureSettings::from_settings(&o).unwrap();
    m.history = Some(LoadHistory {
        control: LoadControl::Force {
            rate_n_per_s: f / 2e-3,
        },
        final_displacement_m: Some(10.0 * gap),
        steps: Some(2_000_000),
    });
    let run = run(&m, &fs, &ctl()).unwrap();
    assert_eq!(run.search.contacts_made, 1);
    assert!(run.stop.starts_with("static"), "{}", run.stop);
    let (ec, _) = stiffness::split_modulus(E, ALPHA);
    let kn = stiffness::contact_bond_stiffness(ec, r, r);
    let uz = run.result.displacement_m[1][2];
    let want = -(gap + f / kn);
    assert!((uz / want - 1.0).abs() < 1e-3, "uz {uz} vs {want}");
}

fn small_beam(strength: &str, control: &str) -> Model {
    let scene = Scene::from_toml(
        &format!(
            "[lattice]\nnx = 16\nny = 2\nnz = 3\nspacing_m = {D}\n[material]\nyoungs_modulus_pa = {E}\n\
             density_kg_m3 = 1000.0\n[bond]\nmodel = \"parallel-bond\"\nalpha = {ALPHA}\n[load]\n{control}\n{strength}"
        ),
        "small-beam",
    )
    .unwrap();
    Model::from_scene(&scene).unwrap()
}

const BREAKABLE: &str = "[strength]\ncontact_normal_n = 0.02\ncontact_shear_n = 0.02\n\
                         parallel_normal_pa = 3e5\nparallel_shear_pa = 3e5\nfriction = 0.5\n";
const DRIVEN: &str =
    "control = \"displacement\"\nrate_m_per_s = 0.05\nfinal_displacement_m = 1.5e-4";

#[test]
fn the_work_of_the_load_is_stored_kinetic_and_dissipated_energy() {
    // Driven past the peak: bonds break, slip and damping dissipate. Tolerance: 1 % of the work
    // (the trapezoidal work and the sudden energy changes at breaks are O(dt); measured 7e-4).
    let m = small_beam(BREAKABLE, DRIVEN);
    let fs = FailureSettings::from_settings(&quiet()).unwrap();
    let r = run(&m, &fs, &ctl()).unwrap();
    assert!(r.breaks.len() >= 3, "only {} parts broke", r.breaks.len());
    let e = r.energy;
    assert!(
        e.work_of_load_j > 0.0 && e.dissipated_breakage_j > 0.0 && e.dissipated_damping_j > 0.0
    );
    let gap = e.work_of_load_j - e.stored_j - e.kinetic_j - e.dissipated_j;
    assert!(
        gap.abs() <= 0.01 * e.work_of_load_j,
        "work {:e} J vs stored {:e} + kinetic {:e} + dissipated {:e} J",
        e.work_of_load_j,
        e.stored_j,
        e.kinetic_j,
        e.dissipated_j
    );
    // The load rose to a peak and fell after it.
    let last = r.curve.last().unwrap();
    assert!(r.peak.load_n > 0.0 && last.load_n < r.peak.load_n);
}

#[test]
fn the_neighbour_search_runs_only_where_a_bond_can_break() {
    let fs = FailureSettings::from_settings(&quiet()).unwrap();
    let intact = small_beam("", DRIVEN);
    let r = run(&intact, &fs, &ctl()).unwrap();
    assert_eq!(r.search.searches, 0);
    assert_eq!(r.result.info["neighbour_searches"], 0);
    let breakable = small_beam(BREAKABLE, DRIVEN);
    let r = run(&breakable, &fs, &ctl()).unwrap();
    assert!(r.search.searches >= 1);
    // A static intact scene never enters this path: the fast path reports no search at all.
    let plain = small_beam("", "total_force_n = 0.01");
    assert!(!applies(&plain));
    let mut o = quiet();
    o.insert("tolerance".into(), "1e-4".into());
    let s = explicit::Settings::from_settings(&o, explicit::NAME).unwrap();
    let r = explicit::solve(&plain, &s, &ctl()).unwrap();
    assert!(!r.info.contains_key("neighbour_searches"));
}

#[test]
fn bad_strength_input_names_the_field() {
    let bad = [
        (
            "[strength]\ncontact_normal_n = -1.0\nfriction = 0.5\n",
            "strength.contact_normal_n",
        ),
        (
            "[strength]\ncontact_normal_n = 1.0\nfriction = -0.1\n",
            "strength.friction",
        ),
        ("[strength]\ncontact_normal_n = 1.0\n", "strength.friction"),
        (
            "[strength]\nparallel_shear_pa = nan\nfriction = 0.5\n",
            "strength.parallel_shear_pa",
        ),
    ];
    for (text, field) in bad {
        let toml = format!(
            "[lattice]\nnx = 6\nny = 2\nnz = 2\nspacing_m = {D}\n[material]\nyoungs_modulus_pa = {E}\n\
             [bond]\nmodel = \"parallel-bond\"\nalpha = 1.0\n[load]\ntotal_force_n = 0.1\n{text}"
        );
        let err = Scene::from_toml(&toml, "bad").unwrap_err();
        assert_eq!(err.field(), Some(field), "{text}: {err}");
    }
    let central = format!(
        "[lattice]\nnx = 6\nny = 2\nnz = 2\nspacing_m = {D}\n[material]\nyoungs_modulus_pa = {E}\n\
         [bond]\nmodel = \"central\"\n[load]\ntotal_force_n = 0.1\n[strength]\ncontact_shear_n = 1.0\n"
    );
    let err = Scene::from_toml(&central, "bad").unwrap_err();
    assert_eq!(err.field(), Some("strength.contact_shear_n"), "{err}");
    let loads = [
        (
            "control = \"displacement\"\ntotal_force_n = 1.0\nrate_m_per_s = 0.1\nsteps = 10",
            "load.total_force_n",
        ),
        (
            "control = \"displacement\"\nrate_m_per_s = 0.1",
            "load.final_displacement_m",
        ),
        ("control = \"pull\"\ntotal_force_n = 1.0", "load.control"),
        (
            "total_force_n = 1.0\nrate_n_per_s = -3.0\nsteps = 10",
            "load.rate_n_per_s",
        ),
    ];
    for (text, field) in loads {
        let toml = format!(
            "[lattice]\nnx = 6\nny = 2\nnz = 2\nspacing_m = {D}\n[material]\nyoungs_modulus_pa = {E}\n\
             [bond]\nmodel = \"parallel-bond\"\nalpha = 1.0\n[load]\n{text}\n"
        );
        let err = Scene::from_toml(&toml, "bad").unwrap_err();
        assert_eq!(err.field(), Some(field), "{text}: {err}");
    }
}

#[test]
fn engines_other_than_native_explicit_refuse_a_failure_scene() {
    let m = small_beam(BREAKABLE, DRIVEN);
    for name in ["native-implicit", "yade", "liggghts"] {
        let e = crate::engine::by_name(name).unwrap();
        let err =
            crate::engine::run(e.as_ref(), &m, &crate::engine::RunOptions::default()).unwrap_err();
        assert!(err.to_string().contains("bbr-dem fail"), "{name}: {err}");
    }
}
