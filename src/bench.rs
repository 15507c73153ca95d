//! Throughput benchmarks (`flightschool bench`, `cargo bench`): the world alone, the policy
//! forward, the update alone and end-to-end training, with a profile of where training time goes.

use crate::algos::{make_algorithm, Profile};
use crate::config::Config;
use crate::eval::random_actor;
use crate::parallel::Lanes;
use crate::train::build;
use crate::worlds::group::StepTimes;
use crate::worlds::VecEnv;
use anyhow::Result;
use std::sync::Arc;
use std::time::{Duration, Instant};

/// One line of the benchmark table.
#[derive(Debug, Clone)]
pub struct BenchRow {
    /// What was measured.
    pub name: String,
    /// Env steps (or samples) per second.
    pub per_second: f64,
    /// What `per_second` counts.
    pub unit: &'static str,
}

/// Env steps per second of `num_envs` worlds stepped with random actions for about `budget`.
pub fn world_throughput(config: &Config, num_envs: usize, threads: usize, budget: Duration) -> f64 {
    let lanes = (threads > 1).then(|| Arc::new(Lanes::new(threads).expect("helper threads")));
    let mut env = VecEnv::from_config(config, num_envs, 1, lanes);
    let (steps, wall) = step_randomly(&mut env, budget);
    steps as f64 / wall.as_secs_f64()
}

/// Steps `env` with uniformly random actions, 64 steps at a time, for about `budget`; returns
/// the env steps taken and the time they took.
fn step_randomly(env: &mut VecEnv, budget: Duration) -> (u64, Duration) {
    let mut act = random_actor(env.action_space().clone(), env.obs_dim(), 2);
    let mut actions = Vec::new();
    let start = Instant::now();
    let mut steps = 0u64;
    while start.elapsed() < budget {
        for _ in 0..64 {
            act(&env.obs, &mut actions).expect("random actions cannot fail");
            env.step(&actions);
        }
        steps += 64 * env.num_envs() as u64;
    }
    (steps, start.elapsed())
}

/// Where `num_envs` worlds stepped on one thread with random actions spend about `budget`:
/// the wall time and the worlds' own breakdown, for worlds that keep one (the 3D worlds).
pub fn world_breakdown(
    config: &Config,
    num_envs: usize,
    budget: Duration,
) -> Option<(u64, Duration, StepTimes)> {
    let mut env = VecEnv::from_config(config, num_envs, 1, None);
    env.set_step_timing(true);
    env.step_times()?;
    let (steps, wall) = step_randomly(&mut env, budget);
    Some((steps, wall, env.step_times()?))
}

/// Prints [`world_breakdown`] as a Markdown table: µs per env step and share of each part.
fn print_world_breakdown(config: &Config, num_envs: usize, budget: Duration) {
    let Some((steps, wall, t)) = world_breakdown(config, num_envs, budget) else {
        return;
    };
    let per = |d: Duration| d.as_secs_f64() * 1e6 / steps.max(1) as f64;
    let share = |d: Duration| 100.0 * d.as_secs_f64() / wall.as_secs_f64().max(1e-12);
    let other = wall.saturating_sub(t.total());
    println!();
    println!(
        "| where the world step goes ({num_envs} worlds, 1 thread, random actions, {:.0} env steps/s) | µs per env step | share |",
        steps as f64 / wall.as_secs_f64().max(1e-12)
    );
    println!("|---|---:|---:|");
    for (name, d) in [
        ("rapier physics steps", t.physics),
        ("rotor forces, torques, drag, wind", t.forces),
        ("contact look-ups", t.contacts),
        ("observation (state, rays, noise, history)", t.observation),
        ("reward and episode rules", t.rules),
        ("resets", t.resets),
        ("other (actions, autoreset, bookkeeping)", other),
    ] {
        println!("| {name} | {:.2} | {:.1}% |", per(d), share(d));
    }
}

/// Batched policy forwards (with sampling) per second at `batch` rows.
pub fn act_throughput(config: &Config, batch: usize, budget: Duration) -> Result<f64> {
    let (policy, env, mut rng) = build(config)?;
    let obs: Vec<f32> = env
        .obs
        .iter()
        .cycle()
        .take(batch * env.obs_dim())
        .copied()
        .collect();
    let start = Instant::now();
    let mut calls = 0u64;
    while start.elapsed() < budget {
        for _ in 0..64 {
            policy.act(&obs, false, &mut rng)?;
        }
        calls += 64;
    }
    Ok(calls as f64 / start.elapsed().as_secs_f64())
}

