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
        Some((stop, step)) if !stop.converged() => {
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
            let what = if *stop == Stop::Stalled {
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

/// Ok for the central-force lattice with central springs only; otherwise why not: the bond
/// model needs rotational bonds, and `no_rotational_bond` says why the code has none.
pub fn supports_central(
    model: &Model,
    no_rotational_bond: &str,
) -> std::result::Result<(), String> {
    if model.bond_model != crate::model::BondModel::Central {
        return Err(format!(
            "the {} model needs rotational bonds (shear, bending, twisting springs), and \
             {no_rotational_bond}; run this scene on native-implicit or yade, or use bond model \
             \"central\"",
            model.bond_model.name()
        ));
    }
    match model.bonds.iter().position(|b| {
        let s = b.stiffness;
        s.ks_n_per_m != 0.0 || s.kb_nm_per_rad != 0.0 || s.kt_nm_per_rad != 0.0
    }) {
        Some(k) => Err(format!(
            "bond {k} has shear, bending or twisting stiffness, which bond_style harmonic \
             cannot carry"
        )),
        None => Ok(()),
    }
}

/// The run options both codes check before anything runs: a time limit > 0 s, >= 1 MPI rank.
pub fn check_run_options(opts: &RunOptions) -> Result<()> {
    if !(opts.time_limit_s.is_finite() && opts.time_limit_s > 0.0) {
        return Err(Error::input(
            "--time-limit",
            "time_limit",
            format!("{} is out of range (accepted: > 0 s)", opts.time_limit_s),
        ));
    }
    if opts.mpi_ranks == 0 {
        return Err(Error::input(
            "--mpi",
            "mpi",
            "0 is out of range (accepted: >= 1)",
        ));
    }
    Ok(())
}
