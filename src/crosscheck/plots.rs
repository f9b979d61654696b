//! The SVG plots of one case of the agreement report: deflection along the span, each engine's
//! difference to the reference along the span (log scale), a load case's own quantity along the
//! span (the twist, the axial displacement) and its difference likewise, sigma11 through the
//! depth with the linear Eq. 8 profile, and time against error.

use super::compare::reference_record;
use super::record::{RunRecord, RunStatus};
use super::CaseReport;
use crate::error::Result;
use crate::report::plot::{Chart, Mark};
use std::path::Path;

/// Smallest value a log-scale axis shows (differences below it are drawn there).
const LOG_FLOOR: f64 = 1e-16;

/// File name of a case's plot `what` (e.g. "deflection").
pub fn plot_file(case_id: &str, what: &str) -> String {
    crate::names::path_component(&format!("{case_id}_{what}.svg"))
}

/// Writes the case's plots into `dir` (none when no engine ran).
pub fn write_plots(dir: &Path, c: &CaseReport) -> Result<()> {
    for (what, chart) in charts(c) {
        chart.write_svg(&dir.join(plot_file(&c.case.id, what)))?;
    }
    Ok(())
}

/// The case's charts by name ("deflection", "deflection_difference", "case_profile",
/// "case_profile_difference", "sigma11", "time_error"); a chart with nothing to draw is left
/// out, and all are when no engine ran.
pub fn charts(c: &CaseReport) -> Vec<(&'static str, Chart)> {
    let ran: Vec<&RunRecord> = c
        .records
        .iter()
        .filter(|r| r.status == RunStatus::Ran)
        .collect();
    if ran.is_empty() {
        return Vec::new();
    }
    let mut out = Vec::new();
    let id = &c.case.id;
    let reference = reference_record(&c.case, &c.records);

    let mut defl = Chart::new(
        &format!("{id}: deflection along the span"),
        "x (mm)",
        "downward displacement of the bottom layer (mm)",
    );
    for (k, r) in ran.iter().enumerate() {
        let pts = r
            .deflection_profile
            .iter()
            .map(|&(x, d)| (x * 1e3, d * 1e3))
            .collect();
        defl = defl.series(
            &r.engine,
            pts,
            if k == 0 { Mark::Line } else { Mark::Points },
        );
    }
    out.push(("deflection", defl));

    if let Some(reference) = reference {
        let diff = Chart::new(
            &format!("{id}: difference to {} along the span", reference.engine),
            "x (mm)",
            &format!(
                "|u(x) - u_{}(x)| / |u_{} at midspan|",
                reference.engine, reference.engine
            ),
        )
        .log_y();
        let curves = ran
            .iter()
            .filter(|r| r.engine != reference.engine)
            .map(|r| {
                let d = profile_difference(
                    &r.deflection_profile,
                    &reference.deflection_profile,
                    reference.deflection_m,
                );
                (r.engine.as_str(), d)
            });
        if let Some(diff) = difference_chart(diff, curves) {
            out.push(("deflection_difference", diff));
        }
    }

    if let Some(charts) = case_profile_charts(id, &ran, reference) {
        out.extend(charts);
    }

    let mut sig = Chart::new(
        &format!("{id}: sigma11 through the depth at midspan"),
        "sigma11 (kPa)",
        "height above mid-plane z (mm)",
    );
    if let Some(t) = &c.theory {
        // Eq. 8 gives the outer fibre; beam theory is linear in z.
        let h = t.height_m;
        sig = sig.series(
            "Eq. 8, linear in z",
            vec![
                (-t.eq8_pa * 1e-3, -h / 2.0 * 1e3),
                (t.eq8_pa * 1e-3, h / 2.0 * 1e3),
            ],
            Mark::DashedLine,
        );
    }
    for r in &ran {
        let pts = r
            .sigma11_layers_pa
            .iter()
            .zip(&r.layer_z_m)
            .map(|(&s, &z)| (s * 1e-3, z * 1e3))
            .collect();
        sig = sig.series(&r.engine, pts, Mark::LineAndPoints);
    }
    out.push(("sigma11", sig));

    let series = time_error_series(c);
    if !series.is_empty() {
        let mut te = Chart::new(
            &format!("{id}: time against error"),
            "wall time (s)",
            &format!(
                "|deflection - reference| / reference ({})",
                reference.map_or("none", |r| r.engine.as_str())
            ),
        )
        .log_y();
        for s in series {
            te = te.series(&s.label, s.points, s.mark);
        }
        out.push(("time_error", te));
    }
    out
}

