//! The LAMMPS engine without LAMMPS: the scaled units, the data file and the deck written for
//! hand-checkable beams, the parser on the stored output of a real run (tests/fixtures/lammps/),
//! and one fake install (a shell script in place of `lmp`) per failure mode. Needs only /bin/sh.

use bbr_dem::engine::external::lammps_family::{self as family, Plan, Screen, Settings, Types};
use bbr_dem::engine::lammps::{self, Lammps};
use bbr_dem::engine::{self, Engine, RunOptions};
use bbr_dem::error::Error;
use bbr_dem::measure::Measures;
use bbr_dem::model::law;
use bbr_dem::model::spec::Scene;
use bbr_dem::model::Model;
use bbr_dem::result::Stop;
use bbr_dem::testkit::Beam;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/lammps")
}

fn fixture(name: &str) -> String {
    std::fs::read_to_string(fixtures().join(name)).unwrap()
}

/// The beam of the real LAMMPS output kept in tests/fixtures/lammps.
fn tiny() -> Model {
    Model::from_scene(&Scene::load(&fixtures().join("tiny.toml")).unwrap()).unwrap()
}

fn beam(nx: usize, ny: usize, nz: usize) -> Model {
    Beam::paper("central", nx, ny, nz).model()
}

fn opts(pairs: &[(&str, &str)]) -> RunOptions {
    RunOptions {
        settings: pairs
            .iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect(),
        ..Default::default()
    }
}

fn plan(m: &Model, pairs: &[(&str, &str)]) -> Plan {
    Plan::of(m, &Settings::for_engine("lammps", &opts(pairs)).unwrap()).unwrap()
}

/// Section `name` of a data file: its non-empty lines up to the next section.
fn section<'a>(text: &'a str, name: &str) -> Vec<Vec<&'a str>> {
    text.lines()
        .skip_while(|l| l.trim() != name)
        .skip(1)
        .skip_while(|l| l.trim().is_empty())
        .take_while(|l| !l.trim().is_empty())
        .map(|l| l.split_whitespace().collect())
        .collect()
}

/// The number after `key` on the deck line that holds it.
fn after(deck: &str, key: &str) -> f64 {
    let line = deck
        .lines()
        .find(|l| l.contains(key) && !l.trim_start().starts_with('#'))
        .unwrap_or_else(|| panic!("no `{key}` in the deck"));
    let rest = &line[line.find(key).unwrap() + key.len()..];
    rest.split_whitespace().next().unwrap().parse().unwrap()
}

fn is_power_of_two(v: f64) -> bool {
    v > 0.0 && v == 2f64.powi(v.log2().round() as i32)
}

// ---- units, data file, deck ------------------------------------------------------------------

#[test]
fn units_are_powers_of_two_that_put_d_near_1_and_k_near_1e8() {
    for m in [tiny(), beam(7, 2, 3), beam(40, 5, 4)] {
        let u = lammps::units_of(&m).unwrap();
        assert!(is_power_of_two(u.length_m) && is_power_of_two(u.force_n));
        assert!(is_power_of_two(u.mass_kg));
        let d = m.lattice.spacing_m / u.length_m;
        assert!((0.7..1.42).contains(&d), "d = {d}");
        let k_max = m
            .bonds
            .iter()
            .map(|b| b.stiffness.kn_n_per_m)
            .fold(0.0, f64::max);
        // k d / F is within a factor 2^(1/2) of 1e8 (F rounded) and k / (F / L) within 2.
        let k = k_max / u.stiffness_n_per_m();
        assert!((0.5e8..2.0e8).contains(&k), "k = {k}");
        let mass = m.particles[0].mass_kg / u.mass_kg;
        assert!((0.7..1.42).contains(&mass), "mass {mass}");
        assert_eq!(u.time_s(), (u.mass_kg * u.length_m / u.force_n).sqrt());
    }
}

