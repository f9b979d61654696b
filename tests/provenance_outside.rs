//! An outside code's provenance reaches its record: a fake LIGGGHTS (a shell script in place of
//! `liggghts`, the tests/external_engines.rs way) prints a version banner, converges and writes
//! fresh dumps; its record names that version and that executable.
//! The runner (`engine::external::run`) fills the provenance of every outside run.
//! The record and report side (a provenance an engine returns is carried and shown) is tested
//! without it in tests/report_formats.rs.

use bbr_dem::crosscheck::record::RunRecord;
use bbr_dem::engine::liggghts::{self, Liggghts};
use bbr_dem::engine::{Engine, RunOptions};
use bbr_dem::model::spec::Scene;
use bbr_dem::model::Model;
use std::os::unix::fs::PermissionsExt;
use std::path::Path;

const SCENE: &str = "[lattice]\nnx = 6\nny = 2\nnz = 2\nspacing_m = 0.001\n[material]\n\
                     youngs_modulus_pa = 1e8\n[bond]\nmodel = \"central\"\n[load]\n\
                     total_force_n = 1.0\n";

const BANNER: &str = "LIGGGHTS (Version LIGGGHTS-PUBLIC 3.8.0-fake, compiled 2099-01-01)";

/// Dumps of the undeformed beam with zero bond forces, in the formats the deck writes.
fn write_dumps(dir: &Path, m: &Model) {
    let mut pos = format!(
        "ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n{}\nITEM: BOX BOUNDS mm mm mm\n0 1\n0 1\n0 1\n\
         ITEM: ATOMS id x y z\n",
        m.particles.len()
    );
    for (k, p) in m.particles.iter().enumerate() {
        let [x, y, z] = p.position_m;
        pos += &format!("{} {x:?} {y:?} {z:?}\n", k + 1);
    }
    std::fs::write(dir.join(liggghts::POSITIONS_FILE), pos).unwrap();
    let types = liggghts::Types::of(m);
    let mut bonds = format!(
        "ITEM: TIMESTEP\n0\nITEM: NUMBER OF ENTRIES\n{}\nITEM: BOX BOUNDS mm mm mm\n0 1\n0 1\n0 1\n\
         ITEM: ENTRIES c_b[1] c_b[2] c_b[3] c_d[1] c_d[2]\n",
        m.bonds.len()
    );
    for (k, b) in m.bonds.iter().enumerate() {
        let (pi, pj) = (m.particles[b.i].position_m, m.particles[b.j].position_m);
        let d: f64 = (0..3).map(|a| (pj[a] - pi[a]).powi(2)).sum::<f64>().sqrt();
        bonds += &format!(
            "{} {} {} {d:?} 0\n",
            b.i + 1,
            b.j + 1,
            types.bond_type[k] + 1
        );
    }
    std::fs::write(dir.join(liggghts::BONDS_FILE), bonds).unwrap();
}

#[test]
fn a_fake_liggghts_printing_a_version_shows_it_in_its_record() {
    let m = Model::from_scene(&Scene::from_toml(SCENE, "test").unwrap()).unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let stash = tmp.path().join("stash");
    std::fs::create_dir_all(&stash).unwrap();
    write_dumps(&stash, &m);
    let exe = tmp.path().join("fake-liggghts");
    std::fs::write(
        &exe,
        format!(
            "#!/bin/sh\necho '{BANNER}'\necho '  {} atoms'\necho '  {} bonds'\n\
             echo 'BBR-CHUNK 100 1e-4 1e-9 1e-12'\necho 'BBR-CHUNK 200 1e-4 1e-9 1e-12'\n\
             echo 'BBR-DONE converged 200'\ncp {}/*.dump .\necho 'BBR-END'\n",
            m.particles.len(),
            m.bonds.len(),
            stash.display()
        ),
    )
    .unwrap();
    std::fs::set_permissions(&exe, std::fs::Permissions::from_mode(0o755)).unwrap();
    let engine = Liggghts {
        executable: Some(exe.clone()),
        mpirun: None,
    };
    let opts = RunOptions {
        run_dir: Some(tmp.path().join("run")),
        ..Default::default()
    };
    let result = engine.run(&m, &opts).unwrap();
    let record = RunRecord::ran("case", &m, &result, 1.0);
    let p = record
        .provenance
        .as_ref()
        .expect("the runner fills the provenance of an outside run");
    assert!(p.version.contains("3.8.0-fake"), "{p:?}");
    assert_eq!(Path::new(&p.executable), exe.as_path(), "{p:?}");
    assert!(
        !p.code.is_empty() && p.threads >= 1 && p.mpi_ranks == 1,
        "{p:?}"
    );
}
