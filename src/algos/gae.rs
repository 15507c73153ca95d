//! Generalised advantage estimation and discounted returns on plain vectors.

/// GAE(γ, λ) over a rollout laid out as `[step][world]`.
///
/// `dones[t][i]` marks that world `i`'s episode ended at step `t` (terminated or truncated);
/// rewards of truncated steps must already include γ·V(final observation) (the bootstrap),
/// so both kinds of end cut the recursion. `last_values` is V of the observations after the
/// last step. Returns (advantages, returns = advantages + values).
pub fn gae(
    rewards: &[f32],
    values: &[f32],
    dones: &[bool],
    last_values: &[f32],
    gamma: f32,
    lambda: f32,
) -> (Vec<f32>, Vec<f32>) {
    let n = last_values.len();
    let steps = rewards.len() / n;
    let mut adv = vec![0.0; rewards.len()];
    let mut running = vec![0.0f32; n];
    for t in (0..steps).rev() {
        for i in 0..n {
            let k = t * n + i;
            let not_done = if dones[k] { 0.0 } else { 1.0 };
            let next_value = if t + 1 == steps {
                last_values[i]
            } else {
                values[k + n]
            };
            let delta = rewards[k] + gamma * next_value * not_done - values[k];
            running[i] = delta + gamma * lambda * not_done * running[i];
            adv[k] = running[i];
        }
    }
    let returns = adv.iter().zip(values).map(|(a, v)| a + v).collect();
    (adv, returns)
}

/// Discounted returns G_t = r_t + γ·G_{t+1} of one complete episode.
pub fn discounted_returns(rewards: &[f32], gamma: f32) -> Vec<f32> {
    let mut out = vec![0.0; rewards.len()];
    let mut g = 0.0;
    for t in (0..rewards.len()).rev() {
        g = rewards[t] + gamma * g;
        out[t] = g;
    }
    out
}