/// The load case's own quantity along the span (`measure::loadcase::CaseProfile`: the twist,
/// the axial displacement) of every engine that ran, and each one's difference to the
/// reference's along the span over the reference's largest value (log scale); None when no run
/// has a profile.
fn case_profile_charts(
    id: &str,
    ran: &[&RunRecord],
    reference: Option<&RunRecord>,
) -> Option<Vec<(&'static str, Chart)>> {
    let quantity = ran
        .iter()
        .find_map(|r| r.case_profile.as_ref())?
        .quantity
        .clone();
    let mut along = Chart::new(
        &format!("{id}: {quantity} along the span"),
        "x (mm)",
        &quantity,
    );
    for (k, r) in ran.iter().enumerate() {
        let Some(p) = &r.case_profile else { continue };
        let pts = p.points.iter().map(|&(x, v)| (x * 1e3, v)).collect();
        along = along.series(
            &r.engine,
            pts,
            if k == 0 { Mark::Line } else { Mark::Points },
        );
    }
    let mut out = vec![("case_profile", along)];
    let reference_profile = reference.and_then(|r| r.case_profile.as_ref().map(|p| (r, p)));
    if let Some((reference, rp)) = reference_profile {
        let largest = rp.points.iter().map(|p| p.1.abs()).fold(0.0, f64::max);
        let diff = Chart::new(
            &format!("{id}: {quantity}, difference to {}", reference.engine),
            "x (mm)",
            &format!("|q(x) - q_{0}(x)| / max |q_{0}|", reference.engine),
        )
        .log_y();
        let curves = ran.iter().filter_map(|r| {
            let p = r.case_profile.as_ref()?;
            (r.engine != reference.engine).then(|| {
                let d = profile_difference(&p.points, &rp.points, Some(largest));
                (r.engine.as_str(), d)
            })
        });
        if let Some(diff) = difference_chart(diff, curves) {
            out.push(("case_profile_difference", diff));
        }
    }
    Some(out)
}

/// `chart` with one curve per (engine, difference along the span in m): x in mm, the difference
/// floored at the log axis' floor; None when no curve has a point.
fn difference_chart<'a>(
    chart: Chart,
    curves: impl Iterator<Item = (&'a str, Vec<(f64, f64)>)>,
) -> Option<Chart> {
    let mut chart = chart;
    let mut any = false;
    for (engine, d) in curves {
        let pts: Vec<(f64, f64)> = d
            .into_iter()
            .map(|(x, e)| (x * 1e3, e.max(LOG_FLOOR)))
            .collect();
        if !pts.is_empty() {
            chart = chart.series(engine, pts, Mark::LineAndPoints);
            any = true;
        }
    }
    any.then_some(chart)
}

/// Largest relative gap between a history's last point and its run's measured deflection for
/// the two to count as the same answer. Histories are written to 17 digits (LIGGGHTS' and
/// LAMMPS' thermo `%.17g`, the drivers' `repr`) and averaged in another order than `measure`
/// (~1e-15 apart); a history measured another way (ESyS's before the soft supports' settlement
/// was removed from it) is ~5e-5 apart.
pub const HISTORY_MATCH: f64 = 1e-9;

/// How a run's deflection history ends against its measured answer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum HistoryEnd {
    /// No history, or no measured deflection.
    Empty,
    /// The last point is at the final step and holds the measured deflection.
    Matches,
    /// The last point is at another step than the final one (the history was sampled).
    NotAtFinalStep { step: u64 },
    /// The last point is at the final step and holds another deflection than the measured one.
    Differs {
        step: u64,
        last_m: f64,
        measured_m: f64,
    },
}

/// Whether the last point of `r`'s history is its measured deflection ([`HISTORY_MATCH`]).
pub fn history_end(r: &RunRecord) -> HistoryEnd {
    let (Some(&(step, last_m)), Some(measured_m)) = (r.history.last(), r.deflection_m) else {
        return HistoryEnd::Empty;
    };
    if r.steps != Some(step) {
        return HistoryEnd::NotAtFinalStep { step };
    }
    let scale = measured_m.abs().max(f64::MIN_POSITIVE);
    if (last_m - measured_m).abs() <= HISTORY_MATCH * scale {
        HistoryEnd::Matches
    } else {
        HistoryEnd::Differs {
            step,
            last_m,
            measured_m,
        }
    }
}

/// One curve of the time-against-error plot.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    pub engine: String,
    pub label: String,
    /// (wall time in s, |deflection - reference| / |reference|), floored at the log axis' floor.
    pub points: Vec<(f64, f64)>,
    pub mark: Mark,
}

