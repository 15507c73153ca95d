//! The perturbation grid: each condition an absolute test world, written as config overrides
//! on top of a clean nominal airframe.

use crate::config::{Config, EnvName, RandomizeConfig};
use anyhow::{bail, Result};

/// One test condition: a name (valid as one command-line argument) and the `section.key=value`
/// overrides that make its world.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Condition {
    /// The name `--condition` takes and the table shows.
    pub name: &'static str,
    /// Overrides applied, in order, on top of the clean nominal config ([`clean_nominal`]).
    pub overrides: &'static [&'static str],
}

/// Sensor noise: σ 5 mm on position, 1 cm/s on velocity, 0.05 rad/s on the body rates.
macro_rules! noise {
    () => {
        [
            "randomize.position_noise=[0.005, 0.005]",
            "randomize.velocity_noise=[0.01, 0.01]",
            "randomize.angular_velocity_noise=[0.05, 0.05]",
        ]
    };
}

/// Joins override lists at compile time.
macro_rules! overrides {
    ($($list:expr),* $(,)?) => {{
        const PARTS: &[&[&str]] = &[$(&$list),*];
        const LEN: usize = {
            let mut n = 0;
            let mut i = 0;
            while i < PARTS.len() {
                n += PARTS[i].len();
                i += 1;
            }
            n
        };
        const ALL: [&str; LEN] = {
            let mut out = [""; LEN];
            let (mut k, mut i) = (0, 0);
            while i < PARTS.len() {
                let mut j = 0;
                while j < PARTS[i].len() {
                    out[k] = PARTS[i][j];
                    k += 1;
                    j += 1;
                }
                i += 1;
            }
            out
        };
        &ALL
    }};
}

/// The grid, in the order the table shows it: the nominal airframe, each perturbation alone
/// (mass and thrust constant ±20%, one control step of action latency, a first-order motor lag
/// of τ = 0.05 s, sensor noise, a steady side wind of 5% of the weight), then two combinations.
/// The scales perturb the TRUE airframe; the command map keeps the nominal constants.
pub const CONDITIONS: &[Condition] = &[
    Condition {
        name: "nominal",
        overrides: &[],
    },
    Condition {
        name: "mass x0.8",
        overrides: &["randomize.mass=[0.8, 0.8]"],
    },
    Condition {
        name: "mass x1.2",
        overrides: &["randomize.mass=[1.2, 1.2]"],
    },
    Condition {
        name: "thrust x0.8",
        overrides: &["randomize.thrust=[0.8, 0.8]"],
    },
    Condition {
        name: "thrust x1.2",
        overrides: &["randomize.thrust=[1.2, 1.2]"],
    },
    Condition {
        name: "latency 1 step",
        overrides: &["randomize.latency_steps=[1, 1]"],
    },
    Condition {
        name: "motor lag 0.05 s",
        overrides: &["quad3d.motor_tau=0.05"],
    },
    Condition {
        name: "sensor noise",
        overrides: &noise!(),
    },
    Condition {
        name: "wind 5%",
        overrides: &["randomize.wind=[0.05, 0.05]"],
    },
    Condition {
        name: "combined heavy",
        overrides: overrides!(
            [
                "randomize.mass=[1.2, 1.2]",
                "randomize.thrust=[0.9, 0.9]",
                "randomize.latency_steps=[1, 1]",
                "quad3d.motor_tau=0.05",
                "randomize.wind=[0.05, 0.05]",
            ],
            noise!(),
        ),
    },
    Condition {
        name: "combined light",
        overrides: overrides!(
            [
                "randomize.mass=[0.8, 0.8]",
                "randomize.thrust=[1.2, 1.2]",
                "quad3d.motor_tau=0.05",
            ],
            noise!(),
        ),
    },
];

