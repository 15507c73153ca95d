//! The `flightschool` command line: parses arguments and hands them to the library.

use clap::Parser;

fn main() {
    // candle's matmul threads follow RAYON_NUM_THREADS; small networks run fastest on one
    // thread, and parallelism comes from worlds and sweep runs instead. Set before any thread.
    if std::env::var_os("RAYON_NUM_THREADS").is_none() {
        std::env::set_var("RAYON_NUM_THREADS", "1");
    }
    let cli = flightschool::cli::Cli::parse();
    if let Err(e) = flightschool::cli::run(cli) {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}
