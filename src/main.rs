use clap::Parser;

fn main() {
    let cli = bbr_dem::cli::Cli::parse();
    if let Some(n) = cli.threads {
        // A second call fails only if the pool exists already; the default pool is then used.
        let _ = rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global();
    }
    match bbr_dem::cli::dispatch(cli) {
        Ok(code) => std::process::exit(code),
        Err(e) => {
            eprintln!("error: {e}");
            std::process::exit(2);
        }
    }
}
