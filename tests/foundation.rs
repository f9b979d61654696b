//! The foundation against values derived independently: statics (reactions), symmetry, the
//! homogenised moduli of both lattices, beam theory under refinement, and the refusals.

use bbr_dem::error::Error;
use bbr_dem::measure::{ball_stress, Measures};
use bbr_dem::model::law;
use bbr_dem::model::spec::Scene;
use bbr_dem::model::Model;
use bbr_dem::solver::implicit;
use bbr_dem::testkit::Beam;
use bbr_dem::theory::Theory;
use std::path::Path;

fn scene_file(name: &str) -> Scene {
    Scene::load(
        &Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("compare/scenes")
            .join(name),
    )
    .unwrap()
}

fn beam(bond: &str, nx: usize, ny: usize, nz: usize, spacing_m: f64) -> Model {
    Beam::paper("central", nx, ny, nz)
        .bond_toml(bond)
        .spacing_m(spacing_m)
        .youngs_modulus_pa(2e8)
        .force_n(0.5)
        .model()
}

const PARALLEL: &str = "model=\"parallel-bond\"\nalpha=1.0941";
const CENTRAL: &str = "model=\"central\"";

#[test]
fn paper_scene_is_the_papers_beam() {
    let m = Model::from_scene(&scene_file("paper.toml")).unwrap();
    assert_eq!(m.particles.len(), 66_300);
    // Axis bonds of a 204 x 25 x 13 simple cubic lattice.
    assert_eq!(m.bonds.len(), 203 * 25 * 13 + 204 * 24 * 13 + 204 * 25 * 12);
    assert_eq!(m.dofs(), 397_800);
    assert!((m.beam.width_m - 0.0125).abs() < 1e-15 && (m.beam.height_m - 0.0065).abs() < 1e-15);
}

#[test]
fn support_reactions_sum_to_the_load() {
    for name in ["small_parallel.toml", "small_central.toml"] {
        let m = Model::from_scene(&scene_file(name)).unwrap();
        let r = implicit::solve_with(&m, false).unwrap();
        let me = Measures::of(&m, &r);
        let total = me.reaction_left_n + me.reaction_right_n;
        assert!(
            (total - m.total_load_n).abs() < 1e-10 * m.total_load_n,
            "{name}: {total}"
        );
        // By the symmetry of the beam each support takes half.
        assert!((me.reaction_left_n - 0.5 * m.total_load_n).abs() < 1e-9 * m.total_load_n);
    }
}

#[test]
fn displacement_field_is_symmetric_about_midspan() {
    // The full model is solved: its pins are not symmetric, so the symmetry is not built in.
    for name in ["small_parallel.toml", "small_central.toml"] {
        let m = Model::from_scene(&scene_file(name)).unwrap();
        let r = implicit::solve_with(&m, false).unwrap();
        let g = bbr_dem::model::lattice::Grid::of(&m.lattice);
        let umax = r
            .displacement_m
            .iter()
            .map(|u| u[2].abs())
            .fold(0.0, f64::max);
        let u0 = r.displacement_m[g.id(m.lattice.nx - 1, 0, 0)][0];
        for (p, part) in m.particles.iter().enumerate() {
            let [ix, iy, iz] = part.grid;
            let q = g.id(m.lattice.nx - 1 - ix, iy, iz);
            let (a, b) = (r.displacement_m[p], r.displacement_m[q]);
            assert!((a[2] - b[2]).abs() < 1e-9 * umax, "{name}: uz at {p}");
            assert!((a[1] - b[1]).abs() < 1e-9 * umax, "{name}: uy at {p}");
            // u_x is antisymmetric about a point that the pin at x = 0 shifts rigidly.
            assert!((a[0] + b[0] - u0).abs() < 1e-9 * umax, "{name}: ux at {p}");
        }
    }
}

/// Stress of the centre ball of a block under the affine displacement u = eps x (no rotation).
fn block_stress(bond: &str, eps: [[f64; 3]; 3]) -> ([f64; 6], Model) {
    let m = beam(bond, 5, 5, 5, 1e-3);
    let disp: Vec<[f64; 3]> = m
        .particles
        .iter()
        .map(|p| {
            let x = p.position_m;
            std::array::from_fn(|r| (0..3).map(|c| eps[r][c] * x[c]).sum())
        })
        .collect();
    let rot = vec![[0.0; 3]; m.particles.len()];
    let rot = (m.dofs_per_particle() == 6).then_some(rot.as_slice());
    let forces = law::bond_forces(&m, &disp, rot);
    let centre = bbr_dem::model::lattice::Grid::of(&m.lattice).id(2, 2, 2);
    (ball_stress(&m, &forces)[centre], m)
}

