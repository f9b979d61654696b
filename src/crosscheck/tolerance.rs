//! Tolerances derived from how each run stopped, not typed: an engine held to a reference may
//! differ from it by what the two residuals can move the measure, plus the reference's own error
//! estimate, plus (in the linear regime, for a geometrically exact engine against the
//! small-strain solve) the size of the terms small strain leaves out.
//!
//! For a measure m, with S_m its sensitivity to an unbalanced force (`measure::sensitivity`,
//! |dm|/|m| <= S_m |R|/|f|) and r_a, r_b the two runs' final relative residuals:
//!   tol_m = 2 S_m (r_a + r_b) + e_a + e_b + g + 1e-12,
//! the factor 2 covering the tangent of the loaded beam (off the small-strain K by the geometric
//! effect, ~1e-3 at the paper's load), e the runs' own error estimates (a path extrapolation's),
//! g = max |u_j - u_i| / L0 of the small-strain answer where a geometrically exact engine is held
//! to the small-strain solve (the relative size of the second-order terms), and 1e-12 the
//! rounding of the measures. A run whose residual is a change of displacement (ESyS's distance
//! to rest, r ~ max |du_i| / max |u_i|) has c = D_m r instead, D_m the measure's bound per unit
//! change of displacement (`Sensitivity::per_displacement`); that r is the stop's estimate of the
//! remaining error from the first mode's decay, not a bound, and the tolerance is as good as it.
//!
//! An engine that steps the incremental (path-dependent) parallel bond reaches the static answer
//! of its own loading path, not the quasi-static one it is held to. Its tolerance adds a path
//! term, [`PATH_SHARE`] of the law's path-dependent part on this beam: the largest relative
//! distance, over the deflection and the two layers' sigma11, between the quasi-static answer and
//! the total law's path-independent one (native-incremental against native-newton, both run in
//! the case). The share is measured, not derived: native-explicit's
//! default scheme (FIRE 2.0, the load ramped over half a period of the first mode) ends within
//! 0.063 of that part from the quasi-static answer on the seven beams of compare/beams.toml, and
//! YADE's (kinetic damping, the load ramped over one period) within 0.09; a sudden load ends 1-4
//! times the part away (docs/SOLVERS.md).

use super::case::{Case, Regime};
use super::record::RunRecord;
use crate::measure::sensitivity::Sensitivity;
use crate::result::{Kinematics, ResidualKind};

/// Safety factor on the small-strain bound.
pub const SAFETY: f64 = 2.0;

/// Relative rounding of a measure.
pub const ROUNDOFF: f64 = 1e-12;

/// The share of the path-dependent part of the law a stepped path may leave (see the module).
pub const PATH_SHARE: f64 = 0.15;

/// A typed tolerance this many times the derived one is flagged in the report.
pub const LOOSE_FACTOR: f64 = 10.0;

/// A derived tolerance with the terms it is made of.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Derived {
    pub value: f64,
    /// 2 (c_a + c_b): what the two residuals can move the measure by.
    pub convergence: f64,
    /// e_a + e_b.
    pub estimates: f64,
    /// The small-strain terms (linear regime only).
    pub geometric: f64,
    /// The path term (engines that step a path-dependent law only).
    pub path: f64,
}

impl Derived {
    pub fn describe(&self) -> String {
        let mut parts = vec![format!("residuals {:.1e}", self.convergence)];
        if self.estimates > 0.0 {
            parts.push(format!("error estimates {:.1e}", self.estimates));
        }
        if self.geometric > 0.0 {
            parts.push(format!("small-strain terms {:.1e}", self.geometric));
        }
        if self.path > 0.0 {
            parts.push(format!(
                "path term {:.1e} ({PATH_SHARE} x the law's path-dependent part)",
                self.path
            ));
        }
        parts.join(" + ")
    }
}

/// Why a run's residual cannot bound its measures (None: it can).
pub fn unusable_residual(r: &RunRecord) -> Option<String> {
    match r.residual {
        None => Some(format!("{} reported no residual", r.engine)),
        Some(v) if !v.is_finite() => Some(format!("{}'s residual is not finite", r.engine)),
        _ => None,
    }
}

/// What a run's residual can move `measure` by (relative): S_m r for an unbalanced force, D_m r
/// for a change of displacement.
fn convergence_term(
    s: &Sensitivity,
    r: &RunRecord,
    measure: crate::measure::Measure,
) -> Result<f64, String> {
    if let Some(why) = unusable_residual(r) {
        return Err(why);
    }
    let residual = r.residual.unwrap_or(0.0);
    let per = match r.residual_kind {
        ResidualKind::Force => s.of_measure(measure),
        ResidualKind::DisplacementChange => s.per_displacement.of_measure(measure),
    };
    let per = per.ok_or_else(|| match r.residual_kind {
        ResidualKind::Force => format!("{measure} is zero at this load: no relative bound"),
        ResidualKind::DisplacementChange => format!(
            "{measure} is zero at this load or depends on the rotations: {}'s change of \
             displacement does not bound it",
            r.engine
        ),
    })?;
    Ok(per * residual)
}

/// The tolerance derived for `a` held to the reference `b` on `measure` (None, with the reason,
/// when it cannot be derived). `path_part` is the law's path-dependent part of the measure
/// (relative) where `a` steps a path-dependent law; Err when it was needed and not measured.
pub fn derived(
    case: &Case,
    sensitivity: Option<&Sensitivity>,
    a: &RunRecord,
    b: &RunRecord,
    measure: crate::measure::Measure,
    path_part: Option<Result<f64, String>>,
) -> Result<Derived, String> {
    let s =
        sensitivity.ok_or_else(|| "the case's sensitivities could not be computed".to_string())?;
    let convergence =
        SAFETY * (convergence_term(s, a, measure)? + convergence_term(s, b, measure)?);
    let estimates = a.error_estimate.unwrap_or(0.0) + b.error_estimate.unwrap_or(0.0);
    let geometric = if case.regime == Regime::Linear
        && a.kinematics != b.kinematics
        && [a.kinematics, b.kinematics].contains(&Some(Kinematics::Linear))
    {
        s.strain_size
    } else {
        0.0
    };
    let path = match path_part {
        None => 0.0,
        Some(Ok(p)) => PATH_SHARE * p.abs(),
        Some(Err(why)) => return Err(why),
    };
    Ok(Derived {
        value: convergence + estimates + geometric + path + ROUNDOFF,
        convergence,
        estimates,
        geometric,
        path,
    })
}
