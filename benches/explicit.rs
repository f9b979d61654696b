//! `cargo bench --bench explicit`: the explicit solver's benchmark suite (the same as
//! `bbr-dem bench explicit`; pass its options after `--`, e.g. `-- --no-paper --repeats 3`).
//! Run with RAYON_NUM_THREADS=1 for per-core figures.

use bbr_dem::cli::bench::{explicit_suite, ExplicitArgs};
use clap::Parser;

#[derive(Parser)]
struct Cli {
    #[command(flatten)]
    args: ExplicitArgs,
    /// Passed by cargo bench; ignored.
    #[arg(long, hide = true)]
    bench: bool,
}

fn main() {
    let cli = Cli::parse();
    if let Err(e) = explicit_suite(&cli.args) {
        eprintln!("error: {e}");
        std::process::exit(2);
    }
}
