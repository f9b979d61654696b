//! The geometrically exact Newton solve against independent answers: the small-strain exact
//! solve at vanishing load, ball chains under large rotation against an independent planar
//! solve of the same law (written in trigonometric form), quadratic convergence, the explicit
//! solver on the hyperelastic central lattice, and the measured gap between the explicit
//! engine's incremental parallel bond and the total law Newton solves.

use bbr_dem::engine::RunOptions;
use bbr_dem::measure::Measures;
use bbr_dem::model::lattice::BondKind;
use bbr_dem::model::spec::Scene;
use bbr_dem::model::stiffness::BondStiffness;
use bbr_dem::model::{Bond, Model, Particle};
use bbr_dem::result::RunResult;
use bbr_dem::solver::newton::jet::Jet;
use bbr_dem::solver::newton::{self, law, Settings};
use bbr_dem::solver::{explicit, implicit};

fn beam(bond: &str, nx: usize, ny: usize, nz: usize, force_n: f64) -> Model {
    let bond = match bond {
        "central" => "model = \"central\"".to_string(),
        alpha => format!("model = \"parallel-bond\"\nalpha = {alpha}"),
    };
    let s = Scene::from_toml(
        &format!(
            "[lattice]\nnx = {nx}\nny = {ny}\nnz = {nz}\nspacing_m = 0.0005\n[material]\n\
             youngs_modulus_pa = 192.8e6\ndensity_kg_m3 = 1030.0\n[bond]\n{bond}\n[load]\n\
             total_force_n = {force_n}\n"
        ),
        "test",
    )
    .unwrap();
    Model::from_scene(&s).unwrap()
}

fn scene(path: &str) -> Model {
    let text = std::fs::read_to_string(path).unwrap();
    Model::from_scene(&Scene::from_toml(&text, path).unwrap()).unwrap()
}

/// max |a - s b| / max |s b| over every component.
fn max_rel(a: &[[f64; 3]], b: &[[f64; 3]], s: f64) -> f64 {
    let scale = b.iter().flatten().fold(0.0f64, |m, v| m.max((s * v).abs()));
    a.iter()
        .flatten()
        .zip(b.iter().flatten())
        .fold(0.0f64, |m, (x, y)| m.max((x - s * y).abs()))
        / scale
}

fn rel(a: f64, b: f64) -> f64 {
    ((a - b) / b).abs()
}

#[test]
fn at_vanishing_load_newton_is_the_small_strain_solve() {
    // At 1e-7 of a load whose geometric effect is ~1e-3, the effect is ~1e-10.
    for (bond, nx, ny, nz) in [
        ("1.0941", 20, 3, 4),
        ("0.5", 21, 4, 3),
        ("central", 20, 4, 4),
        ("central", 19, 3, 3),
    ] {
        let m = beam(bond, nx, ny, nz, 0.1);
        let linear = implicit::solve(&m).unwrap();
        let s = 1e-7;
        let small = m.with_load_scale(s);
        let got = newton::solve(&small, &Settings::default()).unwrap();
        assert!(got.convergence.converged, "{bond} {nx}");
        let du = max_rel(&got.displacement_m, &linear.displacement_m, s);
        assert!(
            du < 1e-9,
            "{bond} {nx}x{ny}x{nz}: displacements differ by {du:e}"
        );
        if let (Some(a), Some(b)) = (&got.rotation_rad, &linear.rotation_rad) {
            let dr = max_rel(a, b, s);
            assert!(dr < 1e-9, "{bond} {nx}: rotations differ by {dr:e}");
        }
    }
}

/// A straight chain of `n` balls (radius 0.5, spacing 1) along x, ball 0 clamped, the others
/// held out of the x-z plane, a dead force -P z on the last ball.
fn chain(n: usize, p: f64) -> Model {
    let mut m = beam("1.0", 3, 1, 1, 1.0);
    m.particles = (0..n)
        .map(|k| Particle {
            position_m: [k as f64, 0.0, 0.0],
            radius_m: 0.5,
            mass_kg: 1.0,
            inertia_kg_m2: 0.1,
            grid: [k, 0, 0],
        })
        .collect();
    m.bonds = (0..n - 1)
        .map(|k| Bond {
            i: k,
            j: k + 1,
            kind: BondKind::Axis,
            stiffness: STIFFNESS,
            rest_length_m: 1.0,
        })
        .collect();
    m.fixed = (0..n)
        .map(|k| {
            if k == 0 {
                [true; 6]
            } else {
                [false, true, false, true, false, true]
            }
        })
        .collect();
    m.loads = vec![(n - 1, [0.0, 0.0, -p])];
    m.total_load_n = p;
    m.groups.supports = vec![0];
    m.groups.load = vec![n - 1];
    m.groups.deflection = vec![n - 1];
    m.groups.section = Vec::new();
    m.groups.pins = Vec::new();
    m
}

