//! LIGGGHTS throughput and time to solution on central-force beams, both static methods:
//! `cargo bench --bench liggghts` (needs `apt-get install liggghts`). Prints, per scene and
//! method, the median over BBR_BENCH_REPEATS runs (default 3) of the LIGGGHTS wall time, and
//! the steps or iterations, ns per bond per step (LIGGGHTS loop time), the stopping figures
//! and the agreement with the exact small-strain solve at the same (linear-regime) load.

use bbr_dem::engine::liggghts::Liggghts;
use bbr_dem::engine::{self, RunOptions};
use bbr_dem::measure::Measures;
use bbr_dem::model::spec::Scene;
use bbr_dem::model::Model;
use bbr_dem::solver::implicit;

fn beam(nx: usize, ny: usize, nz: usize) -> Model {
    let s = Scene::from_toml(
        &format!(
            "name = \"central {nx}x{ny}x{nz}\"\n[lattice]\nnx = {nx}\nny = {ny}\nnz = {nz}\nspacing_m = 0.0005\n\
             [material]\nyoungs_modulus_pa = 192.8e6\ndensity_kg_m3 = 1030.0\n\
             [bond]\nmodel = \"central\"\n[load]\ntotal_force_n = 0.98\n"
        ),
        "bench",
    )
    .unwrap();
    Model::from_scene(&s).unwrap()
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    if std::process::Command::new("liggghts")
        .arg("-h")
        .output()
        .is_err()
        && std::env::var_os(bbr_dem::engine::liggghts::EXECUTABLE_ENV).is_none()
    {
        println!("liggghts is not installed (apt-get install liggghts): nothing to measure");
        return;
    }
    let repeats: usize = std::env::var("BBR_BENCH_REPEATS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(3);
    let cases = [(beam(20, 3, 4), 1e-5, repeats), (beam(80, 8, 6), 1e-4, 1)];
    println!("scene | load scale | method | LIGGGHTS wall s (median) | steps | ns/bond/step | last change | residual | deflection vs exact | sigma11 bottom vs exact");
    for (model, scale, n) in cases {
        let model = model.with_load_scale(scale);
        let exact = Measures::of(&model, &implicit::solve(&model).unwrap());
        for method in ["relax", "minimize"] {
            let mut walls = Vec::new();
            let mut last = None;
            for _ in 0..n {
                let opts = RunOptions {
                    time_limit_s: 1800.0,
                    settings: [("method".to_string(), method.to_string())]
                        .into_iter()
                        .collect(),
                    ..Default::default()
                };
                let r = engine::run(&Liggghts::default(), &model, &opts).unwrap();
                walls.push(r.outside.as_ref().unwrap().process_wall_s);
                last = Some(r);
            }
            let r = last.unwrap();
            let m = Measures::of(&model, &r);
            println!(
                "{} ({} bonds) | {scale:e} | {method} | {:.2} | {} | {:.1} | {:.2e} | {:.2e} | {:+.2e} | {:+.2e}",
                model.name,
                model.bonds.len(),
                median(walls),
                r.convergence.steps.unwrap(),
                r.outside.as_ref().unwrap().ns_per_bond_step.unwrap(),
                r.outside.as_ref().unwrap().last_relative_change.unwrap(),
                r.convergence.residual.unwrap(),
                (m.deflection_m - exact.deflection_m) / exact.deflection_m,
                (m.sigma11_bottom_pa - exact.sigma11_bottom_pa) / exact.sigma11_bottom_pa,
            );
        }
    }
}
