//! `cargo bench`: the throughput table of `flightschool bench` for each shipped config that has
//! a benchmark-sized counterpart (landing2d PPO by default; pass a config path to choose).

fn main() {
    if std::env::var_os("RAYON_NUM_THREADS").is_none() {
        std::env::set_var("RAYON_NUM_THREADS", "1");
    }
    let path = std::env::args()
        .skip(1)
        .find(|a| a.ends_with(".toml"))
        .map(std::path::PathBuf::from);
    let config = flightschool::config::Config::load(path.as_deref(), &[]).unwrap_or_else(|e| {
        eprintln!("error: {e}");
        std::process::exit(1)
    });
    if let Err(e) = flightschool::bench::run_and_print(&config, 20) {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}
