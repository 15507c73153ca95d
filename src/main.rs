//! The `flightschool` command line: parses arguments and hands them to the library.

use clap::Parser;

fn main() {
    // A closed pipe (`flightschool inspect … | head`) ends the command quietly, as it does for
    // other Unix tools, instead of Rust's default: SIGPIPE ignored and a panic on the failed
    // write to stdout.
    #[cfg(unix)]
    // SAFETY: restores the default disposition of one signal before any other thread exists.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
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