/// The time-against-error curves of a case: per run that ran, the relative difference of its
/// deflection to the reference's over its wall time (steps spread evenly over it). Every curve
/// ends at the run's final state with the difference of its measured answer, the value its
/// summary column shows: a history that ends earlier gets the final answer appended; a history
/// that does not hold the measured answer at the final step ([`HistoryEnd::Differs`]) is not
/// drawn, only the final answer, labelled so, as for a run without a history. A direct solve
/// (no steps) is one point.
pub fn time_error_series(c: &CaseReport) -> Vec<Series> {
    let Some(reference) = reference_record(&c.case, &c.records).and_then(|r| r.deflection_m) else {
        return Vec::new();
    };
    let error = |d: f64| ((d - reference) / reference).abs().max(LOG_FLOOR);
    let mut out = Vec::new();
    for r in c.records.iter().filter(|r| r.status == RunStatus::Ran) {
        let (Some(d), Some(wall)) = (r.deflection_m, r.wall_time_s) else {
            continue;
        };
        let Some(steps) = r.steps else {
            out.push(Series {
                engine: r.engine.clone(),
                label: format!("{} (direct)", r.engine),
                points: vec![(wall, error(d))],
                mark: Mark::Points,
            });
            continue;
        };
        let per_step = wall / steps.max(1) as f64;
        // A run of no step (a warm start at its own answer) ends at its wall time too.
        let at = |step: u64| {
            if steps == 0 {
                wall
            } else {
                step as f64 * per_step
            }
        };
        match history_end(r) {
            HistoryEnd::Empty => out.push(Series {
                engine: r.engine.clone(),
                label: format!("{} (final answer; no history)", r.engine),
                points: vec![(at(steps), error(d))],
                mark: Mark::Points,
            }),
            HistoryEnd::Differs { .. } => out.push(Series {
                engine: r.engine.clone(),
                label: format!(
                    "{} (final answer; its history is measured another way)",
                    r.engine
                ),
                points: vec![(at(steps), error(d))],
                mark: Mark::Points,
            }),
            HistoryEnd::Matches | HistoryEnd::NotAtFinalStep { .. } => {
                let mut points: Vec<(f64, f64)> = r
                    .history
                    .iter()
                    .filter(|&&(s, _)| s < steps)
                    .map(|&(s, h)| (at(s), error(h)))
                    .collect();
                points.push((at(steps), error(d)));
                out.push(Series {
                    engine: r.engine.clone(),
                    label: r.engine.clone(),
                    points,
                    mark: Mark::Line,
                });
            }
        }
    }
    out
}

/// |u(x) - u_ref(x)| / |u_ref at midspan| at every x of `profile` (x in m, u in m) that lies within
/// the reference profile's span; u_ref is interpolated linearly between its points. Empty when
/// the reference has fewer than two points or its midspan deflection is zero or missing.
pub fn profile_difference(
    profile: &[(f64, f64)],
    reference: &[(f64, f64)],
    reference_midspan_m: Option<f64>,
) -> Vec<(f64, f64)> {
    let Some(scale) = reference_midspan_m.map(f64::abs).filter(|s| *s > 0.0) else {
        return Vec::new();
    };
    let mut refs: Vec<(f64, f64)> = reference
        .iter()
        .copied()
        .filter(|(x, u)| x.is_finite() && u.is_finite())
        .collect();
    refs.sort_by(|a, b| a.0.total_cmp(&b.0));
    if refs.len() < 2 {
        return Vec::new();
    }
    let (lo, hi) = (refs[0].0, refs[refs.len() - 1].0);
    let tol = 1e-9 * (hi - lo).abs().max(f64::MIN_POSITIVE);
    profile
        .iter()
        .filter(|(x, u)| x.is_finite() && u.is_finite() && *x >= lo - tol && *x <= hi + tol)
        .map(|&(x, u)| {
            let k = refs.partition_point(|p| p.0 < x).clamp(1, refs.len() - 1);
            let ((x0, u0), (x1, u1)) = (refs[k - 1], refs[k]);
            let t = if x1 > x0 { (x - x0) / (x1 - x0) } else { 0.0 };
            let u_ref = u0 + t * (u1 - u0);
            (x, (u - u_ref).abs() / scale)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn difference_on_the_same_points_is_pointwise_over_the_midspan_value() {
        // u_ref = x (1 - x) on [0, 1], midspan 0.25; u = u_ref + 1e-6 x.
        let xs: Vec<f64> = (0..=10).map(|k| k as f64 / 10.0).collect();
        let reference: Vec<(f64, f64)> = xs.iter().map(|&x| (x, x * (1.0 - x))).collect();
        let profile: Vec<(f64, f64)> = xs.iter().map(|&x| (x, x * (1.0 - x) + 1e-6 * x)).collect();
        let d = profile_difference(&profile, &reference, Some(0.25));
        assert_eq!(d.len(), 11);
        for (&(x, e), &x0) in d.iter().zip(&xs) {
            assert_eq!(x, x0);
            assert!((e - 4e-6 * x).abs() < 1e-15, "x {x}: {e}");
        }
    }

    #[test]
    fn difference_interpolates_the_reference_and_drops_points_outside_it() {
        // A linear reference is interpolated exactly: u = 2x against u_ref = 2x -> zero.
        let reference = vec![(0.0, 0.0), (1.0, 2.0), (2.0, 4.0)];
        let profile = vec![(0.5, 1.0), (1.5, 3.0 + 0.02), (2.5, 5.0)];
        let d = profile_difference(&profile, &reference, Some(-2.0));
        assert_eq!(d.len(), 2, "x = 2.5 is beyond the reference: {d:?}");
        assert!(d[0].1.abs() < 1e-15);
        assert!((d[1].1 - 0.01).abs() < 1e-15);
    }

    #[test]
    fn no_difference_without_a_usable_reference() {
        let p = vec![(0.0, 1.0), (1.0, 1.0)];
        assert!(profile_difference(&p, &p, None).is_empty());
        assert!(profile_difference(&p, &p, Some(0.0)).is_empty());
        assert!(profile_difference(&p, &p[..1], Some(1.0)).is_empty());
    }
}
