//! TD3's and SAC's fused gradients (critics, actor, value head, temperature) against the plain
//! candle composition with candle's autograd, and against central finite differences of an f64
//! reference written here from the papers' formulas.

use flightschool::algos::off_policy::losses::{
    self, CriticGrads, SAC_LOG_STD_MAX, SAC_LOG_STD_MIN, SQUASH_EPS,
};
use flightschool::algos::off_policy::nets::FlatNet;
use flightschool::algos::off_policy::plain;
use flightschool::algos::off_policy::replay::Batch;
use flightschool::config::{Activation, PolicySection};
use flightschool::parallel::Lanes;
use flightschool::policy::actor_critic::{gaussian_actor_network, q_network};
use flightschool::policy::fused::net::{NetLayout, NetStep};
use flightschool::policy::mlp::{Mlp, MlpSpec};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

const OBS: usize = 5;
const ACT: usize = 2;
const TOL: f64 = 1e-5;

/// The networks of one case, with random weights (large enough that tanh saturates a little).
struct Nets {
    td3_actor: FlatNet,
    sac_actor: FlatNet,
    q: [FlatNet; 2],
    value: FlatNet,
}

fn shuffle_params(net: &mut FlatNet, rng: &mut ChaCha8Rng) {
    for p in &mut net.params {
        *p = rng.random_range(-0.6..0.6);
    }
}

fn nets(activation: Activation, seed: u64) -> Nets {
    let cfg = PolicySection {
        hidden: vec![8, 7],
        activation,
        ..PolicySection::default()
    };
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let squashed = Mlp::build(
        "policy",
        &MlpSpec {
            in_dim: OBS,
            hidden: &cfg.hidden,
            out: Some(ACT),
            activation,
            layer_norm: false,
            squash: true,
        },
        &mut |o, i, _| (vec![0.0; o * i], vec![0.0; o]),
    )
    .unwrap();
    let mut n = Nets {
        td3_actor: FlatNet::from_mlp(&squashed).unwrap(),
        sac_actor: FlatNet::from_mlp(&gaussian_actor_network(&cfg, OBS, ACT, &mut rng).unwrap())
            .unwrap(),
        q: [
            FlatNet::from_mlp(&q_network("q1", &cfg, OBS + ACT, &mut rng).unwrap()).unwrap(),
            FlatNet::from_mlp(&q_network("q2", &cfg, OBS + ACT, &mut rng).unwrap()).unwrap(),
        ],
        value: FlatNet::from_mlp(&q_network("v", &cfg, OBS, &mut rng).unwrap()).unwrap(),
    };
    shuffle_params(&mut n.td3_actor, &mut rng);
    shuffle_params(&mut n.sac_actor, &mut rng);
    for q in &mut n.q {
        shuffle_params(q, &mut rng);
    }
    shuffle_params(&mut n.value, &mut rng);
    n
}

fn normal(rng: &mut ChaCha8Rng, n: usize) -> Vec<f32> {
    (0..n).map(|_| StandardNormal.sample(rng)).collect()
}

fn batch(size: usize, rng: &mut ChaCha8Rng) -> Batch {
    let u = |rng: &mut ChaCha8Rng, n: usize| -> Vec<f32> {
        (0..n).map(|_| rng.random_range(-1.0..1.0)).collect()
    };
    Batch {
        size,
        obs: u(rng, size * OBS),
        actions: u(rng, size * ACT),
        rewards: u(rng, size),
        next_obs: u(rng, size * OBS),
        terminated: (0..size).map(|i| (i % 5 == 0) as u8 as f32).collect(),
    }
}

/// max |a − b| over max(|b|, 1e-3): relative to the gradient's scale.
fn rel_err(a: &[f32], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    let scale = b.iter().fold(1e-3f64, |m, v| m.max(v.abs()));
    a.iter()
        .zip(b)
        .map(|(&x, &y)| (x as f64 - y).abs())
        .fold(0.0, f64::max)
        / scale
}

fn f64s(v: &[f32]) -> Vec<f64> {
    v.iter().map(|&x| x as f64).collect()
}

