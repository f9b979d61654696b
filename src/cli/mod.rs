//! The command line: one file per subcommand.

mod bbr;
pub mod bench;
mod calibrate;
mod crosscheck;
mod fail;
mod fit;
mod run;
mod study;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "bbr-dem",
    version,
    about = "Bonded-particle DEM of the Bending Beam Rheometer test, cross-checked against YADE and LIGGGHTS",
    long_about = "Builds the paper's bonded-particle beam from a scene file (TOML), solves it with the native \
                  engines or runs it on YADE / LIGGGHTS, and measures midspan deflection, sigma11 and S (Eq. 14) \
                  against beam theory."
)]
pub struct Cli {
    /// Worker threads (default: all cores).
    #[arg(long, global = true)]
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

/// Runs a command; the returned code is the process exit status.
pub fn dispatch(cli: Cli) -> crate::Result<i32> {
    match cli.command {
        Command::Run(a) => run::main(a),
        Command::Fail(a) => fail::main(a),
        Command::Bench(a) => bench::main(a),
        Command::Crosscheck(a) => crosscheck::main(a),
        Command::Fit(a) => fit::main(a),
        Command::Bbr(a) => bbr::main(a),
        Command::Calibrate(a) => calibrate::main(a),
        Command::Study(a) => study::main(a, cli.threads),
    }
}
