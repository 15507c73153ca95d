//! Where a quadrotor policy flies on held-out episodes: per episode the outcome, when the goal
//! moved on, the distance to the last waypoint at the end and its maximum over the last
//! `success_hold_s`, and the closest approach to any obstacle.
//!
//! `cargo run --release --example mission_probe -- CKPT [EPISODES] [SEED]`

use flightschool::checkpoint::load_policy;
use flightschool::eval::eval_episode_seed;
use flightschool::worlds::quad3d::Quad3d;
use flightschool::worlds::World;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let path = std::path::Path::new(&args[1]);
    let episodes: u64 = args.get(2).map_or(20, |s| s.parse().unwrap());
    let seed: u64 = args.get(3).map_or(0, |s| s.parse().unwrap());
    let (mut policy, config, _) = load_policy(path).expect("checkpoint");
    let config = config.for_evaluation();
    let mut world = Quad3d::from_config(&config).expect("a quadrotor world");
    let hold = (config.quad3d.success_hold_s * config.quad3d.control_hz as f32).round() as usize;
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let mut obs = vec![0.0; world.obs_dim()];
    let (mut pobs, mut act) = (Vec::new(), Vec::new());
    println!("episode,outcome,steps,switch_step,final_dist,max_dist_hold,mean_dist_last5s,min_clearance,final_speed,final_x,final_y,final_z");
    for k in 0..episodes {
        world.reset(eval_episode_seed(seed, k), &mut obs);
        let last = *world.task().goals.last().unwrap();
        let mut dists = Vec::new();
        let mut switch = None;
        let mut min_clear = f32::INFINITY;
        let mut steps = 0;
        let outcome = loop {
            policy
                .act_env(&obs, false, true, &mut rng, &mut pobs, &mut act)
                .unwrap();
            let s = world.step(&act, &mut obs);
            steps += 1;
            let p = world.sim().state().position;
            dists.push((last - p).length());
            min_clear = min_clear.min(world.sim().distance_to_obstacles(p));
            if switch.is_none() && world.goal() == last {
                switch = Some(steps);
            }
            if s.terminated || s.truncated {
                break s.info.outcome.map_or("none", |o| o.as_str());
            }
        };
        let n = dists.len();
        let tail = &dists[n.saturating_sub(hold)..];
        let last5 = &dists[n.saturating_sub(150)..];
        let st = world.sim().state();
        println!(
            "{k},{outcome},{steps},{},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3}",
            switch.map_or(-1, |s| s as i64),
            dists[n - 1],
            tail.iter().cloned().fold(0.0, f32::max),
            last5.iter().sum::<f32>() / last5.len() as f32,
            min_clear,
            st.velocity.length(),
            st.position.x,
            st.position.y,
            st.position.z,
        );
    }
}