// ---- the f64 reference ----------------------------------------------------------------------

fn ref_net(l: &NetLayout, p: &[f64], x: &[f64]) -> Vec<f64> {
    let batch = x.len() / l.in_dim;
    let mut h = x.to_vec();
    for s in &l.steps {
        h = match *s {
            NetStep::Linear { w, b, inp, out } => {
                let mut y = vec![0.0; batch * out];
                for r in 0..batch {
                    for o in 0..out {
                        let mut acc = p[b + o];
                        for i in 0..inp {
                            acc += h[r * inp + i] * p[w + o * inp + i];
                        }
                        y[r * out + o] = acc;
                    }
                }
                y
            }
            NetStep::Tanh => h.iter().map(|v| v.tanh()).collect(),
            NetStep::Relu => h.iter().map(|v| v.max(0.0)).collect(),
            NetStep::LayerNorm { .. } => unreachable!("no LayerNorm in these cases"),
        };
    }
    h
}

fn cat(a: &[f64], wa: usize, b: &[f64], wb: usize) -> Vec<f64> {
    let rows = a.len() / wa;
    (0..rows)
        .flat_map(|r| {
            a[r * wa..(r + 1) * wa]
                .iter()
                .chain(&b[r * wb..(r + 1) * wb])
                .copied()
        })
        .collect()
}

fn mse(q: &[f64], y: &[f32]) -> f64 {
    q.iter()
        .zip(y)
        .map(|(q, &y)| (q - y as f64).powi(2))
        .sum::<f64>()
        / q.len() as f64
}

/// Σ over both critics of mean (Q_i(s, a) − y)².
fn ref_critic_loss(n: &Nets, p: [&[f64]; 2], b: &Batch, y: &[f32]) -> f64 {
    let x = cat(&f64s(&b.obs), OBS, &f64s(&b.actions), ACT);
    (0..2)
        .map(|i| mse(&ref_net(&n.q[i].layout, p[i], &x), y))
        .sum()
}

/// −mean Q₁(s, π(s)).
fn ref_td3_actor_loss(n: &Nets, pa: &[f64], obs: &[f64]) -> f64 {
    let a = ref_net(&n.td3_actor.layout, pa, obs);
    let q = ref_net(
        &n.q[0].layout,
        &f64s(&n.q[0].params),
        &cat(obs, OBS, &a, ACT),
    );
    -q.iter().sum::<f64>() / q.len() as f64
}

/// (actions, log π) of SAC's squashed Gaussian in f64.
fn ref_squash(out: &[f64], eps: &[f32]) -> (Vec<f64>, Vec<f64>) {
    let rows = eps.len() / ACT;
    let (lo, hi) = (SAC_LOG_STD_MIN as f64, SAC_LOG_STD_MAX as f64);
    let mut a = Vec::new();
    let mut logp = Vec::new();
    for r in 0..rows {
        let mut lp = 0.0;
        for j in 0..ACT {
            let e = eps[r * ACT + j] as f64;
            let ls = lo + 0.5 * (hi - lo) * (out[r * 2 * ACT + ACT + j].tanh() + 1.0);
            let x = out[r * 2 * ACT + j] + ls.exp() * e;
            let act = x.tanh();
            lp += -0.5 * e * e
                - ls
                - 0.5 * (2.0 * std::f64::consts::PI).ln()
                - (1.0 - act * act + SQUASH_EPS as f64).ln();
            a.push(act);
        }
        logp.push(lp);
    }
    (a, logp)
}

/// mean(α·log π − min(Q₁, Q₂)).
fn ref_sac_actor_loss(n: &Nets, pa: &[f64], obs: &[f64], eps: &[f32], alpha: f64) -> f64 {
    let (a, logp) = ref_squash(&ref_net(&n.sac_actor.layout, pa, obs), eps);
    let x = cat(obs, OBS, &a, ACT);
    let q1 = ref_net(&n.q[0].layout, &f64s(&n.q[0].params), &x);
    let q2 = ref_net(&n.q[1].layout, &f64s(&n.q[1].params), &x);
    let rows = logp.len();
    (0..rows)
        .map(|r| alpha * logp[r] - q1[r].min(q2[r]))
        .sum::<f64>()
        / rows as f64
}