#[test]
fn homogenised_moduli_from_a_uniform_strain() {
    let e = 1e-6;
    for bond in [PARALLEL, CENTRAL] {
        let (s_axial, m) = block_stress(bond, [[e, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]);
        let (s_shear, _) = block_stress(bond, [[0.0, 0.0, e], [0.0, 0.0, 0.0], [e, 0.0, 0.0]]);
        let d = m.lattice.spacing_m;
        let b = &m.bonds;
        let axis = b
            .iter()
            .find(|b| b.kind == bbr_dem::model::lattice::BondKind::Axis)
            .unwrap()
            .stiffness;
        let h = m.homogenised;
        let (c11, c12, c44) = (s_axial[0] / e, s_axial[1] / e, s_shear[5] / (2.0 * e));
        if bond == PARALLEL {
            // Closed forms: E_x = KN/d (no lateral coupling), G = KS/(2d).
            assert!((c11 - axis.kn_n_per_m / d).abs() < 1e-9 * c11);
            assert!(c12.abs() < 1e-9 * c11);
            assert!((c44 - axis.ks_n_per_m / (2.0 * d)).abs() < 1e-9 * c44);
            assert!((h.e_x_pa - c11).abs() < 1e-9 * c11 && (h.g_pa - c44).abs() < 1e-9 * c44);
        } else {
            // Nearest k1 + face diagonals k2: C11 = (k1 + 2 k2)/d, C12 = C44 = k2/d.
            let k1 = axis.kn_n_per_m;
            let k2 = b
                .iter()
                .find(|b| b.kind == bbr_dem::model::lattice::BondKind::FaceDiagonal)
                .unwrap()
                .stiffness
                .kn_n_per_m;
            assert!((c11 - (k1 + 2.0 * k2) / d).abs() < 1e-9 * c11);
            assert!((c12 - k2 / d).abs() < 1e-9 * c11);
            assert!((c44 - k2 / d).abs() < 1e-9 * c44);
            // Uniaxial stress along a cubic axis.
            let e_axis = (c11 - c12) * (c11 + 2.0 * c12) / (c11 + c12);
            assert!((h.e_x_pa - e_axis).abs() < 1e-9 * e_axis);
            assert!(
                (h.e_x_pa - 2e8).abs() < 1e-6 * 2e8,
                "the scene's E is the lattice's E"
            );
            assert!((h.poisson - c12 / (c11 + c12)).abs() < 1e-12);
        }
    }
}

/// |deflection / Timoshenko - 1| for the 48 x 8 x 4 mm beam at spacing 2/k mm.
fn refinement_errors(bond: &str, ks: &[usize]) -> Vec<f64> {
    ks.iter()
        .map(|&k| {
            let m = beam(bond, 24 * k, 4 * k, 2 * k, 0.002 / k as f64);
            let r = implicit::solve(&m).unwrap();
            let t = Theory::of(&m);
            (Measures::of(&m, &r).deflection_m / t.timoshenko_m - 1.0).abs()
        })
        .collect()
}

#[test]
fn deflection_converges_to_timoshenko_under_refinement() {
    // Beam size fixed, spacing halved twice.
    let parallel = refinement_errors(PARALLEL, &[1, 2, 4]);
    assert!(
        parallel[0] > parallel[1] && parallel[1] > parallel[2],
        "{parallel:?}"
    );
    assert!(parallel[2] < 0.015, "{parallel:?}");
    // The central lattice's surface layers lack half their diagonals: its error is O(d),
    // falling at least by a third per halving.
    let central = refinement_errors(CENTRAL, &[1, 2, 4]);
    assert!(
        central[1] < 0.67 * central[0] && central[2] < 0.67 * central[1],
        "{central:?}"
    );
}

#[test]
fn deflection_matches_the_discrete_timoshenko_beam() {
    // With I (1 - 1/n^2) and the bond bending springs, a slender parallel-bond beam matches
    // Timoshenko to well under 1 %.
    let m = beam(PARALLEL, 160, 3, 4, 1e-3);
    let r = implicit::solve(&m).unwrap();
    let t = Theory::of(&m);
    let ratio = Measures::of(&m, &r).deflection_m / t.timoshenko_discrete_m;
    assert!((ratio - 1.0).abs() < 1e-3, "{ratio}");
}

#[test]
fn bottom_layer_stress_tends_to_the_discrete_eq8_in_a_long_beam() {
    let err: Vec<f64> = [10usize, 20, 40]
        .iter()
        .map(|&lh| {
            let m = beam(PARALLEL, lh * 4, 3, 4, 1e-3);
            let r = implicit::solve(&m).unwrap();
            let t = Theory::of(&m);
            (Measures::of(&m, &r).sigma11_bottom_pa / t.eq8_discrete_pa - 1.0).abs()
        })
        .collect();
    // The local effect of the load decays like h/L: the error halves with each doubling.
    assert!(err[1] < 0.6 * err[0] && err[2] < 0.6 * err[1], "{err:?}");
    assert!(err[2] < 0.012, "{err:?}");
}

#[test]
fn a_mechanism_is_refused_naming_free_dofs() {
    let m = Model::from_scene(&scene_file("mechanism_central.toml")).unwrap();
    match implicit::solve(&m) {
        Err(Error::Singular(msg)) => {
            assert!(
                msg.contains("mechanism") && msg.contains("of particle"),
                "{msg}"
            );
        }
        other => panic!(
            "expected a singular-matrix error, got {:?}",
            other.map(|r| r.engine)
        ),
    }
}

#[test]
fn an_unsupported_beam_is_refused_naming_the_rigid_modes() {
    let mut m = Model::from_scene(&scene_file("small_parallel.toml")).unwrap();
    for f in &mut m.fixed {
        *f = [false; 6];
    }
    match implicit::solve(&m) {
        Err(Error::Singular(msg)) => {
            for mode in [
                "translation along x",
                "translation along z",
                "rotation about y",
            ] {
                assert!(msg.contains(mode), "{msg}");
            }
        }
        other => panic!(
            "expected a rigid-mode error, got {:?}",
            other.map(|r| r.engine)
        ),
    }
}

#[test]
fn the_cli_writes_the_documented_files() {
    let dir = tempfile::tempdir().unwrap();
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("compare/scenes/small_parallel.toml");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_bbr-dem"))
        .args([
            "run",
            scene.to_str().unwrap(),
            "--out",
            dir.path().to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for f in ["result.json", "particles.csv", "bonds.csv", "beam.vtk"] {
        assert!(dir.path().join(f).exists(), "{f}");
    }
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("result.json")).unwrap())
            .unwrap();
    for key in [
        "engine",
        "model",
        "particles",
        "bonds",
        "dofs",
        "deflection_m",
        "sigma11_layers_pa",
        "sigma11_bottom_pa",
        "sigma11_top_pa",
        "eq8_pa",
        "stiffness_eq14_pa",
        "theory",
        "timings_s",
    ] {
        assert!(json.get(key).is_some(), "result.json lacks {key}");
    }
    assert_eq!(json["particles"], 800);
    // Eq. 14 on the reported deflection, with small_parallel.toml's dimensions by hand (40 x 5
    // x 4 balls of d = 0.5 mm): l = 39 d = 0.0195 m between the support columns, b = 5 d =
    // 0.0025 m, h = 4 d = 0.002 m, P = 0.1 N: S delta = P l^3 / (4 b h^3) = 0.1 x 7.414875e-6 /
    // (4 x 0.0025 x 8e-9) = 9268.59375 Pa m.
    let s_delta =
        json["stiffness_eq14_pa"].as_f64().unwrap() * json["deflection_m"].as_f64().unwrap();
    assert!((s_delta / 9268.59375 - 1.0).abs() < 1e-12, "{s_delta}");
}

#[test]
fn the_cli_names_the_bad_field_and_exits_2() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.toml");
    std::fs::write(
        &bad,
        "[lattice]\nnx = 10\nny = 3\nnz = 3\nspacing_m = -0.001\n[material]\nyoungs_modulus_pa = 1e8\n\
         [bond]\nmodel = \"central\"\n[load]\ntotal_force_n = 1.0\n",
    )
    .unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_bbr-dem"))
        .args([
            "run",
            bad.to_str().unwrap(),
            "--out",
            dir.path().join("out").to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("lattice.spacing_m") && err.contains("accepted"),
        "{err}"
    );
}
