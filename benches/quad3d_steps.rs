//! Env steps per second of each 3D world alone (no policy): one world on one thread, and a
//! vectorised batch on a rayon pool. Run with `cargo bench --bench quad3d_steps`
//! (options: `-- --steps N --envs N --threads N`).

use flightschool::config::{Config, EnvName};
use flightschool::worlds::quad3d::bench::{steps_per_second, BenchOptions};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let arg = |name: &str, default: usize| {
        args.iter()
            .position(|a| a == name)
            .and_then(|i| args.get(i + 1))
            .and_then(|v| v.parse().ok())
            .unwrap_or(default)
    };
    let steps = arg("--steps", 20_000);
    let envs = arg("--envs", 16);
    let threads = arg("--threads", 2);
    println!(
        "{:<12} {:>6} {:>8} {:>14}",
        "world", "envs", "threads", "env steps/s"
    );
    for name in [EnvName::Hover3d, EnvName::Navigate3d, EnvName::Mission3d] {
        let mut config = Config::default();
        config.env.name = name;
        for (n, t) in [(1, 1), (envs, 1), (envs, threads)] {
            let opts = BenchOptions {
                num_envs: n,
                threads: t,
                steps,
                seed: 1,
            };
            let sps = steps_per_second(&config, &opts);
            println!("{:<12} {:>6} {:>8} {:>14.0}", name.as_str(), n, t, sps);
        }
    }
}
