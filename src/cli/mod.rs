//! The command line: one file per subcommand.

mod bbr;
pub mod bench;
mod calibrate;
mod crosscheck;
mod fail;
mod fit;
mod load_steps;
mod mutate;
mod run;
mod study;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "bbr-dem",
    version,
    about = "Bonded-particle DEM of the Bending Beam Rheometer test, cross-checked against YADE, LIGGGHTS, ESyS-Particle and LAMMPS",
    long_about = "Builds the paper's bonded-particle beam from a scene file (TOML), solves it with the native \
                  engines or runs it on YADE, LIGGGHTS, ESyS-Particle or LAMMPS, and measures midspan deflection, sigma11 and S (Eq. 14) \
                  against beam theory."
)]
pub struct Cli {
    /// Worker threads (default: all cores; accepted: 1 to 8 per core, or to 64 if that is more).
    #[arg(long, global = true, allow_negative_numbers = true, value_parser = threads)]
    pub threads: Option<usize>,
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand)]
pub enum Command {
    /// Solve one scene on one engine; write result.json, particles.csv, bonds.csv, beam.vtk.
    Run(run::RunArgs),
    /// Load a scene with bond strengths to failure (slip, breakage, new contacts); write the
    /// load-deflection curve, failure.json, the broken bonds (CSV, VTK) and the energy balance.
    #[command(long_about = fail::LONG_ABOUT)]
    Fail(fail::FailArgs),
    /// Benchmarks (throughput, time to tolerance).
    Bench(bench::BenchArgs),
    /// Run a cross-check suite on every engine it names; write the agreement report.
    Crosscheck(crosscheck::CrosscheckArgs),
    /// Plant faults in what each outside engine of a suite reads or returns, run the suite once
    /// per fault, and write the table of what it caught (mutations.md, mutations.json).
    Mutate(mutate::MutateArgs),
    /// The wrapper `mutate` puts in front of an outside code: plants a fault in the run
    /// directory, then runs the real program.
    #[command(hide = true)]
    Plant(mutate::PlantArgs),
    /// Fit Generalized Maxwell / Burgers / Generalized Kelvin models to BBR data (Tables 2-3,
    /// Figs. 6-7); write fit.json, fit.csv, fit.svg and one <model>.json per model.
    Fit(fit::FitArgs),
    /// Simulated BBR test: key-time solves with E(t) on one factorization, S(t) (Eq. 14),
    /// m(60), the Superpave check, and the true creep run of the same beam.
    Bbr(bbr::BbrArgs),
    /// The alpha calibration of Fig. 3 under each reading of Eqs. 6-7 and of Eq. 14's
    /// dimensions, against the homogenised closed form.
    Calibrate(calibrate::CalibrateArgs),
    /// Studies across engines: `speed-error SUITE` (time, memory and error of every engine and
    /// setting) and `stability` (hard cases, each with its defined outcome checked).
    Study(study::StudyArgs),
}

pub use crate::result::EXIT_NOT_CONVERGED;

fn threads(text: &str) -> Result<usize, String> {
    crate::model::limits::worker_count(text, "--threads", crate::model::limits::max_threads())
}

/// `--mpi`: 1 to 4096 ranks (a negative number is read as a number, so the message gives the
/// range instead of clap's "unexpected argument").
pub(crate) fn mpi_ranks(text: &str) -> Result<usize, String> {
    crate::model::limits::worker_count(text, "--mpi", 4096)
}

/// `--jobs`: engine runs at once, bounded like `--threads`.
pub(crate) fn jobs(text: &str) -> Result<usize, String> {
    crate::model::limits::worker_count(text, "--jobs", crate::model::limits::max_threads())
}

/// The exit status for an answer with this convergence, the one rule for every engine: a run
/// that did not meet its engine's criterion is written and marked (`convergence.converged =
/// false` and `verdict` in result.json) and exits with [`EXIT_NOT_CONVERGED`], unless the user
/// asked for it with `accept_unconverged` (a fixed number of steps, a dynamics run).
pub fn convergence_exit(c: &crate::result::Convergence, accept_unconverged: bool) -> i32 {
    match c.not_converged_reason() {
        None => 0,
        Some(why) => {
            eprintln!(
                "NOT CONVERGED: {why}. The result is written and marked not converged; exit status {}{}.",
                if accept_unconverged { 0 } else { EXIT_NOT_CONVERGED },
                if accept_unconverged {
                    " (--accept-unconverged)"
                } else {
                    " (--accept-unconverged exits 0, e.g. for a fixed number of steps)"
                }
            );
            if accept_unconverged {
                0
            } else {
                EXIT_NOT_CONVERGED
            }
        }
    }
}

/// Runs a command; the returned code is the process exit status.
pub fn dispatch(cli: Cli) -> crate::Result<i32> {
    match cli.command {
        Command::Run(a) => run::main(a),
        Command::Fail(a) => fail::main(a),
        Command::Bench(a) => bench::main(a),
        Command::Crosscheck(a) => crosscheck::main(a),
        Command::Mutate(a) => mutate::main(a),
        Command::Plant(a) => mutate::plant_main(a),
        Command::Fit(a) => fit::main(a),
        Command::Bbr(a) => bbr::main(a),
        Command::Calibrate(a) => calibrate::main(a),
        Command::Study(a) => study::main(a, cli.threads),
    }
}