const STIFFNESS: BondStiffness = BondStiffness {
    kn_n_per_m: 400.0,
    ks_n_per_m: 40.0,
    kb_nm_per_rad: 1.0,
    kt_nm_per_rad: 1.5,
};

/// The same chain solved independently as a plane problem: unknowns (u_x, u_z, phi) per free
/// ball (phi about y, Q = [[c, 0, s], [0, 1, 0], [-s, 0, c]]), the law written with cos and sin:
/// delta = (p_j - rho Q_j x) - (p_i + rho Q_i x), U = kn e^2/2 + ks |delta_t|^2/2 +
/// kb (phi_i - phi_j)^2/2 (the relative rotation is about y, normal to every bond). Damped Newton
/// on dPi = 0 in 20 load increments, derivatives by the jets.
fn planar_chain<const N: usize>(n: usize, p: f64) -> Vec<[f64; 3]> {
    assert_eq!(N, 3 * (n - 1));
    let k = STIFFNESS;
    let rho = 0.5;
    let energy = |q: &[f64; N], lam: f64| -> Jet<N> {
        let var = |b: usize, a: usize| -> Jet<N> {
            if b == 0 {
                Jet::cst(0.0)
            } else {
                Jet::var(q[3 * (b - 1) + a], 3 * (b - 1) + a)
            }
        };
        let mut total = Jet::cst(0.0);
        for b in 0..n - 1 {
            let (i, j) = (b, b + 1);
            let pos = |m: usize| [var(m, 0) + m as f64, var(m, 1)];
            let (pi, pj) = (pos(i), pos(j));
            let (fi, fj) = (var(i, 2), var(j, 2));
            let cs = |f: Jet<N>| {
                (
                    f.apply(f.v.cos(), -f.v.sin(), -f.v.cos()),
                    f.apply(f.v.sin(), f.v.cos(), -f.v.sin()),
                )
            };
            let (ci, si) = cs(fi);
            let (cj, sj) = cs(fj);
            // Q x = (c, -s) in (x, z).
            let dx = pj[0] - cj * rho - (pi[0] + ci * rho);
            let dz = pj[1] + sj * rho - (pi[1] - si * rho);
            let rx = pj[0] - pi[0];
            let rz = pj[1] - pi[1];
            let r2 = rx * rx + rz * rz;
            let e = r2.sqrt() + (-1.0);
            let rd = rx * dx + rz * dz;
            let shear2 = dx * dx + dz * dz - rd * rd * r2.recip();
            let bend = fi - fj;
            total = total
                + (e * e * k.kn_n_per_m + shear2 * k.ks_n_per_m + bend * bend * k.kb_nm_per_rad)
                    * 0.5;
        }
        // Work of the dead load -P z on the last ball.
        total + var(n - 1, 1) * (lam * p)
    };
    let mut q = [0.0; N];
    for step in 1..=20 {
        let lam = step as f64 / 20.0;
        for _ in 0..50 {
            let u = energy(&q, lam);
            let g = nalgebra::DVector::from_column_slice(&u.g);
            if g.norm() < 1e-15 * p {
                break;
            }
            let hess = u.hessian();
            let h = nalgebra::DMatrix::from_fn(N, N, |r, c| hess[r][c]);
            let dx = h.lu().solve(&(-g)).unwrap();
            for a in 0..N {
                q[a] += dx[a];
            }
        }
    }
    (1..n)
        .map(|b| [q[3 * (b - 1)], q[3 * (b - 1) + 1], q[3 * (b - 1) + 2]])
        .collect()
}

