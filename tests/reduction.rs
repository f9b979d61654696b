//! "Model only what a scene needs": every reduction gives the full model's answer.

use bbr_dem::bond::BondStiffness;
use bbr_dem::model::{BondModel, Model};
use bbr_dem::scene::Scene;
use bbr_dem::solver::implicit;

fn model(bond: &str, nx: usize, ny: usize, nz: usize) -> Model {
    let s = Scene::from_toml(
        &format!(
            "[lattice]\nnx={nx}\nny={ny}\nnz={nz}\nspacing_m=0.0005\n[material]\nyoungs_modulus_pa=2e8\n\
             [bond]\n{bond}\n[load]\ntotal_force_n=0.5\n"
        ),
        "t",
    )
    .unwrap();
    Model::from_scene(&s).unwrap()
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
    assert_eq!(reduced.info["reduction"]["representatives"], 15 * 4);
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
    assert_eq!(
        r.info["reduction"]["planes"].as_array().map(|a| a.len()),
        Some(0)
    );
    let notes = r.info["reduction"]["notes"].to_string();
    assert!(notes.contains("stiffness"), "{notes}");
}
