//! Real ESyS-Particle: a Python exception inside `esysparticle` under `mpirun` (which would leave
//! mpirun hanging, measured) ends within seconds as a named error with the traceback and the run
//! directory kept. Needs `esysparticle` and `mpirun`:
//! `cargo test --features crosscheck --test esys_crosscheck`.
#![cfg(feature = "crosscheck")]

use bbr_dem::engine::esys::Esys;
use bbr_dem::engine::{Engine, RunOptions};
use bbr_dem::testkit::Beam;
use std::path::PathBuf;

#[test]
fn a_script_exception_in_real_esys_ends_within_seconds() {
    let tmp = tempfile::tempdir().unwrap();
    // The real esysparticle, on a groups.csv whose stiffness is not a number: the driver's
    // float() raises ValueError inside ESyS, under the real mpirun.
    let wrapper: PathBuf = tmp.path().join("esysparticle");
    std::fs::write(
        &wrapper,
        "#!/bin/sh\nsed -i '2s/^0,[^,]*/0,not-a-number/' groups.csv\nexec /usr/bin/esysparticle \"$@\"\n",
    )
    .unwrap();
    std::process::Command::new("chmod")
        .arg("+x")
        .arg(&wrapper)
        .status()
        .unwrap();
    let engine = Esys {
        executable: Some(wrapper),
        mpirun: None,
    };
    let model = Beam::paper("parallel-bond", 8, 2, 2).model();
    let opts = RunOptions {
        time_limit_s: 120.0,
        ..Default::default()
    };
    let start = std::time::Instant::now();
    let e = engine.run(&model, &opts).unwrap_err().to_string();
    let took = start.elapsed().as_secs_f64();
    assert!(e.contains("Python exception"), "{e}");
    assert!(e.contains("ValueError"), "{e}");
    assert!(e.contains("run directory kept"), "{e}");
    assert!(took < 30.0, "took {took} s");
    eprintln!("ended in {took:.1} s: {e}");
}
