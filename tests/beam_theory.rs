//! The discrete beam theory of the section (`theory::discrete`, docs/BEAM_THEORY.md) against the
//! exact small-strain solve, swept over the lattice's width, depth, length and stiffness ratios for
//! both bond models. Each beam is made just long enough to be inside the theory's range
//! (span/depth >= 10 and not a plate strip), so the sweep also covers the range's edge.
//!
//! The paper-size beams (66,300 balls) are `#[ignore]`d here: run them with
//! `cargo test --release --test beam_theory -- --ignored`.

use bbr_dem::measure::Measures;
use bbr_dem::model::spec::Scene;
use bbr_dem::model::Model;
use bbr_dem::solver::implicit;
use bbr_dem::theory::discrete::{axis_and_diagonal_stiffness, central_section, DiscreteBeam};

/// Deflection and bottom-layer sigma11 bounds the theory is held to inside its range.
const DEFLECTION_BOUND: f64 = 1e-2;
const SIGMA11_BOUND: f64 = 2e-2;

fn beam(bond: &str, nx: usize, ny: usize, nz: usize) -> Model {
    let s = Scene::from_toml(
        &format!(
            "[lattice]\nnx={nx}\nny={ny}\nnz={nz}\nspacing_m=0.0005\n[material]\n\
             youngs_modulus_pa=1.928e8\n[bond]\n{bond}\n[load]\ntotal_force_n=0.1\n"
        ),
        "beam_theory",
    )
    .unwrap();
    Model::from_scene(&s).unwrap()
}

fn central(r: f64) -> String {
    format!("model=\"central\"\ndiagonal_ratio={r}")
}

/// The shortest beam from span/depth = 10 up whose theory is in range, with the parity of nx
/// alternating through the sweep (odd: one loaded column; even: two).
fn shortest_in_range(bond: &str, ny: usize, nz: usize, odd: bool) -> Model {
    let mut nx = 10 * nz + 1;
    if (nx % 2 == 1) != odd {
        nx += 1;
    }
    loop {
        let m = beam(bond, nx, ny, nz);
        if DiscreteBeam::of(&m).in_range {
            return m;
        }
        nx += 2 * (1 + nx / 20);
    }
}

/// (deflection, bottom, top) relative errors of the theory against the exact solve.
fn errors(m: &Model) -> (f64, f64, f64) {
    let r = implicit::solve(m).unwrap();
    let meas = Measures::of(m, &r);
    let t = DiscreteBeam::of(m);
    (
        meas.deflection_m / t.deflection_m - 1.0,
        meas.sigma11_bottom_pa / t.sigma11_bottom_pa - 1.0,
        meas.sigma11_top_pa / t.sigma11_top_pa - 1.0,
    )
}

/// Runs a sweep, prints every beam's errors and the largest, and holds each to the bounds.
fn sweep(label: &str, cases: &[(String, usize, usize)]) {
    let (mut max_d, mut max_b) = (0.0f64, 0.0f64);
    let mut failures = Vec::new();
    for (k, (bond, ny, nz)) in cases.iter().enumerate() {
        let m = shortest_in_range(bond, *ny, *nz, k % 2 == 0);
        let (ed, eb, et) = errors(&m);
        let l = &m.lattice;
        eprintln!(
            "{label} {:>3} x {:>2} x {:>2} {:<40} deflection {ed:+.2e} sigma11 bottom {eb:+.2e} top {et:+.2e}",
            l.nx,
            l.ny,
            l.nz,
            bond.replace('\n', " ")
        );
        max_d = max_d.max(ed.abs());
        max_b = max_b.max(eb.abs());
        if ed.abs() > DEFLECTION_BOUND || eb.abs() > SIGMA11_BOUND {
            failures.push(format!(
                "{} x {} x {} {bond}: {ed:+.3e} {eb:+.3e}",
                l.nx, l.ny, l.nz
            ));
        }
    }
    eprintln!(
        "{label}: max |deflection error| {max_d:.2e}, max |sigma11 bottom error| {max_b:.2e}"
    );
    assert!(failures.is_empty(), "outside the bounds: {failures:?}");
}

#[test]
fn central_lattice_matches_the_exact_solve_across_widths_depths_and_diagonal_ratios() {
    let mut cases = Vec::new();
    for (ny, nz) in [
        (2, 2),
        (2, 13),
        (3, 5),
        (5, 3),
        (7, 2),
        (4, 9),
        (13, 4),
        (25, 2),
    ] {
        for r in [0.25, 0.5, 1.0, 2.0] {
            cases.push((central(r), ny, nz));
        }
    }
    for (ny, nz, r) in [(25, 7, 1.0), (9, 13, 0.5), (16, 5, 2.0)] {
        cases.push((central(r), ny, nz));
    }
    sweep("central", &cases);
}

#[test]
fn parallel_bond_matches_the_exact_solve_for_any_alpha_and_shear_ratio() {
    // Reading (ii) of Eqs. 6-7 (`literal-eq6`) leaves the lattice without bending springs: the
    // exact solve refuses it as a gear mechanism, so there is no answer to hold the theory to.
    let literal = "model=\"parallel-bond\"\nalpha=1.0941\nparallel_radius=\"literal-eq6\"";
    let e = implicit::solve(&beam(literal, 41, 2, 2))
        .unwrap_err()
        .to_string();
    assert!(e.contains("mechanism"), "{e}");
    let mut cases = Vec::new();
    let bonds = [
        "model=\"parallel-bond\"\nalpha=1.0941".to_string(),
        "model=\"parallel-bond\"\nalpha=0.2\nparallel_shear_ratio=0.3".to_string(),
        "model=\"parallel-bond\"\nalpha=4.0".to_string(),
    ];
    for (ny, nz) in [(2, 2), (2, 13), (3, 5), (6, 9), (25, 4)] {
        for b in &bonds {
            cases.push((b.clone(), ny, nz));
        }
    }
    sweep("parallel", &cases);
}

