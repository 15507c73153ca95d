//! `cargo bench --bench quad3d_steps`: env steps per second of each 3D world alone (uniformly
//! random commands, autoreset included, no policy), for one world on one thread and a
//! vectorised batch of 16 on one and on two threads. `-- --seconds S` sets the time per line.

use flightschool::bench::world_throughput;
use flightschool::config::Config;
use std::path::Path;
use std::time::Duration;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let seconds: f64 = args
        .iter()
        .position(|a| a == "--seconds")
        .and_then(|i| args.get(i + 1))
        .and_then(|v| v.parse().ok())
        .unwrap_or(2.0);
    let budget = Duration::from_secs_f64(seconds);
    println!(
        "{:<12} {:>5} {:>8} {:>12}",
        "world", "envs", "threads", "steps/s"
    );
    for file in [
        "hover3d-ppo.toml",
        "navigate3d-ppo.toml",
        "mission3d-ppo.toml",
    ] {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("configs")
            .join(file);
        let config = Config::load(Some(&path), &[]).unwrap_or_else(|e| {
            eprintln!("error: {e}");
            std::process::exit(1)
        });
        for (envs, threads) in [(1, 1), (16, 1), (16, 2)] {
            let sps = world_throughput(&config, envs, threads, budget);
            println!(
                "{:<12} {:>5} {:>8} {:>12.0}",
                config.env.name.as_str(),
                envs,
                threads,
                sps
            );
        }
    }
}
