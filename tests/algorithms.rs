//! Algorithm building blocks against hand-computed values: GAE and returns, distribution
//! log-probabilities and entropies, the PPO ratio, gradient clipping, LayerNorm gradients, and an
//! evaluation's actions for a row the same batched or alone.

use candle_core::{Device, Tensor, Var};
use flightschool::algos::gae::{discounted_returns, gae};
use flightschool::algos::optim::{clip_grad_norm, grad_norm};
use flightschool::config::PolicySection;
use flightschool::policy::distributions::Distribution;
use flightschool::policy::ActorCritic;
use flightschool::worlds::ActionSpace;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn close(a: f32, b: f32, tol: f32) -> bool {
    (a - b).abs() <= tol
}

#[test]
fn gae_on_a_trajectory_with_a_termination_and_a_truncation() {
    // One world, four steps, γ = 0.9, λ = 0.8, every V(s) = 0.5, V(after last step) = 2.
    // Step 0 terminates (no bootstrap). Step 2 is truncated: the rollout has already added
    // γ·V(final obs) = 0.9 × 1.0 to its reward (3 → 3.9), and the recursion is cut there.
    let rewards = [1.0, 2.0, 3.9, 4.0];
    let values = [0.5; 4];
    let dones = [true, false, true, false];
    let (adv, ret) = gae(&rewards, &values, &dones, &[2.0], 0.9, 0.8);
    // By hand: A3 = 4 + 0.9·2 − 0.5 = 5.3; A2 = 3.9 − 0.5 = 3.4;
    // A1 = (2 + 0.9·0.5 − 0.5) + 0.9·0.8·3.4 = 1.95 + 2.448 = 4.398; A0 = 1 − 0.5 = 0.5.
    let want = [0.5, 4.398, 3.4, 5.3];
    for i in 0..4 {
        assert!(
            close(adv[i], want[i], 1e-5),
            "A{i} = {} ≠ {}",
            adv[i],
            want[i]
        );
        assert!(close(ret[i], want[i] + 0.5, 1e-5));
    }
    // λ = 1 gives n-step returns: A1 = 2 + 0.9·(3.9) − 0.5.
    let (adv, _) = gae(&rewards, &values, &dones, &[2.0], 0.9, 1.0);
    assert!(close(adv[1], 2.0 + 0.9 * 3.9 - 0.5, 1e-5));
}

#[test]
fn gae_keeps_worlds_apart() {
    // Two worlds interleaved [step][world]: world 1 ends at step 0, world 0 never.
    let rewards = [1.0, 10.0, 1.0, 10.0];
    let values = [0.0; 4];
    let dones = [false, true, false, false];
    let (adv, _) = gae(&rewards, &values, &dones, &[0.0, 0.0], 0.5, 1.0);
    assert!(close(adv[0], 1.5, 1e-6) && close(adv[2], 1.0, 1e-6));
    assert!(close(adv[1], 10.0, 1e-6) && close(adv[3], 10.0, 1e-6));
}

#[test]
fn discounted_returns_by_hand() {
    let g = discounted_returns(&[1.0, 2.0, 3.0], 0.5);
    assert_eq!(g, vec![2.75, 3.5, 3.0]);
}

fn t2(v: &[f32], rows: usize) -> Tensor {
    Tensor::from_slice(v, (rows, v.len() / rows), &Device::Cpu).unwrap()
}

#[test]
fn bernoulli_log_prob_and_entropy_match_closed_forms() {
    let logits = [0.3f32, -1.2];
    let actions = [1.0f32, 0.0];
    let sig = |x: f32| 1.0 / (1.0 + (-x).exp());
    let want_logp = sig(0.3).ln() + (1.0 - sig(-1.2)).ln();
    let h = |p: f32| -(p * p.ln() + (1.0 - p) * (1.0 - p).ln());
    let want_ent = h(sig(0.3)) + h(sig(-1.2));
    let (logp, ent) = Distribution::Bernoulli
        .log_prob_entropy(&t2(&logits, 1), None, &t2(&actions, 1))
        .unwrap();
    assert!(close(logp.to_vec1::<f32>().unwrap()[0], want_logp, 1e-6));
    assert!(close(ent.to_vec1::<f32>().unwrap()[0], want_ent, 1e-6));
    // The rollout's row version agrees with the tensor version.
    let mut a = [0.0f32; 2];
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let logp = Distribution::Bernoulli.sample_row(&logits, &[], true, &mut rng, &mut a);
    assert_eq!(a, [1.0, 0.0]);
    assert!(close(logp, want_logp, 1e-6));
}

