//! Writes the shipped synthetic BBR data file (default compare/data/bbr_synthetic_gm5.csv).
//! Usage: cargo run --example synthetic_bbr_data [-- PATH]

fn main() {
    let path = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "compare/data/bbr_synthetic_gm5.csv".into());
    let text = bbr_dem::bbr::synthetic::shipped_gm5_csv();
    if let Some(dir) = std::path::Path::new(&path).parent() {
        if !dir.as_os_str().is_empty() {
            std::fs::create_dir_all(dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
        }
    }
    std::fs::write(&path, text).unwrap_or_else(|e| panic!("{path}: {e}"));
    eprintln!("wrote {path}");
}
