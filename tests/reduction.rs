//! "Model only what a scene needs": every reduction gives the full model's answer.

use bbr_dem::model::stiffness::BondStiffness;
use bbr_dem::model::{BondModel, Model};
use bbr_dem::solver::implicit;
use bbr_dem::testkit::Beam;

fn model(bond: &str, nx: usize, ny: usize, nz: usize) -> Model {
    Beam::paper("central", nx, ny, nz)
        .bond_toml(bond)
        .youngs_modulus_pa(2e8)
        .force_n(0.5)
        .file("t")
        .model()
}

fn max_rel(a: &[[f64; 3]], b: &[[f64; 3]]) -> f64 {
    let scale = b.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
    a.iter()
        .flatten()
        .zip(b.iter().flatten())
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
        / scale
}

#[test]
fn central_springs_need_no_rotational_dofs() {
    // The same springs in a 6-DOF model with every rotation held: the answer must not change.
    let central = model("model=\"central\"", 16, 3, 3);
    let mut six = central.clone();
    six.bond_model = BondModel::ParallelBond;
    for b in &mut six.bonds {
        b.stiffness = BondStiffness {
            kn_n_per_m: b.stiffness.kn_n_per_m,
            ..Default::default()
        };
    }
    for f in &mut six.fixed {
        f[3] = true;
        f[4] = true;
        f[5] = true;
    }
    let a = implicit::solve_with(&central, false).unwrap();
    let b = implicit::solve_with(&six, false).unwrap();
    assert_eq!(a.rotation_rad, None);
    assert!(max_rel(&a.displacement_m, &b.displacement_m) < 1e-10);
}

#[test]
fn the_plane_problem_gives_the_full_3d_answer() {
    // 1 row of balls solved, all 5 rows compared; rotations too.
    let m = model("model=\"parallel-bond\"\nalpha=1.0941", 30, 5, 4);
    let reduced = implicit::solve_with(&m, true).unwrap();
    assert_eq!(reduced.reduction.as_ref().unwrap().representatives, 15 * 4);
    let full = implicit::solve_with(&m, false).unwrap();
    assert!(max_rel(&reduced.displacement_m, &full.displacement_m) < 1e-9);
    let (ra, rb) = (reduced.rotation_rad.unwrap(), full.rotation_rad.unwrap());
    assert!(max_rel(&ra, &rb) < 1e-9);
    // The out-of-plane DOFs of the full answer are zero to round-off: the plane problem holds.
    let umax = full
        .displacement_m
        .iter()
        .flatten()
        .fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(full.displacement_m.iter().all(|u| u[1].abs() < 1e-9 * umax));
}

#[test]
fn a_broken_symmetry_falls_back_to_the_full_model() {
    // One stiffer bond off the mid-planes: no mirror holds, the answer is still exact.
    let mut m = model("model=\"parallel-bond\"\nalpha=1.0941", 12, 3, 3);
    m.bonds[5].stiffness = m.bonds[5].stiffness.scaled(3.0);
    let r = implicit::solve(&m).unwrap();
    let reduced = r.reduction.as_ref().unwrap();
    assert!(reduced.planes.is_empty());
    let notes = reduced.notes.join("; ");
    assert!(notes.contains("stiffness"), "{notes}");
}

#[test]
fn the_time_stepping_engines_run_the_plane_problem_row_exactly() {
    // native-explicit on one row (through engine::run) against the exact solve of the whole beam,
    // in the linear regime: the row must carry the beam's answer to the explicit tolerance.
    use bbr_dem::engine::{self, RunOptions};
    use bbr_dem::measure::Measures;
    let m = model("model=\"parallel-bond\"\nalpha=1.0941", 24, 4, 3).with_load_scale(1e-3);
    let exact = implicit::solve_with(&m, false).unwrap();
    let explicit = engine::by_name("native-explicit").unwrap();
    let row = engine::run(explicit.as_ref(), &m, &RunOptions::default()).unwrap();
    let reduced = row.reduction.as_ref().unwrap();
    // One row of 24 x 3 balls stepped, and its bonds: 23 x 3 along x, 24 x 2 along z.
    assert_eq!(reduced.representatives, 24 * 3);
    assert_eq!(reduced.bonds_stepped, Some(23 * 3 + 24 * 2));
    assert_eq!(row.displacement_m.len(), m.particles.len());
    let (a, b) = (Measures::of(&m, &row), Measures::of(&m, &exact));
    // The explicit run stops at residual 1e-7 of the load; its error in the measures is of
    // that order times the beam's condition, well below 1e-5 here (see tests/explicit.rs).
    assert!((a.deflection_m / b.deflection_m - 1.0).abs() < 1e-5);
    assert!((a.sigma11_bottom_pa / b.sigma11_bottom_pa - 1.0).abs() < 1e-5);
    // Every row moves as row 0, and the bonds along y carry nothing.
    for (p, q) in m.particles.iter().zip(&row.displacement_m) {
        let r0 = m
            .particles
            .iter()
            .position(|o| o.grid[0] == p.grid[0] && o.grid[1] == 0 && o.grid[2] == p.grid[2])
            .unwrap();
        assert_eq!(*q, row.displacement_m[r0]);
    }
    for (b, f) in m.bonds.iter().zip(&row.bond_forces) {
        if m.particles[b.i].grid[1] != m.particles[b.j].grid[1] {
            assert_eq!(f.force_on_i_n, [0.0; 3]);
        }
    }
    // --full-model runs every ball.
    let opts = RunOptions {
        full_model: true,
        ..RunOptions::default()
    };
    let full = engine::run(explicit.as_ref(), &m, &opts).unwrap();
    assert!(full.reduction.is_none());
    let c = Measures::of(&m, &full);
    assert!((c.deflection_m / b.deflection_m - 1.0).abs() < 1e-5);
}
