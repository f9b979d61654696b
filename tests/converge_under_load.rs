//! The verdict does not depend on how busy the machine is (issue 21, item 3): the quick suite's
//! full-load parallel-bond case (40 x 5 x 4 balls; native-explicit against YADE, which runs the
//! kinetic damping and scaled masses of its defaults) runs once on the otherwise idle machine and
//! once beside busy loops, four per core, which this test starts and stops itself (threads of this
//! process, each also ending on its own after `BUSY_LIMIT`). Same verdict per row, same steps;
//! only the wall time may grow. Needs YADE: `cargo test --features crosscheck`.
#![cfg(feature = "crosscheck")]

use bbr_dem::crosscheck::{self, compare, record::RunRecord, suite::Suite};
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

const CASE: &str = "parallel_full";
const ENGINES: [&str; 2] = ["native-explicit", "yade"];
/// Busy loops per core.
const BUSY_PER_CORE: usize = 4;
/// No busy loop outlives this, whatever happens to the test.
const BUSY_LIMIT: Duration = Duration::from_secs(900);

fn run_case() -> (Vec<RunRecord>, Vec<(String, compare::Verdict)>) {
    let suite = Suite::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("compare/quick.toml"))
        .expect("quick suite");
    let case = suite
        .cases
        .iter()
        .find(|c| c.id == CASE)
        .expect("case in quick.toml");
    let model = crosscheck::case_model(case).expect("scene of the case");
    // The two engines and the runs their rows need (the quasi-static path they are held to and
    // the total law's solve that sizes their path term), as the suite runs them; not ESyS.
    let engines: Vec<String> = crosscheck::reference::engines_to_run(case, model.bond_model)
        .into_iter()
        .filter(|e| ENGINES.contains(&e.as_str()) || e.starts_with("native-"))
        .collect();
    let records: Vec<RunRecord> = engines
        .iter()
        .map(|e| crosscheck::run_engine(case, &model, e, None, false))
        .collect();
    let mut cr = crosscheck::case_report(case, &model);
    cr.records = records.clone();
    cr.complete = true;
    let verdicts = crosscheck::case_rows(&cr)
        .into_iter()
        .filter(|r| ENGINES.contains(&r.a.as_str()))
        .map(|r| (format!("{} {} {}", r.a, r.b, r.measure), r.verdict))
        .collect();
    (records, verdicts)
}

/// Busy threads until `stop` is set (or `BUSY_LIMIT` passed).
fn busy(n: usize, stop: &Arc<AtomicBool>) -> Vec<std::thread::JoinHandle<u64>> {
    (0..n)
        .map(|_| {
            let stop = Arc::clone(stop);
            std::thread::spawn(move || {
                let start = Instant::now();
                let mut x: u64 = 1;
                while !stop.load(Ordering::Relaxed) && start.elapsed() < BUSY_LIMIT {
                    for _ in 0..10_000 {
                        x = x.wrapping_mul(6364136223846793005).wrapping_add(1);
                    }
                }
                x
            })
        })
        .collect()
}

#[test]
fn the_verdict_is_the_same_beside_busy_processes_only_slower() {
    let t0 = Instant::now();
    let (idle, idle_verdicts) = run_case();
    let idle_s = t0.elapsed().as_secs_f64();
    for r in &idle {
        assert!(
            r.steps.is_some(),
            "{}: did not run: {:?}",
            r.engine,
            r.reason
        );
    }
    assert!(
        idle_verdicts
            .iter()
            .any(|(_, v)| *v == compare::Verdict::Pass),
        "no row held to a tolerance: {idle_verdicts:?}"
    );

    let cores = std::thread::available_parallelism().map_or(2, |n| n.get());
    let stop = Arc::new(AtomicBool::new(false));
    let loops = busy(BUSY_PER_CORE * cores, &stop);
    let t1 = Instant::now();
    let outcome = std::panic::catch_unwind(run_case);
    let busy_s = t1.elapsed().as_secs_f64();
    stop.store(true, Ordering::Relaxed);
    for h in loops {
        h.join().expect("busy loop");
    }
    let (loaded, loaded_verdicts) = outcome.expect("the run beside the busy loops");

    eprintln!(
        "{CASE}: idle {idle_s:.1} s, beside {} busy loops {busy_s:.1} s; steps {:?} and {:?}",
        BUSY_PER_CORE * cores,
        idle.iter().map(|r| r.steps).collect::<Vec<_>>(),
        loaded.iter().map(|r| r.steps).collect::<Vec<_>>()
    );
    assert_eq!(idle_verdicts, loaded_verdicts);
    for (a, b) in idle.iter().zip(&loaded) {
        // Both engines are deterministic for a fixed thread count: the same steps, the same
        // residual; the verdict rests on those, not on the wall time.
        assert_eq!(a.steps, b.steps, "{}", a.engine);
        assert_eq!(a.residual, b.residual, "{}", a.engine);
    }
}
