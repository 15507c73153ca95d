//! `flightschool probe`: where a quadrotor policy flies on held-out episodes, one CSV row per
//! episode — the outcome, when the goal moved on to the last waypoint, the distance to that
//! waypoint at the end, its maximum over the success hold and its mean over the last 5 s, the
//! closest approach to any obstacle, and the final speed and position. It is how the mission3d
//! collapse was diagnosed (a policy that stops short of the waypoint behind the pillar, rather
//! than one missing the success radius).

use crate::checkpoint::load_policy;
use crate::eval::eval_episode_seed;
use crate::worlds::quad3d::Quad3d;
use crate::worlds::World;
use anyhow::{Context, Result};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::io::Write;
use std::path::{Path, PathBuf};

/// The header line of the CSV that `probe` writes.
pub const HEADER: &str = "episode,outcome,steps,switch_step,final_dist,max_dist_hold,\
mean_dist_last5s,min_clearance,final_speed,final_x,final_y,final_z";

/// Arguments of `probe`.
#[derive(Debug, clap::Args)]
pub struct ProbeArgs {
    /// The checkpoint (a hover3d, navigate3d or mission3d policy).
    pub checkpoint: PathBuf,
    /// Episodes to fly.
    #[arg(long, default_value_t = 200)]
    pub episodes: u64,
    /// Seed of the held-out episodes (the same episodes as `eval --seed`).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
}

/// Runs `probe` (writes the CSV to stdout).
pub fn run(args: ProbeArgs) -> Result<()> {
    write_csv(
        &args.checkpoint,
        args.episodes,
        args.seed,
        &mut std::io::stdout().lock(),
    )
}

/// Flies the deterministic policy of `path` through `episodes` held-out episodes drawn from
/// `seed` (the same episodes `eval --seed` runs) and writes one CSV row each to `out`.
pub fn write_csv(path: &Path, episodes: u64, seed: u64, out: &mut dyn Write) -> Result<()> {
    let (mut policy, config, _) = load_policy(path)?;
    let config = config.for_evaluation();
    let mut world = Quad3d::from_config(&config).with_context(|| {
        format!(
            "{}: probe flies the quadrotor worlds (hover3d, navigate3d, mission3d); this policy \
             is for {}",
            path.display(),
            config.env.name.as_str()
        )
    })?;
    let c = &config.quad3d;
    let hold = (c.success_hold_s * c.control_hz as f32).round().max(1.0) as usize;
    let last_5s = (5.0 * c.control_hz as f32).round().max(1.0) as usize;
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let mut obs = vec![0.0; world.obs_dim()];
    let (mut scratch, mut act) = (Vec::new(), Vec::new());
    writeln!(out, "{HEADER}")?;
    for k in 0..episodes {
        world.reset(eval_episode_seed(seed, k), &mut obs);
        let last = *world
            .episode_goals()
            .last()
            .context("the world has no waypoint")?;
        let mut dists = Vec::new();
        let mut switch = None;
        let mut min_clear = f32::INFINITY;
        let outcome = loop {
            policy.act_env(&obs, false, true, &mut rng, &mut scratch, &mut act)?;
            let step = world.step(&act, &mut obs);
            let p = world.sim().state().position;
            dists.push((last - p).length());
            min_clear = min_clear.min(world.sim().distance_to_obstacles(p));
            if switch.is_none() && world.goal() == last {
                switch = Some(dists.len());
            }
            if step.terminated || step.truncated {
                break step.info.end_outcome().as_str();
            }
        };
        let n = dists.len();
        let tail = &dists[n.saturating_sub(hold)..];
        let recent = &dists[n.saturating_sub(last_5s)..];
        let st = world.sim().state();
        writeln!(
            out,
            "{k},{outcome},{n},{},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3}",
            switch.map_or(-1, |s| s as i64),
            dists[n - 1],
            tail.iter().copied().fold(0.0, f32::max),
            recent.iter().sum::<f32>() / recent.len() as f32,
            min_clear,
            st.velocity.length(),
            st.position.x,
            st.position.y,
            st.position.z,
        )?;
    }
    Ok(())
}