/// Result of an end-to-end training measurement.
#[derive(Debug, Clone)]
pub struct TrainBench {
    /// Env steps trained.
    pub env_steps: u64,
    /// Wall time.
    pub wall: Duration,
    /// CPU time used (user + system), when known.
    pub cpu: Option<Duration>,
    /// Where the time went.
    pub profile: Profile,
}

/// CPU time this process has used (user + system), from `/proc/self/stat`; `None` elsewhere.
/// On a busy machine, env steps per CPU-second is the figure that other processes do not bend.
pub fn process_cpu_time() -> Option<Duration> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    let after = &stat[stat.rfind(')')? + 2..];
    let f: Vec<&str> = after.split_whitespace().collect();
    let ticks: u64 = f.get(11)?.parse::<u64>().ok()? + f.get(12)?.parse::<u64>().ok()?;
    Some(Duration::from_millis(ticks * 10))
}

/// Trains `updates` updates of `config` (after one warm-up update) and profiles them.
pub fn train_throughput(config: &Config, updates: usize) -> Result<TrainBench> {
    let (mut policy, mut env, mut rng) = build(config)?;
    let mut algo = make_algorithm(config, &policy)?;
    algo.update(&mut env, &mut policy, &mut rng, 0.0)?;
    let before = algo.profile();
    let cpu0 = process_cpu_time();
    let start = Instant::now();
    let mut env_steps = 0;
    for i in 0..updates {
        let u = algo.update(&mut env, &mut policy, &mut rng, i as f64 / updates as f64)?;
        env_steps += u.env_steps;
    }
    let wall = start.elapsed();
    let cpu = process_cpu_time()
        .zip(cpu0)
        .map(|(a, b)| a.saturating_sub(b));
    let after = algo.profile();
    let d = |a: Duration, b: Duration| a.saturating_sub(b);
    Ok(TrainBench {
        env_steps,
        wall,
        cpu,
        profile: Profile {
            physics: d(after.physics, before.physics),
            policy_act: d(after.policy_act, before.policy_act),
            loss_forward: d(after.loss_forward, before.loss_forward),
            backward: d(after.backward, before.backward),
            grad_clip: d(after.grad_clip, before.grad_clip),
            optimizer: d(after.optimizer, before.optimizer),
        },
    })
}

/// One training configuration the suite compares: the fused or plain path on some threads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Variant {
    /// Fused ops (`train.fused`).
    pub fused: bool,
    /// Threads (`train.threads`).
    pub threads: usize,
    /// Slices of each PPO minibatch's gradient (`ppo.gradient_shards`); 0 keeps the config's.
    pub shards: usize,
}

impl Variant {
    /// Column label.
    pub fn label(&self) -> String {
        let path = if self.fused { "fused" } else { "plain" };
        let t = if self.threads == 1 {
            "thread"
        } else {
            "threads"
        };
        match self.shards {
            0 => format!("{path}, {} {t}", self.threads),
            k => format!("{path}, {} {t}, {k} gradient slices", self.threads),
        }
    }

    /// `config` run this way.
    pub fn apply(&self, config: &Config) -> Config {
        let mut c = config.clone();
        c.train.fused = self.fused;
        c.train.threads = self.threads;
        if self.shards > 0 {
            c.ppo.gradient_shards = self.shards;
        }
        c
    }
}