fn chain_against_planar<const N: usize>(n: usize, p: f64) {
    let m = chain(n, p);
    let settings = Settings {
        increments: 20,
        reduce: false,
        ..Settings::default()
    };
    let got = newton::solve(&m, &settings).unwrap();
    assert!(got.convergence.converged);
    let want = planar_chain::<N>(n, p);
    let rot = got.rotation_rad.as_ref().unwrap();
    let tip = want[n - 2];
    assert!(tip[2].abs() > 0.4, "not a large rotation: {}", tip[2]);
    for b in 1..n {
        let [ux, uz, phi] = want[b - 1];
        let u = got.displacement_m[b];
        for (g, w) in [(u[0], ux), (u[2], uz), (rot[b][1], phi)] {
            assert!(
                (g - w).abs() < 1e-10 * (1.0 + w.abs()),
                "ball {b}: {g} vs {w}"
            );
        }
        assert!(u[1].abs() < 1e-15 && rot[b][0].abs() < 1e-15 && rot[b][2].abs() < 1e-15);
    }
}

#[test]
fn two_ball_cantilever_under_large_rotation() {
    chain_against_planar::<3>(2, 1.0);
}

#[test]
fn three_ball_cantilever_under_large_rotation() {
    chain_against_planar::<6>(3, 0.5);
}

#[test]
fn rigid_rotation_of_a_chain_gives_no_force() {
    // Three balls on a bent line rotated rigidly by 1.2 rad about an oblique axis through ball 0.
    let x = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.6, 0.8, 0.0]];
    let axis = [0.36f64, 0.48, 0.8];
    let t = 1.2f64;
    let th = axis.map(|a| a * t);
    let turn = |v: [f64; 3]| -> [f64; 3] {
        let kd = axis[0] * v[0] + axis[1] * v[1] + axis[2] * v[2];
        let kx = [
            axis[1] * v[2] - axis[2] * v[1],
            axis[2] * v[0] - axis[0] * v[2],
            axis[0] * v[1] - axis[1] * v[0],
        ];
        std::array::from_fn(|a| v[a] * t.cos() + kx[a] * t.sin() + axis[a] * kd * (1.0 - t.cos()))
    };
    for (i, j) in [(0, 1), (1, 2)] {
        let d: [f64; 3] = std::array::from_fn(|a| x[j][a] - x[i][a]);
        let l0 = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        let c = law::ParallelConst {
            d,
            l0,
            rho_i: 0.5 * l0,
            rho_j: 0.5 * l0,
            kn: 400.0,
            ks: 40.0,
            kb: 1.0,
            kt: 1.5,
        };
        let u = |p: usize| -> [f64; 3] {
            let y = turn(x[p]);
            std::array::from_fn(|a| y[a] - x[p][a])
        };
        let out = law::parallel_energy(&c, [u(i), u(j)], [th, th]);
        for (a, g) in out.energy.g.iter().enumerate() {
            assert!(g.abs() < 1e-12, "bond {i}-{j}, dof {a}: {g}");
        }
    }
}

#[test]
fn newton_converges_quadratically() {
    // Ten times the load of small_parallel: a geometric effect of ~1 %.
    for bond in ["1.0941", "central"] {
        let m = beam(bond, 40, 5, 4, 1.0);
        let sol = newton::solve_detailed(&m, &Settings::default()).unwrap();
        assert!(sol.result.convergence.converged, "{bond}");
        // The residual cannot fall below the rounding of the displacements (the solver's
        // estimate); the stop is 1e-12 or that floor.
        let floor = sol
            .iterations
            .iter()
            .fold(0.0f64, |m, i| m.max(i.rounding_floor));
        assert!(
            sol.residual <= 1e-12f64.max(floor),
            "{bond}: {:e}",
            sol.residual
        );
        let r: Vec<f64> = sol
            .iterations
            .iter()
            .map(|i| i.residual)
            .chain([sol.residual])
            .collect();
        let mut checked = 0;
        for w in r.windows(2) {
            // Near the solution and above the rounding floor, each iteration at least squares
            // the previous relative residual (up to a constant of order one).
            if w[0] < 1e-2 && w[1] > 10.0 * floor {
                assert!(w[1] <= 10.0 * w[0] * w[0], "{bond}: {r:?}");
                checked += 1;
            }
        }
        assert!(
            checked >= 1,
            "{bond}: no iteration near the solution: {r:?}"
        );
    }
}

fn explicit_run(m: &Model, pairs: &[(&str, &str)]) -> RunResult {
    let mut o = RunOptions::default();
    for (k, v) in pairs {
        o.settings.insert(k.to_string(), v.to_string());
    }
    let s = explicit::Settings::from_settings(&o.settings, explicit::NAME).unwrap();
    let r = explicit::solve(m, &s, &o.control()).unwrap();
    assert!(r.convergence.converged);
    r
}

