//! What the screen of a finished run of the LAMMPS family must show, each failure with its own
//! message.

use super::*;

/// An error of `code`'s engine.
pub fn engine_error(code: Code, message: impl Into<String>) -> Error {
    crate::engine::external::engine_error(code.engine, message)
}

/// The last `n` lines of a file, for error messages.
pub fn last_lines(path: &Path, n: usize) -> String {
    crate::engine::external::tail(path, n, " | ", Some("Histogram"))
}

/// Turns what the screen of `code` says into the first error that applies, if any.
pub fn check_screen(
    code: Code,
    screen: &Screen,
    status: ExitStatus,
    model: &Model,
    residual_floor: f64,
    dir: &Path,
) -> Result<()> {
    if let Some(c) = screen
        .chunks
        .iter()
        .find(|c| !c.deflection_m.is_finite() || !c.residual.is_finite())
    {
        return Err(engine_error(
            code,
            format!(
            "non-finite values at step {} (deflection {}, residual {}): the run blew up; lower \
             --set dt_factor",
            c.step, c.deflection_m, c.residual
        ),
        ));
    }
    if let Some(e) = screen.errors.iter().find(|e| e.contains("Bond atoms")) {
        return Err(engine_error(
            code,
            format!(
            "\"{e}\": bonded atoms left the reach of their partner, either a blow-up (time step \
             too large: lower --set dt_factor) or bonds longer than the ghost cutoff \
             (`{}` in {DECK_FILE})",
            code.ghost_cutoff_command
        ),
        ));
    }
    if let Some(e) = screen.errors.first() {
        return Err(engine_error(
            code,
            format!("{} stopped with \"{e}\"", code.label),
        ));
    }
    if !status.success() {
        return Err(engine_error(
            code,
            format!(
                "{} exited with {status} and no ERROR line; last lines of {SCREEN_FILE}: {}; \
             of {STDERR_FILE}: {}",
                code.label,
                last_lines(&dir.join(SCREEN_FILE), 3),
                last_lines(&dir.join(STDERR_FILE), 3)
            ),
        ));
    }
    if let Some(n) = screen.atoms.filter(|&n| n != model.particles.len()) {
        return Err(engine_error(
            code,
            format!(
                "atom count differs: {} read {n} atoms, the model has {}",
                code.label,
                model.particles.len()
            ),
        ));
    }
    if let Some(n) = screen.bonds.filter(|&n| n != model.bonds.len()) {
        return Err(engine_error(
            code,
            format!(
                "bond count differs: {} read {n} bonds, the model has {}",
                code.label,
                model.bonds.len()
            ),
        ));
    }
    match &screen.done {
        None => Err(engine_error(
            code,
            format!(
            "the deck's loop did not finish (no BBR-DONE line in {SCREEN_FILE}: truncated output); \
             last lines: {}",
            last_lines(&dir.join(SCREEN_FILE), 3)
        ),
        )),
        Some((reason, step)) if reason != "converged" => {
            let last = screen
                .chunks
                .last()
                .map(|c| {
                    format!(
                        "last relative change {:.3e}, fnorm/|load| {:.3e}",
                        c.change, c.residual
                    )
                })
                .unwrap_or_default();
            let what = if reason == "stalled" {
                "the minimizer stopped making progress (try a smaller --set dmax_m)"
            } else {
                "max_steps reached (raise --set max_steps)"
            };
            Err(engine_error(
                code,
                format!(
                "not converged after {step} steps: {what}; {last}. The residual cannot fall much \
                 below ~{residual_floor:.1e} at this load (double-precision absolute coordinates): \
                 loosen --set residual or raise --load-scale if it is stuck there"
            ),
            ))
        }
        Some(_) if !screen.ended => Err(engine_error(
            code,
            format!(
                "output is truncated: the deck converged but never reached its end (no BBR-END in \
             {SCREEN_FILE})"
            ),
        )),
        Some(_) => Ok(()),
    }
}