/// One cell of the side-by-side table: what, how many per second, of what.
type Cell = (String, f64, &'static str);

/// The variants `bench` compares: fused on one and two threads (the config's gradient slices,
/// then two slices side by side, PPO's data-parallel update), and the plain reference.
pub const VARIANTS: [Variant; 4] = [
    Variant {
        fused: true,
        threads: 1,
        shards: 0,
    },
    Variant {
        fused: true,
        threads: 2,
        shards: 0,
    },
    Variant {
        fused: true,
        threads: 2,
        shards: 2,
    },
    Variant {
        fused: false,
        threads: 1,
        shards: 0,
    },
];

/// Runs the whole suite for `config` and prints it as Markdown tables: the world alone, then
/// the policy forward, the update and end-to-end training for each of [`VARIANTS`] side by side,
/// then where the training time goes on each path. Returns the rows (`name [variant]`).
pub fn run_and_print(config: &Config, updates: usize) -> Result<Vec<BenchRow>> {
    let budget = Duration::from_millis(1500);
    let world = config.env.name.as_str();
    let n = config.env.num_envs;
    let algo = config.train.algo.as_str();
    let mut rows = vec![
        BenchRow {
            name: format!("{world} world alone, 1 world"),
            per_second: world_throughput(config, 1, 1, budget),
            unit: "env steps/s",
        },
        BenchRow {
            name: format!("{world} world alone, {n} worlds, 1 thread"),
            per_second: world_throughput(config, n, 1, budget),
            unit: "env steps/s",
        },
        BenchRow {
            name: format!("{world} world alone, 64 worlds, 2 threads"),
            per_second: world_throughput(config, 64, 2, budget),
            unit: "env steps/s",
        },
    ];
    println!("| benchmark | throughput |");
    println!("|---|---:|");
    for r in &rows {
        println!("| {} | {:.0} {} |", r.name, r.per_second, r.unit);
    }
    print_world_breakdown(config, n, budget);
    let secs = |d: Duration| d.as_secs_f64();
    let mut columns: Vec<(Variant, Vec<Cell>, TrainBench)> = Vec::new();
    for v in VARIANTS {
        let c = v.apply(config);
        let acts = act_throughput(&c, n, budget)?;
        let t = train_throughput(&c, updates)?;
        let p = &t.profile;
        let update_time = p.loss_forward + p.backward + p.grad_clip + p.optimizer;
        let mut cells = vec![
            (
                format!("policy forward + sampling, batch {n}"),
                acts * n as f64,
                "env steps/s",
            ),
            (
                format!("{algo} update alone"),
                t.env_steps as f64 / secs(update_time).max(1e-9),
                "env steps/s",
            ),
            (
                format!("{algo} training end to end ({} env steps)", t.env_steps),
                t.env_steps as f64 / secs(t.wall),
                "env steps/s",
            ),
        ];
        if let Some(cpu) = t.cpu {
            cells.push((
                format!("{algo} training end to end, per CPU-second"),
                t.env_steps as f64 / secs(cpu).max(1e-9),
                "env steps/CPU-s",
            ));
        }
        columns.push((v, cells, t));
    }
    println!();
    print!("| training |");
    for (v, _, _) in &columns {
        print!(" {} |", v.label());
    }
    println!();
    println!("|---|{}", "---:|".repeat(columns.len()));
    for (k, (name, _, unit)) in columns[0].1.iter().enumerate() {
        print!("| {name} ({unit}) |");
        for (v, cells, _) in &columns {
            let value = cells.get(k).map(|c| c.1).unwrap_or(f64::NAN);
            print!(" {value:.0} |");
            rows.push(BenchRow {
                name: format!("{name} [{}]", v.label()),
                per_second: value,
                unit,
            });
        }
        println!();
    }
    println!();
    print!("| where end-to-end training time goes |");
    for (v, _, _) in &columns {
        print!(" {} |", v.label());
    }
    println!();
    println!("|---|{}", "---:|".repeat(columns.len()));
    let shares: Vec<Vec<(&str, f64)>> = columns
        .iter()
        .map(|(_, _, t)| {
            let p = &t.profile;
            let total = secs(t.wall);
            let known = secs(
                p.physics + p.policy_act + p.loss_forward + p.backward + p.grad_clip + p.optimizer,
            );
            vec![
                ("physics (rapier, world stepping)", secs(p.physics) / total),
                (
                    "policy forward + sampling in rollouts",
                    secs(p.policy_act) / total,
                ),
                ("loss forward in updates", secs(p.loss_forward) / total),
                ("backward", secs(p.backward) / total),
                ("gradient-norm clipping", secs(p.grad_clip) / total),
                ("optimiser step", secs(p.optimizer) / total),
                (
                    "other (GAE, buffers, threads, logging)",
                    (total - known).max(0.0) / total,
                ),
            ]
        })
        .collect();
    for (k, (name, _)) in shares[0].iter().enumerate() {
        print!("| {name} |");
        for col in &shares {
            print!(" {:.1}% |", 100.0 * col[k].1);
        }
        println!();
    }
    Ok(rows)
}
