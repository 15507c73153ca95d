//! `flightschool rollout`: steps worlds with given actions and prints every step as JSON.

use anyhow::Result;
use std::path::PathBuf;

/// Arguments of `rollout`.
#[derive(Debug, clap::Args)]
pub struct RolloutArgs {
    /// Config file (TOML); default: the embedded default.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// World (shorthand for --set env.name=...).
    #[arg(long, value_enum)]
    pub env: Option<crate::config::EnvName>,
    /// Override a config value: section.key=value (repeatable).
    #[arg(long = "set", value_name = "SECTION.KEY=VALUE")]
    pub set: Vec<String>,
    /// Worlds side by side (a `VecEnv`, with its autoreset rule).
    #[arg(long, default_value_t = 1)]
    pub num_envs: usize,
    /// Seed of the episode seeds.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// JSON file: a list of steps, each the worlds' actions as one flat list of numbers.
    #[arg(long)]
    pub actions: PathBuf,
}

/// Runs `rollout` (prints one JSON object: the reset observations and every step).
pub fn run(args: RolloutArgs) -> Result<()> {
    let mut overrides = args.set.clone();
    if let Some(v) = args.env {
        overrides.push(format!("env.name=\"{}\"", v.as_str()));
    }
    let config = crate::memory::load_config(args.config.as_deref(), &overrides)?;
    let n = args.num_envs.max(1);
    let mut env = crate::worlds::VecEnv::from_config(&config, n, args.seed, None);
    let reset_obs = env.obs.clone();
    let file = args.actions.display();
    let text = std::fs::read_to_string(&args.actions)
        .map_err(|e| anyhow::anyhow!("{file}: cannot read actions: {e}"))?;
    let actions: Vec<Vec<f32>> = serde_json::from_str(&text).map_err(|e| {
        anyhow::anyhow!("{file}: expected a JSON list of steps (lists of numbers): {e}")
    })?;
    let width = n * env.action_space().width();
    let mut steps = Vec::with_capacity(actions.len());
    for (t, a) in actions.iter().enumerate() {
        if a.len() != width {
            anyhow::bail!(
                "{file}: step {t} has {} action values, expected {width}",
                a.len()
            );
        }
        env.step(a);
        let k = env.reward_terms().len();
        let s = &env.steps;
        steps.push(serde_json::json!({
            "obs": env.obs,
            "reward": s.iter().map(|s| s.reward).collect::<Vec<_>>(),
            "terminated": s.iter().map(|s| s.terminated).collect::<Vec<_>>(),
            "truncated": s.iter().map(|s| s.truncated).collect::<Vec<_>>(),
            "terms": s.iter().map(|s| s.info.terms[..k].to_vec()).collect::<Vec<_>>(),
            "outcome": s.iter().map(|s| s.info.outcome.map(|o| o.as_str())).collect::<Vec<_>>(),
            "final_obs": env.final_obs,
        }));
    }
    let out = serde_json::json!({ "reset_obs": reset_obs, "steps": steps });
    println!("{out}");
    Ok(())
}