#[test]
fn data_file_reads_back_to_the_model_bit_for_bit_in_si() {
    let m = beam(7, 2, 3);
    let u = lammps::units_of(&m).unwrap();
    let types = Types::in_units(&m, u);
    let text = family::data_file(&m, &types);
    let num = |s: &str| s.parse::<f64>().unwrap();
    let masses: Vec<f64> = section(&text, "Masses").iter().map(|w| num(w[1])).collect();
    let coeffs: Vec<(f64, f64)> = section(&text, "Bond Coeffs")
        .iter()
        .map(|w| (num(w[1]), num(w[2])))
        .collect();
    let atoms = section(&text, "Atoms");
    assert_eq!(atoms.len(), m.particles.len());
    for w in atoms {
        let p = &m.particles[w[0].parse::<usize>().unwrap() - 1];
        for a in 0..3 {
            // Scaled by a power of two: exact both ways.
            assert_eq!(
                (num(w[3 + a]) * u.length_m).to_bits(),
                p.position_m[a].to_bits()
            );
        }
        let t: usize = w[2].parse().unwrap();
        assert_eq!((masses[t - 1] * u.mass_kg).to_bits(), p.mass_kg.to_bits());
    }
    let bonds = section(&text, "Bonds");
    assert_eq!(bonds.len(), m.bonds.len());
    for (w, b) in bonds.iter().zip(&m.bonds) {
        let (kk, r0) = coeffs[w[1].parse::<usize>().unwrap() - 1];
        // bond_style harmonic: E = K (r - r0)^2, so the spring is 2 K.
        let k = 2.0 * kk * u.stiffness_n_per_m();
        assert_eq!(k.to_bits(), b.stiffness.kn_n_per_m.to_bits());
        assert_eq!((r0 * u.length_m).to_bits(), b.rest_length_m.to_bits());
    }
    // The loads: fix addforce values in force units that sum back to the total load exactly.
    let groups = family::groups_file(&types, false);
    let mut total = 0.0;
    for line in groups.lines().filter(|l| l.contains(" addforce ")) {
        let w: Vec<&str> = line.split_whitespace().collect();
        let group = w[1];
        let t: usize = groups
            .lines()
            .find(|l| l.starts_with(&format!("group {group} type")))
            .unwrap()
            .split_whitespace()
            .nth(3)
            .unwrap()
            .parse()
            .unwrap();
        let count = types.atom_type.iter().filter(|&&k| k + 1 == t).count() as f64;
        total += count * num(w[6]) * u.force_n;
    }
    assert!(
        (total + m.total_load_n).abs() <= 1e-15 * m.total_load_n,
        "{total}"
    );
    assert!(!groups.contains("energy yes"));
    assert!(family::groups_file(&types, true).contains("fix_modify load_1 energy yes"));
}

#[test]
fn deck_runs_in_lj_units_with_the_plan_converted() {
    let m = beam(20, 3, 3);
    let u = lammps::units_of(&m).unwrap();
    let types = Types::in_units(&m, u);
    let relax = plan(&m, &[]);
    let text = lammps::deck(&m, &relax, &types).unwrap();
    assert!(!text.contains("{{"), "unfilled placeholder");
    for line in [
        "units           lj",
        "atom_style      bond",
        "bond_style      harmonic",
    ] {
        assert!(text.contains(line), "{line}");
    }
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-15 * b.abs();
    assert!(close(
        after(&text, "timestep") * u.time_s(),
        relax.dt_s.unwrap()
    ));
    let gamma = after(&text, "viscous") * u.mass_kg / u.time_s();
    assert!(close(gamma, relax.gamma_kg_per_s.unwrap()));
    // Ghosts reach past the longest bond, stretch and skin included (LAMMPS warns below
    // 1.5 r0 + skin).
    let r0 = m.bonds.iter().map(|b| b.rest_length_m).fold(0.0, f64::max);
    let skin = after(&text, "neighbor") * u.length_m;
    assert!(after(&text, "comm_modify     cutoff") * u.length_m >= 1.5 * r0 + skin);
    // The residual's denominator |load| in force units.
    assert!(close(after(&text, "fnorm/") * u.force_n, relax.load_norm_n));
    let cg = plan(&m, &[("method", "minimize")]);
    let text = lammps::deck(&m, &cg, &types).unwrap();
    assert!(text.contains("min_style       cg") && text.contains("line quadratic"));
    assert!(close(after(&text, "dmax") * u.length_m, cg.dmax_m.unwrap()));
    // LAMMPS defines the compute thermo_pe itself: a second definition is an error.
    assert!(!text.contains("compute         thermo_pe"));
}

// ---- the parser on a real run's output ---------------------------------------------------------