fn fd(params: &[f32], f: impl Fn(&[f64]) -> f64) -> Vec<f64> {
    let p = f64s(params);
    let h = 1e-6;
    (0..p.len())
        .map(|i| {
            let mut up = p.clone();
            up[i] += h;
            let mut down = p.clone();
            down[i] -= h;
            (f(&up) - f(&down)) / (2.0 * h)
        })
        .collect()
}

fn check(what: &str, fused: &[f32], reference: &[f64]) {
    let e = rel_err(fused, reference);
    assert!(e < TOL, "{what}: off by {e:e}");
}

fn check_loss(what: &str, fused: f32, reference: f64) {
    let e = (fused as f64 - reference).abs() / reference.abs().max(1e-3);
    assert!(e < TOL, "{what}: loss {fused} vs {reference} ({e:e})");
}

// ---- the tests ------------------------------------------------------------------------------

#[test]
fn fused_targets_losses_and_gradients_match_the_plain_composition() {
    let lanes = Lanes::new(2).unwrap();
    for (k, act) in [Activation::Tanh, Activation::Relu].into_iter().enumerate() {
        let n = nets(act, 3 + k as u64);
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let b = batch(64, &mut rng);
        let noise: Vec<f32> = normal(&mut rng, 64 * ACT)
            .iter()
            .map(|e| (0.2 * e).clamp(-0.5, 0.5))
            .collect();
        let eps = normal(&mut rng, 64 * ACT);
        let qt = [&n.q[1], &n.q[0]];
        let q = [&n.q[0], &n.q[1]];
        let yf = losses::td3_targets(&n.td3_actor, qt, &b, &noise, 0.99);
        let yp = plain::td3_targets(&n.td3_actor, qt, &b, &noise, 0.99).unwrap();
        check("td3 targets", &yf, &f64s(&yp));
        let yf = losses::sac_targets(&n.sac_actor, qt, &b, &eps, 0.3, 0.99);
        let yp = plain::sac_targets(&n.sac_actor, qt, &b, &eps, 0.3, 0.99).unwrap();
        check("sac targets", &yf, &f64s(&yp));
        let gf = losses::critic_grads(q, &b, &yp);
        let gp = plain::critic_grads(q, &b, &yp).unwrap();
        check_loss("critics", gf.loss, gp.loss as f64);
        check("critic 1", &gf.grads[0], &f64s(&gp.grads[0]));
        check("critic 2", &gf.grads[1], &f64s(&gp.grads[1]));
        let af = losses::sac_actor_grads(&n.sac_actor, q, &n.value, &b.obs, &eps, 0.3, true);
        let ap =
            plain::sac_actor_grads(&n.sac_actor, q, &n.value, &b.obs, &eps, 0.3, true).unwrap();
        check_loss("sac actor", af.loss, ap.loss as f64);
        check("sac actor", &af.actor, &f64s(&ap.actor));
        check_loss("sac value head", af.value_loss, ap.value_loss as f64);
        check("sac value head", &af.value, &f64s(&ap.value));
        check_loss("sac log π", af.logp_mean, ap.logp_mean as f64);
        // As the learners compute a batch: its two halves side by side, merged in a fixed
        // order; the same bits on one lane or two, and the whole batch's gradient to rounding.
        let ranges = losses::halves(b.size);
        let halves = [b.rows(ranges[0].clone()), b.rows(ranges[1].clone())];
        let sizes = [ranges[0].len(), ranges[1].len()];
        let merged = |lanes: &Lanes| {
            let parts = losses::both(lanes, |k| {
                losses::critic_grads(q, &halves[k], &yp[ranges[k].clone()])
            });
            CriticGrads::merge(parts, sizes)
        };
        let (one, two) = (merged(&Lanes::single()), merged(&lanes));
        assert_eq!(
            one.grads, two.grads,
            "the merge does not depend on the lanes"
        );
        check(
            "critic 1, merged halves",
            &two.grads[0],
            &f64s(&gp.grads[0]),
        );
        check(
            "critic 2, merged halves",
            &two.grads[1],
            &f64s(&gp.grads[1]),
        );
        let af = losses::td3_actor_grads(&n.td3_actor, &n.q[0], &n.value, &b.obs);
        let ap = plain::td3_actor_grads(&n.td3_actor, &n.q[0], &n.value, &b.obs).unwrap();
        check_loss("td3 actor", af.loss, ap.loss as f64);
        check("td3 actor", &af.actor, &f64s(&ap.actor));
        check("td3 value head", &af.value, &f64s(&ap.value));
        let logp: Vec<f32> = (0..64).map(|i| -1.5 + 0.05 * i as f32).collect();
        let gf = losses::alpha_grad(-0.7, &logp, -2.0);
        let gp = plain::alpha_grad(-0.7, &logp, -2.0).unwrap();
        check_loss("temperature", gf, gp as f64);
    }
}