#[test]
fn the_range_excludes_the_beams_where_the_theory_fails() {
    // A stubby beam (span/depth 5) and a plate strip (width / span 1.25): both flagged, and on
    // the strip the theory is indeed off by more than its bound (the restrained anticlastic
    // bending makes it stiffer).
    let stubby = beam(&central(1.0), 21, 3, 4);
    let t = DiscreteBeam::of(&stubby);
    assert!(!t.in_range && t.range_note().unwrap().contains("span/depth"));
    let strip = beam(&central(2.0), 21, 25, 2);
    let t = DiscreteBeam::of(&strip);
    assert!(!t.in_range && t.range_note().unwrap().contains("plate strip"));
    let (ed, _, _) = errors(&strip);
    assert!(ed < -DEFLECTION_BOUND, "{ed}");
    // Made long enough, the same section is back in range and within the bound.
    let long = shortest_in_range(&central(2.0), 25, 2, true);
    assert!(long.lattice.nx > 21);
    assert!(errors(&long).0.abs() < DEFLECTION_BOUND);
}

#[test]
fn closed_form_eq8_factor_follows_the_section_solve() {
    // The closed form (uniform contraction of the section) against the section solve. Exact for
    // up to three layers, where the bottom layer's force is fixed by the moment alone (zero net
    // force, the middle layer of three carries none), and for the parallel bond. Above that the
    // surface layers of a narrow, deep section contract more than a uniform field allows and
    // the closed form comes out high: within 1.5 % where the section is at least as wide as
    // deep, within 6 % down to two rows.
    for (ny, nz) in [
        (2, 2),
        (2, 3),
        (25, 3),
        (3, 13),
        (5, 4),
        (10, 6),
        (13, 13),
        (25, 13),
        (2, 13),
    ] {
        for r in [0.25, 1.0, 2.0] {
            let m = beam(&central(r), 10 * nz + 1, ny, nz);
            let t = DiscreteBeam::of(&m);
            let rel = t.eq8_factor_closed_form / t.eq8_factor - 1.0;
            let bound = if nz <= 3 {
                1e-8
            } else if ny >= nz {
                1.5e-2
            } else {
                6e-2
            };
            assert!(rel.abs() <= bound, "{ny} x {nz} r={r}: {rel:+.3e}");
        }
    }
    let m = beam("model=\"parallel-bond\"\nalpha=1.0941", 61, 5, 6);
    let t = DiscreteBeam::of(&m);
    assert!((t.eq8_factor_closed_form / t.eq8_factor - 1.0).abs() < 1e-12);
}

#[test]
fn section_stiffness_lies_between_the_unrelaxed_count_and_the_relaxed_layers() {
    // Every bond's own x-stiffness k n_x^2 d at its height, no contraction allowed, bounds EI_d
    // from above (the minimum over the lateral field is below any one field); each layer and
    // interface relaxing on its own with the y-z diagonals cut bounds it from below.
    for (ny, nz, r) in [(3, 4, 1.0), (6, 5, 0.25), (4, 9, 2.0)] {
        let m = beam(&central(r), 41, ny, nz);
        let s = central_section(&m);
        let (k1, k2) = axis_and_diagonal_stiffness(&m);
        assert!((k2 / k1 / r - 1.0).abs() < 1e-12);
        let d = m.lattice.spacing_m;
        let zs = |k: f64| k - (nz as f64 - 1.0) / 2.0;
        let (ny_f, relaxed) = (ny as f64, k1 * k2 / (k1 + k2));
        let (mut upper, mut lower) = (0.0, 0.0);
        for k in 0..nz {
            let z2 = zs(k as f64).powi(2);
            upper += (ny_f * k1 + (ny_f - 1.0) * k2) * z2;
            lower += (ny_f * k1 + (ny_f - 1.0) * relaxed) * z2;
            if k + 1 < nz {
                let zm2 = (zs(k as f64) + 0.5).powi(2);
                upper += ny_f * k2 * zm2;
                lower += ny_f * relaxed * zm2;
            }
        }
        let (upper, lower) = (upper * d.powi(3), lower * d.powi(3));
        assert!(
            s.ei_nm2 < upper && s.ei_nm2 > lower,
            "{ny} x {nz}: {lower} < {} < {upper}",
            s.ei_nm2
        );
        assert!(s.ei_plate_nm2 > s.ei_nm2 && s.ei_plate_nm2 < upper);
    }
}

#[test]
#[ignore = "paper-size beams, 66,300 balls each: cargo test --release --test beam_theory -- --ignored"]
fn paper_beams_both_models() {
    for bond in [
        "model=\"parallel-bond\"\nalpha=1.0941".to_string(),
        central(1.0),
    ] {
        let m = beam(&bond, 204, 25, 13);
        assert!(DiscreteBeam::of(&m).in_range);
        let (ed, eb, et) = errors(&m);
        eprintln!("paper {bond:?}: deflection {ed:+.3e} bottom {eb:+.3e} top {et:+.3e}");
        assert!(ed.abs() < 2e-3 && eb.abs() < 5e-3, "{ed} {eb}");
    }
}
