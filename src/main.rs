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
    // Training allocates and frees the same few-hundred-kilobyte buffers thousands of times a
    // second on two threads. glibc's defaults hand such memory back to the kernel (munmap and
    // heap trimming), and every return costs page faults on the next use and, with two threads,
    // a TLB shoot-down that stalls the other core. Measured: 400k landing2d PPO steps took 7.0 s
    // with glibc's defaults and 4.2 s with these settings on two threads (7.5 s and 6.0 s on
    // one); page faults fell from ~10,700 to ~800. Freed memory stays in the process instead (a
    // few tens of megabytes here).
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only changes allocator tunables; called before any other thread exists.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 32 << 20);
        libc::mallopt(libc::M_TRIM_THRESHOLD, 256 << 20);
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