#[test]
fn fused_gradients_match_finite_differences() {
    for (k, act) in [Activation::Tanh, Activation::Relu].into_iter().enumerate() {
        let n = nets(act, 21 + k as u64);
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let b = batch(16, &mut rng);
        let y: Vec<f32> = normal(&mut rng, 16);
        let eps = normal(&mut rng, 16 * ACT);
        let obs = f64s(&b.obs);
        let (p1, p2) = (f64s(&n.q[0].params), f64s(&n.q[1].params));

        let g = losses::critic_grads([&n.q[0], &n.q[1]], &b, &y);
        check_loss("critics", g.loss, ref_critic_loss(&n, [&p1, &p2], &b, &y));
        check(
            "critic 1",
            &g.grads[0],
            &fd(&n.q[0].params, |p| ref_critic_loss(&n, [p, &p2], &b, &y)),
        );
        check(
            "critic 2",
            &g.grads[1],
            &fd(&n.q[1].params, |p| ref_critic_loss(&n, [&p1, p], &b, &y)),
        );

        let a = losses::td3_actor_grads(&n.td3_actor, &n.q[0], &n.value, &b.obs);
        check_loss(
            "td3 actor",
            a.loss,
            ref_td3_actor_loss(&n, &f64s(&n.td3_actor.params), &obs),
        );
        check(
            "td3 actor",
            &a.actor,
            &fd(&n.td3_actor.params, |p| ref_td3_actor_loss(&n, p, &obs)),
        );
        let q_pi: Vec<f32> = {
            let a = ref_net(&n.td3_actor.layout, &f64s(&n.td3_actor.params), &obs);
            let x = cat(&obs, OBS, &a, ACT);
            ref_net(&n.q[0].layout, &p1, &x)
                .iter()
                .map(|&v| v as f32)
                .collect()
        };
        let value_loss = |p: &[f64]| mse(&ref_net(&n.value.layout, p, &obs), &q_pi);
        check("td3 value head", &a.value, &fd(&n.value.params, value_loss));

        let alpha = 0.25;
        let s = losses::sac_actor_grads(
            &n.sac_actor,
            [&n.q[0], &n.q[1]],
            &n.value,
            &b.obs,
            &eps,
            alpha,
            true,
        );
        let sac_loss = |p: &[f64]| ref_sac_actor_loss(&n, p, &obs, &eps, alpha as f64);
        check_loss("sac actor", s.loss, sac_loss(&f64s(&n.sac_actor.params)));
        check("sac actor", &s.actor, &fd(&n.sac_actor.params, sac_loss));

        let logp: Vec<f32> = normal(&mut rng, 16);
        let g = losses::alpha_grad(-0.4, &logp, -2.0);
        let loss = |la: f64| {
            -la.exp() * logp.iter().map(|&l| l as f64 - 2.0).sum::<f64>() / logp.len() as f64
        };
        let h = 1e-6;
        let reference = (loss(-0.4 + h) - loss(-0.4 - h)) / (2.0 * h);
        check_loss("temperature", g, reference);
    }
}
