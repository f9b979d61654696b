//! Scene values the solvers cannot work with are refused by the scene check, naming the field
//! and the accepted range, before any work: moduli, spacings, densities and layer factors so
//! small that the numbers underflow; sizes that round to no balls or to too many; a beam one ball
//! wide; a beam too large for the memory this process can get (the least of the machine's free
//! memory, `ulimit -v` and its control group's limit: `model::budget`; tests/hostile.rs runs one
//! under `ulimit -v`).

use bbr_dem::model::spec::Scene;
use bbr_dem::model::Model;
use bbr_dem::testkit::Beam;

fn refused(toml: &str) -> String {
    Scene::from_toml(toml, "hostile.toml")
        .and_then(|s| Model::from_scene(&s))
        .expect_err("refused")
        .to_string()
}

fn with(lattice: &str, material: &str) -> String {
    format!(
        "[lattice]\n{lattice}\n[material]\n{material}\n[bond]\nmodel = \"central\"\n\
         [load]\ntotal_force_n = 0.98\n"
    )
}

const LATTICE: &str = "nx = 10\nny = 3\nnz = 3\nspacing_m = 0.0005";
const MATERIAL: &str = "youngs_modulus_pa = 1e8";

#[test]
fn underflowing_physical_values_are_refused_naming_the_field() {
    for (lattice, material, field) in [
        (LATTICE, "youngs_modulus_pa = 1e-300", "material.youngs_modulus_pa"),
        (
            "nx = 10\nny = 3\nnz = 3\nspacing_m = 1e-300",
            MATERIAL,
            "lattice.spacing_m",
        ),
        (
            LATTICE,
            "youngs_modulus_pa = 1e8\ndensity_kg_m3 = 1e-300",
            "material.density_kg_m3",
        ),
        (
            LATTICE,
            "youngs_modulus_pa = 1e8\n[[material.layer]]\niz_from = 0\niz_to = 0\nmodulus_factor = 1e-300",
            "material.layer[0].modulus_factor",
        ),
    ] {
        let e = refused(&with(lattice, material));
        assert!(e.contains(field) && e.contains("accepted"), "{field}: {e}");
        assert!(!e.contains("mechanism"), "{field}: blamed on something else: {e}");
    }
}

#[test]
fn a_size_that_rounds_to_no_balls_is_refused_in_metres() {
    let lattice = "length_m = 0.01\nwidth_m = 1e-10\nheight_m = 0.002\nball_radius_m = 0.0005";
    let e = refused(&with(lattice, MATERIAL));
    assert!(e.contains("lattice.width_m"), "{e}");
    // The range is given in metres at this ball radius, not as a ball count for a metre field.
    assert!(e.contains(" m <= lattice.width_m <= "), "{e}");
}

#[test]
fn a_beam_one_ball_wide_is_refused_naming_ny() {
    let m = Beam::paper("central", 10, 1, 3).model();
    let e = bbr_dem::solver::implicit::solve(&m)
        .unwrap_err()
        .to_string();
    assert!(e.contains("lattice.ny = 1"), "{e}");
}

#[test]
fn an_exact_solve_larger_than_the_free_memory_is_refused_before_it_starts() {
    // A parallel-bond beam whose full model's factor is estimated at twice the memory this
    // process can get (the estimate is 15 n^(4/3) nonzeros of 10 bytes for n DOFs, 6 per
    // ball): refused before the ordering, while its Model (a few hundred thousand balls) is
    // cheap to build.
    let free = bbr_dem::model::budget::available_bytes().expect("/proc/meminfo on Linux");
    let dofs = (2.0 * free / 10.0 / 15.0).powf(0.75);
    let nx = (dofs / 6.0 / (25.0 * 13.0)).ceil() as usize;
    let m = Beam::paper("parallel-bond", nx, 25, 13).model();
    let started = std::time::Instant::now();
    let e = bbr_dem::solver::implicit::solve_with(&m, false)
        .unwrap_err()
        .to_string();
    assert!(e.contains("GB") && e.contains("lattice.nx"), "{e}");
    assert!(
        started.elapsed().as_secs_f64() < 30.0,
        "refused only after the work"
    );
}
