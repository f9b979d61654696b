//! The order a suite's engine runs start in: longest first, so that the slots finish together,
//! and the estimate behind the progress line's ETA.
//!
//! A run's estimate is its wall time in the previous report of the same suite in the same output
//! directory when there is one (what a nightly job or a re-run of the main job has), else its
//! bonds times a cost per bond of its kind: an outside code's relaxation, a native time-stepping
//! run, or a native static solve (rough figures from the main job: the ordering only needs their
//! ranks to be right).

use super::case::Case;
use super::Report;
use crate::engine;
use crate::model::Model;
use std::collections::HashMap;
use std::path::Path;

/// Seconds per bond of a run with no history: an outside code's relaxation (YADE 1.6e-2 on the
/// paper row, LIGGGHTS CG 5.4e-4 on the 556,799-bond beam, ESyS 6e-2 on the paper row).
pub const OUTSIDE_S_PER_BOND: f64 = 5e-3;
/// A native time-stepping run (native-explicit: 2e-4 on the paper central beam).
pub const NATIVE_STEPPING_S_PER_BOND: f64 = 2e-4;
/// A native static solve (native-newton: 3e-5 on the paper central beam).
pub const STATIC_S_PER_BOND: f64 = 3e-5;

/// Wall times of the runs of an earlier report of the same suite.
#[derive(Debug, Default)]
pub struct Estimates {
    previous_s: HashMap<(String, String), f64>,
}

impl Estimates {
    /// The wall times in `dir/report.json` if it is a report of `suite_name`; none otherwise.
    pub fn from_previous(dir: &Path, suite_name: &str) -> Estimates {
        let previous: Option<Report> = std::fs::read_to_string(dir.join("report.json"))
            .ok()
            .and_then(|t| serde_json::from_str(&t).ok());
        let mut previous_s = HashMap::new();
        if let Some(rep) = previous.filter(|r| r.suite == suite_name) {
            for c in &rep.cases {
                for r in &c.records {
                    if let Some(t) = r.wall_time_s {
                        previous_s.insert((c.case.id.clone(), r.engine.clone()), t);
                    }
                }
            }
        }
        Estimates { previous_s }
    }

    /// The estimated wall time (s) of `engine` on `case` of `model`.
    pub fn of(&self, case: &Case, model: &Model, engine: &str) -> f64 {
        if let Some(t) = self.previous_s.get(&(case.id.clone(), engine.to_string())) {
            return *t;
        }
        let per_bond = match engine::capabilities(engine) {
            Some(c) if c.external => OUTSIDE_S_PER_BOND,
            Some(c) if c.static_solve => STATIC_S_PER_BOND,
            Some(_) => NATIVE_STEPPING_S_PER_BOND,
            None => 0.0,
        };
        per_bond * model.bonds.len() as f64
    }

    /// Whether any estimate came from an earlier report.
    pub fn from_history(&self) -> bool {
        !self.previous_s.is_empty()
    }
}

/// Sorts `jobs` (index into `estimates_s`) longest first; ties keep the suite's order.
pub fn longest_first<T>(jobs: &mut [(T, f64)]) {
    jobs.sort_by(|a, b| b.1.total_cmp(&a.1));
}

/// The estimated time left (s) with `slots` runs at a time: the work left shared over the slots,
/// but never less than the longest run still to go.
pub fn eta_s(left_s: &[f64], slots: usize) -> f64 {
    let total: f64 = left_s.iter().sum();
    let longest = left_s.iter().copied().fold(0.0, f64::max);
    (total / slots.max(1) as f64).max(longest)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn longest_runs_start_first_and_ties_keep_their_order() {
        let mut jobs = vec![("a", 1.0), ("b", 5.0), ("c", 1.0), ("d", 3.0)];
        longest_first(&mut jobs);
        let order: Vec<&str> = jobs.iter().map(|j| j.0).collect();
        assert_eq!(order, ["b", "d", "a", "c"]);
    }

    #[test]
    fn the_eta_shares_the_work_over_the_slots_but_waits_for_the_longest_run() {
        assert_eq!(eta_s(&[4.0, 4.0, 4.0, 4.0], 2), 8.0);
        assert_eq!(eta_s(&[10.0, 1.0], 2), 10.0);
        assert_eq!(eta_s(&[], 2), 0.0);
    }
}
