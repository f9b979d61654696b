//! ESyS's deflection history is measured the way its final answer is: the soft supports'
//! settlement at each check (the driver's `support_history`) is removed from it as from the
//! final displacements. On a hand-made run directory whose displacements are a known bending
//! shape, zero at both support rows, plus a rigid settlement of the supports, the settled
//! history and the settled final answer are the bending shape's own midspan value (the
//! settlement removed exactly), at every step. Needs no ESyS.

use bbr_dem::engine::esys;
use bbr_dem::measure::midspan_deflection_m;
use bbr_dem::model::Model;
use bbr_dem::testkit::Beam;
use std::f64::consts::PI;
use std::path::Path;

/// Support rows' x (m): every support ball of a column has the column's x.
fn support_x(m: &Model) -> (f64, f64) {
    let xs: Vec<f64> = m
        .groups
        .supports
        .iter()
        .map(|&p| m.particles[p].position_m[0])
        .collect();
    (
        xs.iter().copied().fold(f64::INFINITY, f64::min),
        xs.iter().copied().fold(f64::NEG_INFINITY, f64::max),
    )
}

/// u = bending a sin(pi (x - xl) / (xr - xl)) downward + the rigid motion that settles the left
/// row by `sl` and the right one by `sr` (a translation in z and a rotation about y).
fn field(m: &Model, a: f64, sl: f64, sr: f64) -> Vec<[f64; 3]> {
    let (xl, xr) = support_x(m);
    let zl = {
        let left: Vec<usize> = m
            .groups
            .supports
            .iter()
            .copied()
            .filter(|&p| m.particles[p].grid[0] == 0)
            .collect();
        left.iter()
            .map(|&p| m.particles[p].position_m[2])
            .sum::<f64>()
            / left.len() as f64
    };
    let phi = -(sr - sl) / (xr - xl);
    m.particles
        .iter()
        .map(|p| {
            let [x, _, z] = p.position_m;
            let bend = -a * (PI * (x - xl) / (xr - xl)).sin();
            [phi * (z - zl), 0.0, bend + sl - phi * (x - xl)]
        })
        .collect()
}

/// The bending shape's midspan deflection: the mean of a sin(..) over the deflection balls.
fn expected(m: &Model, a: f64) -> f64 {
    let (xl, xr) = support_x(m);
    let ids = &m.groups.deflection;
    ids.iter()
        .map(|&p| a * (PI * (m.particles[p].position_m[0] - xl) / (xr - xl)).sin())
        .sum::<f64>()
        / ids.len() as f64
}

/// ESyS's own midspan deflection of a displacement field, as the driver takes it.
fn raw(m: &Model, u: &[[f64; 3]]) -> f64 {
    let ids = &m.groups.deflection;
    -ids.iter().map(|&p| u[p][2]).sum::<f64>() / ids.len() as f64
}

fn row_mean(m: &Model, u: &[[f64; 3]], ix: usize) -> f64 {
    let ids: Vec<usize> = m
        .groups
        .supports
        .iter()
        .copied()
        .filter(|&p| m.particles[p].grid[0] == ix)
        .collect();
    ids.iter().map(|&p| u[p][2]).sum::<f64>() / ids.len() as f64
}

fn write_run(dir: &Path, m: &Model, steps: &[(u64, Vec<[f64; 3]>)], settlements: bool) {
    let load: f64 = m.loads.iter().map(|(_, f)| -f[2]).sum();
    let nx = m.lattice.nx;
    let history: Vec<serde_json::Value> = steps
        .iter()
        .map(|(s, u)| serde_json::json!([s, raw(m, u)]))
        .collect();
    let support: Vec<serde_json::Value> = steps
        .iter()
        .map(|(s, u)| serde_json::json!([s, row_mean(m, u, 0), row_mean(m, u, nx - 1)]))
        .collect();
    let mut status = serde_json::json!({
        "format": 1, "outcome": "converged", "converged": true,
        "steps": steps.last().unwrap().0, "residual": 1e-7, "particles": m.particles.len(),
        "bonds": m.bonds.len(), "workers": 1, "dt_s": 1e-7,
        "load_wall_force_n": [0.0, 0.0, -load], "history": history,
        "setup_time_s": 0.1, "relax_time_s": 0.2, "wall_time_s": 0.4
    });
    if settlements {
        status["support_history"] = support.into();
    }
    std::fs::write(dir.join("status.json"), status.to_string()).unwrap();
    let mut rows = String::from("id,ux_m,uy_m,uz_m,rx_rad,ry_rad,rz_rad\n");
    for (k, u) in steps.last().unwrap().1.iter().enumerate() {
        rows += &format!("{k},{:?},{:?},{:?},0.0,0.0,0.0\n", u[0], u[1], u[2]);
    }
    std::fs::write(dir.join("displacements.csv"), rows).unwrap();
}

#[test]
fn the_history_is_settled_as_the_final_answer_is() {
    let m = Beam::paper("parallel-bond", 12, 2, 3).model();
    let (a, sl, sr) = (2.0e-6, -3.0e-8, -5.0e-8);
    let steps = vec![
        (50, field(&m, a / 2.0, sl / 2.0, sr / 2.0)),
        (100, field(&m, a, sl, sr)),
    ];
    let dir = tempfile::tempdir().unwrap();
    write_run(dir.path(), &m, &steps, true);
    let out = esys::read_output(&m, dir.path()).unwrap();
    let (want_half, want) = (expected(&m, a / 2.0), expected(&m, a));
    // The settlement is a real share of ESyS's own number here (~2e-2).
    let unsettled = raw(&m, &steps[1].1);
    assert!(
        (unsettled - want).abs() > 1e-3 * want,
        "{unsettled} vs {want}"
    );
    let h = &out.status.history;
    assert_eq!(h.len(), 2);
    assert_eq!(h[0].0, 50);
    assert!(
        (h[0].1.unwrap() - want_half).abs() <= 1e-12 * want_half,
        "{h:?}"
    );
    assert_eq!(h[1].0, 100);
    assert!((h[1].1.unwrap() - want).abs() <= 1e-12 * want, "{h:?}");
    // The final answer, settled the same way, is the same number.
    let mut u = out.displacement_m.clone();
    let mut rot = out.rotation_rad.clone();
    esys::remove_support_motion(&m, &mut u, Some(&mut rot));
    let measured = midspan_deflection_m(&m, &u);
    assert!(
        (measured - want).abs() <= 1e-12 * want,
        "{measured} vs {want}"
    );
}

#[test]
fn a_driver_without_settlements_leaves_the_history_as_esys_measured_it() {
    let m = Beam::paper("parallel-bond", 12, 2, 3).model();
    let steps = vec![(100, field(&m, 2.0e-6, -3.0e-8, -5.0e-8))];
    let dir = tempfile::tempdir().unwrap();
    write_run(dir.path(), &m, &steps, false);
    let out = esys::read_output(&m, dir.path()).unwrap();
    assert_eq!(out.status.history, vec![(100, Some(raw(&m, &steps[0].1)))]);
}