/// The conditions `names` pick, in grid order (all of them when `names` is empty); an unknown
/// name is refused in one line that lists the known ones.
pub fn select(names: &[String]) -> Result<Vec<Condition>> {
    for n in names {
        if !CONDITIONS.iter().any(|c| c.name == n.as_str()) {
            let known: Vec<String> = CONDITIONS
                .iter()
                .map(|c| format!("\"{}\"", c.name))
                .collect();
            bail!(
                "--condition: unknown condition \"{n}\" (expected one of {})",
                known.join(", ")
            );
        }
    }
    Ok(CONDITIONS
        .iter()
        .filter(|c| names.is_empty() || names.iter().any(|n| n == c.name))
        .copied()
        .collect())
}

/// Whether the grid can perturb the world `name` (the 3D worlds; the 2D ones have no airframe
/// to randomise).
pub fn perturbs(name: EnvName) -> bool {
    name.is_3d()
}

/// `config` with its airframe made clean and nominal: `[randomize]` back to its defaults (off)
/// and no motor lag, so that each condition names its absolute test world.
pub fn clean_nominal(config: &Config) -> Config {
    let mut c = config.clone();
    c.randomize = RandomizeConfig::default();
    c.quad3d.motor_tau = 0.0;
    c
}

/// The config of `condition` on top of `config`: the clean nominal airframe, then the
/// condition's overrides, through the same override and validation machinery as `--set` (a bad
/// override is refused with the key it names).
pub fn condition_config(config: &Config, condition: &Condition) -> Result<Config> {
    let text = clean_nominal(config).to_toml();
    let overrides: Vec<String> = condition.overrides.iter().map(|s| s.to_string()).collect();
    let source = format!("robustness condition \"{}\"", condition.name);
    Ok(Config::from_toml_str(&text, &source, &overrides)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_condition_makes_a_valid_hover3d_config() {
        let base = Config::from_toml_str(
            "[env]\nname = \"hover3d\"\n[randomize]\nmass = [0.5, 1.5]\n[quad3d]\nmotor_tau = 0.1\n",
            "x.toml",
            &[],
        )
        .unwrap();
        let mut names = std::collections::BTreeSet::new();
        for c in CONDITIONS {
            assert!(names.insert(c.name), "duplicate {}", c.name);
            let cfg = condition_config(&base, c).unwrap();
            assert_eq!(cfg.env.name, EnvName::Hover3d);
            if c.overrides.iter().all(|o| !o.starts_with("randomize.mass")) {
                assert_eq!(cfg.randomize.mass, [1.0, 1.0], "{}", c.name);
            }
            let lag = c.overrides.contains(&"quad3d.motor_tau=0.05");
            assert_eq!(
                cfg.quad3d.motor_tau,
                if lag { 0.05 } else { 0.0 },
                "{}",
                c.name
            );
        }
        let heavy =
            condition_config(&base, &select(&["combined heavy".into()]).unwrap()[0]).unwrap();
        assert_eq!(heavy.randomize.mass, [1.2, 1.2]);
        assert_eq!(heavy.randomize.thrust, [0.9, 0.9]);
        assert_eq!(heavy.randomize.latency_steps, [1, 1]);
        assert_eq!(heavy.randomize.position_noise, [0.005, 0.005]);
        assert_eq!(heavy.randomize.wind, [0.05, 0.05]);
    }

    #[test]
    fn selection_keeps_grid_order_and_refuses_unknown_names() {
        let picked = select(&["mass x1.2".into(), "nominal".into()]).unwrap();
        assert_eq!(
            picked.iter().map(|c| c.name).collect::<Vec<_>>(),
            ["nominal", "mass x1.2"]
        );
        assert_eq!(select(&[]).unwrap().len(), CONDITIONS.len());
        let e = select(&["mass x2".into()]).unwrap_err().to_string();
        assert!(
            e.contains("\"mass x2\"") && e.contains("\"nominal\""),
            "{e}"
        );
    }

    #[test]
    fn a_bad_override_names_its_key() {
        let base = Config::from_toml_str("[env]\nname = \"hover3d\"\n", "x.toml", &[]).unwrap();
        let bad = Condition {
            name: "bad",
            overrides: &["randomize.mass=[1.2, 0.8]"],
        };
        let e = condition_config(&base, &bad).unwrap_err().to_string();
        assert!(e.contains("randomize.mass") && e.contains("\"bad\""), "{e}");
    }
}
