//! The 3D worlds' physics against the build before their drones shared rapier worlds:
//! `tests/golden/trajectories.json` holds what that build's `rollout` printed for fixed command
//! sequences (hover3d crashing and resetting, hover3d climbing, navigate3d, a randomised
//! mission3d, the waypoints3d tailsitter; every 5th step's observations). Today's worlds must fly
//! them to within [`TOLERANCE`] in every observation value (m, m/s, rad/s, rotation-matrix
//! entries). They are bit-identical today; the tolerance leaves room for float rounding only.

use flightschool::config::Config;
use flightschool::worlds::VecEnv;
use serde_json::Value;

/// Largest allowed difference in any observation value.
const TOLERANCE: f64 = 1e-5;

#[test]
fn the_3d_worlds_fly_the_recorded_trajectories() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/golden/trajectories.json"
    );
    let golden: Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let every = golden["every"].as_u64().unwrap() as usize;
    for case in golden["cases"].as_array().unwrap() {
        let name = case["name"].as_str().unwrap();
        let config =
            Config::from_toml_str(case["config"].as_str().unwrap(), "golden.toml", &[]).unwrap();
        let n = case["num_envs"].as_u64().unwrap() as usize;
        let mut env = VecEnv::from_config(&config, n, case["seed"].as_u64().unwrap(), None);
        let recorded = case["obs"].as_array().unwrap();
        let mut worst = 0.0f64;
        for (t, step) in case["actions"].as_array().unwrap().iter().enumerate() {
            let actions: Vec<f32> = step
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_f64().unwrap() as f32)
                .collect();
            env.step(&actions);
            if t % every == every - 1 {
                let want = recorded[t / every].as_array().unwrap();
                assert_eq!(want.len(), env.obs.len(), "{name}");
                for (w, got) in want.iter().zip(&env.obs) {
                    worst = worst.max((w.as_f64().unwrap() - *got as f64).abs());
                }
            }
        }
        assert!(
            worst <= TOLERANCE,
            "{name}: an observation differs by {worst:e} from the recorded trajectory"
        );
    }
}