#[test]
fn real_screen_of_lammps_is_read() {
    let s = Screen::parse(&fixture("tiny.screen.txt"));
    let m = tiny();
    assert_eq!(s.atoms, Some(m.particles.len()));
    assert_eq!(s.bonds, Some(m.bonds.len()));
    assert!(s.version.as_deref().unwrap().contains("29 Sep 2021"));
    assert!(s.errors.is_empty() && s.ended && s.warnings == 0);
    let (stop, step) = s.done.unwrap();
    assert_eq!((stop, step), (Stop::Converged, 500));
    // Every step LAMMPS timed belongs to a chunk.
    assert_eq!(s.loop_steps, step);
    assert!(s.chunks.windows(2).all(|w| w[1].step > w[0].step));
}

#[test]
fn real_dumps_scaled_back_give_the_bond_law_and_equilibrium() {
    let m = tiny();
    let u = lammps::units_of(&m).unwrap();
    let types = Types::in_units(&m, u);
    let x: Vec<[f64; 3]> = family::parse_positions(&fixture("tiny.positions.dump"), &m)
        .unwrap()
        .into_iter()
        .map(|p| p.map(|v| v * u.length_m))
        .collect();
    let forces = family::parse_bond_forces(&fixture("tiny.bonds.dump"), &m, &types, &x).unwrap();
    let fmax = forces
        .iter()
        .map(|f| law::dot(f.force_on_i_n, f.force_on_i_n).sqrt())
        .fold(0.0, f64::max);
    for (b, f) in m.bonds.iter().zip(&forces) {
        // A harmonic spring of the Model's kn on the current length, pulling i toward j in
        // tension: recomputed here from the positions alone.
        let rij = law::sub(x[b.j], x[b.i]);
        let len = law::dot(rij, rij).sqrt();
        let expected = law::scale(rij, b.stiffness.kn_n_per_m * (len - b.rest_length_m) / len);
        for (got, want) in f.force_on_i_n.iter().zip(expected) {
            assert!((got - want).abs() < 1e-9 * fmax);
        }
    }
    // Statics: in SI the bond forces balance the loads on every free DOF.
    let r = law::relative_residual(&m, false, &forces);
    assert!(r < 1e-8, "residual {r}");
}

// ---- runs with fake installs -------------------------------------------------------------------

fn fake(name: &str) -> Lammps {
    Lammps {
        executable: Some(fixtures().join(name)),
        mpirun: None,
    }
}

/// Runs a fake lmp; returns the message and removes the run directory it kept.
fn fake_failure(name: &str, opts: &RunOptions) -> String {
    match fake(name).run(&tiny(), opts).unwrap_err() {
        Error::Engine {
            engine,
            message,
            run_dir: Some(dir),
        } => {
            assert_eq!(engine, "lammps");
            for f in [family::DECK_FILE, family::DATA_FILE, family::GROUPS_FILE] {
                assert!(dir.join(f).is_file(), "{f} kept in {}", dir.display());
            }
            assert!(dir.join(family::SCREEN_FILE).is_file());
            std::fs::remove_dir_all(&dir).unwrap();
            message
        }
        other => panic!("expected an engine error with its run directory, got {other}"),
    }
}

#[test]
fn a_run_reads_back_in_si_and_agrees_with_the_static_solve() {
    let m = tiny();
    let r = fake("fake_lmp_ok.sh")
        .run(&m, &RunOptions::default())
        .unwrap();
    assert_eq!(r.engine, "lammps");
    assert!(r.convergence.converged);
    assert_eq!(r.convergence.steps, Some(500));
    assert!(r.convergence.residual.unwrap() < 1e-8);
    assert!(r.run_dir().is_none());
    // The version the fake's screen prints, and the fake itself, absolute.
    let p = r.provenance.as_ref().unwrap();
    assert!(p.version.contains("29 Sep 2021"), "{p:?}");
    assert_eq!(Path::new(&p.executable), fixtures().join("fake_lmp_ok.sh"));
    // A second method: the geometrically exact static solve (Newton) of the same Model.
    let newton = engine::by_name("native-newton").unwrap();
    let n = engine::run(newton.as_ref(), &m, &RunOptions::default()).unwrap();
    let (a, b) = (Measures::of(&m, &r), Measures::of(&m, &n));
    let rel = |x: f64, y: f64| (x - y).abs() / y.abs();
    assert!(rel(a.deflection_m, b.deflection_m) < 1e-6, "{a:?} {b:?}");
    assert!(rel(a.sigma11_bottom_pa, b.sigma11_bottom_pa) < 1e-6);
    // The history is in metres: its last entry is the deflection of the deflection group.
    let last = r.convergence.history.last().unwrap().1;
    assert!(rel(last, b.deflection_m) < 1e-5, "{last}");
}