#[test]
fn gaussian_log_prob_and_entropy_match_closed_forms() {
    let mu = [0.1f32, -0.2];
    let log_std = [-0.5f32, 0.3];
    let a = [0.4f32, 0.0];
    let ln2pi = (2.0 * std::f32::consts::PI).ln();
    let want_logp: f32 = (0..2)
        .map(|i| {
            let s = log_std[i].exp();
            -0.5 * ((a[i] - mu[i]) / s).powi(2) - log_std[i] - 0.5 * ln2pi
        })
        .sum();
    let want_ent: f32 = log_std.iter().map(|l| 0.5 + 0.5 * ln2pi + l).sum();
    let ls = Tensor::from_slice(&log_std, 2, &Device::Cpu).unwrap();
    let (logp, ent) = Distribution::Gaussian
        .log_prob_entropy(&t2(&mu, 1), Some(&ls), &t2(&a, 1))
        .unwrap();
    assert!(close(logp.to_vec1::<f32>().unwrap()[0], want_logp, 1e-5));
    assert!(close(ent.to_vec1::<f32>().unwrap()[0], want_ent, 1e-5));
}

#[test]
fn categorical_log_prob_and_entropy_match_closed_forms() {
    let logits = [1.0f32, 2.0, 0.5];
    let z: f32 = logits.iter().map(|l| l.exp()).sum();
    let p: Vec<f32> = logits.iter().map(|l| l.exp() / z).collect();
    let want_ent: f32 = -p.iter().map(|q| q * q.ln()).sum::<f32>();
    let (logp, ent) = Distribution::Categorical
        .log_prob_entropy(&t2(&logits, 1), None, &t2(&[1.0], 1))
        .unwrap();
    assert!(close(logp.to_vec1::<f32>().unwrap()[0], p[1].ln(), 1e-6));
    assert!(close(ent.to_vec1::<f32>().unwrap()[0], want_ent, 1e-6));
}

#[test]
fn gradient_clipping_leaves_the_global_norm_at_the_limit() {
    let a = Var::from_slice(&[3.0f32, -4.0], 2, &Device::Cpu).unwrap();
    let b = Var::from_slice(&[12.0f32], 1, &Device::Cpu).unwrap();
    // loss = 0.5·Σa² + 0.5·Σb² → gradients (3, −4) and (12): global norm 13.
    let loss = ((a.as_tensor().sqr().unwrap().sum_all().unwrap()
        + b.as_tensor().sqr().unwrap().sum_all().unwrap())
    .unwrap()
        * 0.5)
        .unwrap();
    let mut grads = loss.backward().unwrap();
    let vars = [a.clone(), b.clone()];
    let before = clip_grad_norm(&mut grads, &vars, 0.5).unwrap();
    assert!(close(before, 13.0, 1e-5));
    let after = grad_norm(&grads, &vars).unwrap();
    assert!(close(after, 0.5, 1e-5), "norm after clipping {after}");
    // Direction is kept.
    let ga = grads.get(a.as_tensor()).unwrap().to_vec1::<f32>().unwrap();
    assert!(close(ga[0] / ga[1], -0.75, 1e-5));
}

#[test]
fn every_parameter_gets_a_gradient_through_layer_norm() {
    let cfg = PolicySection {
        hidden: vec![16, 16],
        layer_norm: true,
        activation: flightschool::config::Activation::Relu,
        ..PolicySection::default()
    };
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let policy = ActorCritic::new(&cfg, 5, &ActionSpace::MultiBinary(3), &mut rng).unwrap();
    let x = Tensor::from_vec(
        (0..20).map(|i| (i as f32 * 0.37).sin()).collect::<Vec<_>>(),
        (4, 5),
        &Device::Cpu,
    )
    .unwrap();
    let (head, value) = policy.forward(&x).unwrap();
    let loss = (head.sqr().unwrap().sum_all().unwrap() + value.sum_all().unwrap()).unwrap();
    let grads = loss.backward().unwrap();
    let named = policy.named_gradients(&grads).unwrap();
    for (name, _) in policy.expected_shapes() {
        if name.starts_with("obs_norm.") {
            continue;
        }
        let g = named
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(_, g)| g)
            .unwrap_or_else(|| panic!("{name} has no gradient"));
        let n: f32 = g.sqr().unwrap().sum_all().unwrap().to_scalar().unwrap();
        assert!(n > 0.0, "{name} has a zero gradient");
    }
}

#[test]
fn an_evaluated_row_gets_the_same_actions_batched_or_alone() {
    // The delivery policy's shape: 33 observations, 64 × 64 tanh, four Gaussian actions.
    let cfg = PolicySection {
        hidden: vec![64, 64],
        ..PolicySection::default()
    };
    let space = ActionSpace::Box {
        low: vec![-1.0; 4],
        high: vec![1.0; 4],
    };
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut policy = ActorCritic::new(&cfg, 33, &space, &mut rng).unwrap();
    let rows: Vec<f32> = (0..16 * 33).map(|i| (i as f32 * 0.731).sin()).collect();
    let opts = flightschool::eval::EvalOptions::default();
    let mut batched = Vec::new();
    flightschool::eval::policy_actor(&mut policy, &opts)(&rows, &mut batched).unwrap();
    assert_eq!(batched.len(), 16 * 4);
    for (i, row) in rows.chunks(33).enumerate() {
        let mut alone = Vec::new();
        flightschool::eval::policy_actor(&mut policy, &opts)(row, &mut alone).unwrap();
        let bits = |a: &[f32]| a.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&alone), bits(&batched[i * 4..i * 4 + 4]), "row {i}");
    }
}