#[test]
fn central_lattice_newton_is_the_explicit_equilibrium() {
    let beams = [
        scene("compare/scenes/small_central.toml"),
        beam("central", 31, 3, 4, 0.1),
    ];
    for m in &beams {
        let exact = newton::solve(m, &Settings::default()).unwrap();
        let lin = implicit::solve(m).unwrap();
        let dyn_ = explicit_run(m, &[("tolerance", "1e-10")]);
        let du = max_rel(&dyn_.displacement_m, &exact.displacement_m, 1.0);
        let w_n = Measures::of(m, &exact).deflection_m;
        let w_e = Measures::of(m, &dyn_).deflection_m;
        let w_l = Measures::of(m, &lin).deflection_m;
        assert!(du < 1e-8, "{}: explicit vs Newton {du:e}", m.name);
        assert!(
            rel(w_e, w_n) < 1e-8,
            "{}: deflection {w_e} vs {w_n}",
            m.name
        );
        // And the geometric effect itself is far above that agreement.
        assert!(
            rel(w_l, w_n) > 1e-5,
            "{}: geometric effect {:e}",
            m.name,
            rel(w_l, w_n)
        );
    }
}

#[test]
fn incremental_parallel_bond_ends_within_the_measured_gap_of_the_total_law() {
    // small_parallel at its full load (deflection/span 2e-3, geometric effect 9.7e-4 in
    // deflection): native-explicit with physical masses and local damping, from the sudden load
    // to 1e-10 (the quasi-static path, see README), carries the shear force incrementally; Newton
    // solves the total law. Measured: 6.6e-8 in deflection, 6.6e-6 in the bottom layer's sigma11
    // (viscous damping: 6.6e-8 and 7.1e-6). The bounds are those figures with a margin of 1.5-3,
    // and the gap is far below the geometric effect, which both laws carry.
    let m = scene("compare/scenes/small_parallel.toml");
    let opts = |d: &str| {
        let mut o = RunOptions::default();
        for (k, v) in [
            ("damping", d),
            ("mass_scaling", "false"),
            ("tolerance", "1e-10"),
        ] {
            o.settings.insert(k.into(), v.into());
        }
        o
    };
    let total = newton::solve(&m, &Settings::default()).unwrap();
    let lin = implicit::solve(&m).unwrap();
    let want = Measures::of(&m, &total);
    let linear = Measures::of(&m, &lin);
    for damping in ["local", "viscous"] {
        let eng = bbr_dem::engine::by_name("native-explicit").unwrap();
        let inc = bbr_dem::engine::run(eng.as_ref(), &m, &opts(damping)).unwrap();
        assert!(inc.convergence.converged);
        let got = Measures::of(&m, &inc);
        let dw = rel(got.deflection_m, want.deflection_m);
        let ds = rel(got.sigma11_layers_pa[0], want.sigma11_layers_pa[0]);
        assert!(dw < 2e-7, "{damping}: deflection gap {dw:e}");
        assert!(ds < 2e-5, "{damping}: sigma11 gap {ds:e}");
        let geometric = rel(want.deflection_m, linear.deflection_m);
        assert!(
            geometric > 1e3 * dw,
            "geometric effect {geometric:e} vs gap {dw:e}"
        );
    }
}

#[test]
fn literal_eq6_gets_one_verdict_with_and_without_the_reduction() {
    // Reading (ii) of Eqs. 6-7 leaves bending springs ~1e-15 of KS R^2: gear modes. The midspan
    // mirror removes them for one parity of nx only, so before this check the reduced model solved
    // odd nx and refused even nx while the full model refused both.
    for nx in [20, 21] {
        let text = format!(
            "[lattice]\nnx = {nx}\nny = 3\nnz = 4\nspacing_m = 0.0005\n[material]\n\
             youngs_modulus_pa = 192.8e6\n[bond]\nmodel = \"parallel-bond\"\nalpha = 1.0941\n\
             parallel_radius = \"literal-eq6\"\n[load]\ntotal_force_n = 0.1\n"
        );
        let m = Model::from_scene(&Scene::from_toml(&text, "lit").unwrap()).unwrap();
        for reduce in [true, false] {
            let err = implicit::solve_with(&m, reduce).unwrap_err().to_string();
            assert!(
                err.contains("literal-eq6")
                    && err.contains("mechanism")
                    && err.contains("ball-radius"),
                "nx {nx}, reduce {reduce}: {err}"
            );
            let settings = Settings {
                reduce,
                ..Settings::default()
            };
            assert!(newton::solve(&m, &settings).is_err());
        }
    }
}