#[test]
fn missing_lmp_or_mpirun_says_how_to_install_it() {
    let msg = fake("no-such-lmp")
        .run(&tiny(), &RunOptions::default())
        .unwrap_err()
        .to_string();
    assert!(msg.contains("apt-get install lammps"), "{msg}");
    assert!(msg.contains(lammps::EXECUTABLE_ENV), "{msg}");
    let mpi = Lammps {
        executable: Some(fixtures().join("fake_lmp_ok.sh")),
        mpirun: Some(fixtures().join("no-such-mpirun")),
    };
    let two = RunOptions {
        mpi_ranks: 2,
        ..Default::default()
    };
    let msg = mpi.run(&tiny(), &two).unwrap_err().to_string();
    assert!(msg.contains("apt-get install openmpi-bin"), "{msg}");
}

#[test]
fn a_deck_error_is_quoted() {
    let e = fake_failure("fake_lmp_error.sh", &RunOptions::default());
    assert!(
        e.contains("LAMMPS stopped with \"ERROR: Unknown command: bogus_command 1 2"),
        "{e}"
    );
}

#[test]
fn a_killed_run_says_it_ended_without_an_error_line() {
    let e = fake_failure("fake_lmp_killed.sh", &RunOptions::default());
    assert!(e.contains("no ERROR line") && e.contains("signal"), "{e}");
    assert!(e.contains("Reading data file"), "{e}");
}

#[test]
fn the_time_limit_stops_the_run_and_says_how_far_it_got() {
    let start = Instant::now();
    let limit = RunOptions {
        time_limit_s: 0.5,
        ..Default::default()
    };
    let e = fake_failure("fake_lmp_hang.sh", &limit);
    assert!(
        e.contains("time limit of 0.5 s") && e.contains("step 100"),
        "{e}"
    );
    assert!(start.elapsed() < Duration::from_secs(10));
}

#[test]
fn truncated_output_is_refused() {
    let e = fake_failure("fake_lmp_truncated.sh", &RunOptions::default());
    assert!(e.contains("truncated"), "{e}");
    let e = fake_failure("fake_lmp_short_dump.sh", &RunOptions::default());
    assert!(e.contains("truncated") && e.contains("59 of 60"), "{e}");
}

#[test]
fn a_bond_beyond_the_ghost_cutoff_names_the_lammps_command() {
    let e = fake_failure("fake_lmp_bond_missing.sh", &RunOptions::default());
    assert!(e.contains("Bond atoms 122 134 missing"), "{e}");
    assert!(e.contains("comm_modify cutoff"), "{e}");
}

#[test]
fn a_model_it_cannot_carry_is_refused_naming_the_reason() {
    let parallel = Beam::paper("parallel-bond", 6, 2, 2).model();
    let e = engine::run(&fake("fake_lmp_ok.sh"), &parallel, &RunOptions::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("BPM package") && e.contains("predates"), "{e}");
    // The registry says the same without running anything.
    let caps = engine::capabilities("lammps").unwrap();
    assert!(caps.uses_mpi && caps.external);
    assert_eq!(caps.bond_models, &[bbr_dem::model::BondModel::Central]);
}

#[test]
fn settings_are_checked_before_anything_runs() {
    let e = fake("no-such-lmp")
        .run(&tiny(), &opts(&[("spring", "1")]))
        .unwrap_err();
    assert_eq!(e.field(), Some("spring"));
    assert!(e.to_string().contains("lammps"), "{e}");
    let e = fake("no-such-lmp")
        .run(&tiny(), &opts(&[("dmax_m", "1e-6")]))
        .unwrap_err();
    assert!(e.to_string().contains("method=minimize"), "{e}");
    let zero = RunOptions {
        mpi_ranks: 0,
        ..Default::default()
    };
    assert_eq!(
        fake("fake_lmp_ok.sh")
            .run(&tiny(), &zero)
            .unwrap_err()
            .field(),
        Some("mpi")
    );
}
