//! Checkpoints: one safetensors file per saved policy, F32 tensors named like a
//! PyTorch state dict, with string metadata that lets another tool rebuild the forward pass.
//! Written to a temporary file and renamed, so a crash never leaves a torn file.

use crate::config::Config;
use crate::policy::ActorCritic;
use crate::worlds::{make_world, ActionSpace};
use candle_core::Tensor;
use rand::SeedableRng;
use safetensors::{Dtype, SafeTensors};
use serde_json::json;
use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

/// The `format` value of a policy checkpoint.
pub const POLICY_FORMAT: &str = "flightschool-policy/1";
/// The `format` value of a tabular (Q-table) checkpoint.
pub const TABLE_FORMAT: &str = "flightschool-table/1";

/// Why a checkpoint could not be written or used. Displays as one line naming the file.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    /// Opening, reading or writing failed.
    #[error("{path}: {what}: {error}")]
    Io {
        /// The file.
        path: PathBuf,
        /// What was being done.
        what: &'static str,
        /// The OS error.
        error: std::io::Error,
    },
    /// Not a complete safetensors file (truncated or corrupt).
    #[error("{path}: not a complete safetensors file (truncated or corrupt: {detail})")]
    Corrupt {
        /// The file.
        path: PathBuf,
        /// The parser's complaint.
        detail: String,
    },
    /// A safetensors file, but not one of ours, or of another format version.
    #[error("{path}: {detail}")]
    Foreign {
        /// The file.
        path: PathBuf,
        /// What is wrong with its metadata.
        detail: String,
    },
    /// Made for another world than the one asked for.
    #[error("{path}: checkpoint is for world `{found}`, expected `{expected}`")]
    WrongWorld {
        /// The file.
        path: PathBuf,
        /// The world it was trained in.
        found: String,
        /// The world asked for.
        expected: String,
    },
    /// A metadata value that does not parse, or disagrees with the file's tensors or with the
    /// config embedded in the file.
    #[error("{path}: metadata `{key}` is {found}, expected {expected}")]
    Metadata {
        /// The file.
        path: PathBuf,
        /// The metadata key.
        key: String,
        /// What the file holds.
        found: String,
        /// What it should hold, and why.
        expected: String,
    },
    /// A tensor holds NaN or infinite values (a diverged run, or a corrupted file).
    #[error(
        "{path}: tensor `{name}` has non-finite values: {bad} of {total} ({nan} NaN, {inf} \
         ±inf); refusing a diverged or corrupted checkpoint"
    )]
    NonFinite {
        /// The file.
        path: PathBuf,
        /// The tensor.
        name: String,
        /// How many values are NaN or infinite.
        bad: usize,
        /// How many are NaN.
        nan: usize,
        /// How many are ±inf.
        inf: usize,
        /// How many values the tensor has.
        total: usize,
    },
    /// A tensor is missing, has the wrong dtype or the wrong shape for the architecture.
    #[error("{path}: tensor `{name}`: {detail}")]
    Tensor {
        /// The file.
        path: PathBuf,
        /// The tensor.
        name: String,
        /// What was expected.
        detail: String,
    },
}

/// A checkpoint read from disk: its metadata and its F32 tensors.
#[derive(Debug, Clone)]
pub struct Checkpoint {
    /// Where it was read from.
    pub path: PathBuf,
    /// The header's `__metadata__`.
    pub metadata: BTreeMap<String, String>,
    /// Every tensor: shape and values.
    pub tensors: BTreeMap<String, (Vec<usize>, Vec<f32>)>,
}

/// The `action` metadata value (JSON): kind, size and bounds.
pub fn action_json(space: &ActionSpace) -> serde_json::Value {
    match space {
        ActionSpace::MultiBinary(n) => json!({"kind": "bernoulli", "size": n, "bounds": null}),
        ActionSpace::Box { low, high } => {
            json!({"kind": "gaussian", "size": low.len(), "bounds": {"low": low, "high": high}})
        }
        ActionSpace::Discrete(n) => json!({"kind": "categorical", "size": n, "bounds": null}),
    }
}

/// Writes `tensors` with `metadata` to `path` atomically and durably (temporary file, fsync,
/// rename; see `fsio::write_atomic_io`).
pub fn write_atomic(
    path: &Path,
    tensors: Vec<(String, Tensor)>,
    metadata: HashMap<String, String>,
) -> Result<(), CheckpointError> {
    let io = |what, error| CheckpointError::Io {
        path: path.to_path_buf(),
        what,
        error,
    };
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| io("cannot create folder", e))?;
    }
    let bytes = safetensors::serialize(tensors, Some(metadata))
        .map_err(|e| io("cannot serialise", std::io::Error::other(e.to_string())))?;
    crate::fsio::write_atomic_io(path, &bytes)
        .map_err(|e| io("cannot write (the previous file, if any, is intact)", e))
}

/// Saves `policy` trained under `config` after `env_steps` steps.
pub fn save_policy(
    path: &Path,
    policy: &ActorCritic,
    config: &Config,
    env_steps: u64,
) -> Result<(), CheckpointError> {
    let tensors = policy
        .named_tensors()
        .map_err(|e| CheckpointError::Tensor {
            path: path.to_path_buf(),
            name: "*".into(),
            detail: e.to_string(),
        })?;
    let mut meta = HashMap::new();
    meta.insert("format".into(), POLICY_FORMAT.into());
    meta.insert("env".into(), config.env.name.as_str().into());
    meta.insert("algo".into(), config.train.algo.as_str().into());
    meta.insert("obs_dim".into(), policy.obs_dim.to_string());
    meta.insert(
        "action".into(),
        action_json(&policy.action_space).to_string(),
    );
    meta.insert("architecture".into(), policy.describe().to_string());
    let world = crate::worlds::kind(config.env.name);
    meta.insert(
        "observation".into(),
        serde_json::json!(world.observation_names(config)).to_string(),
    );
    if let Some(map) = world.action_map(config) {
        meta.insert("action_map".into(), map.to_string());
    }
    meta.insert("config".into(), config.to_toml());
    meta.insert("env_steps".into(), env_steps.to_string());
    meta.insert("seed".into(), config.train.seed.to_string());
    meta.insert("version".into(), env!("CARGO_PKG_VERSION").into());
    write_atomic(path, tensors, meta)
}

/// The `format` metadata value of a checkpoint file (`None` when it has none), so a caller can
/// tell a policy from a Q-table before reading it with [`read`].
pub fn peek_format(path: &Path) -> Result<Option<String>, CheckpointError> {
    let bytes = std::fs::read(path).map_err(|e| CheckpointError::Io {
        path: path.to_path_buf(),
        what: "cannot read checkpoint",
        error: e,
    })?;
    let (_, header) = SafeTensors::read_metadata(&bytes).map_err(|e| CheckpointError::Corrupt {
        path: path.to_path_buf(),
        detail: format!("{e:?}"),
    })?;
    Ok(header
        .metadata()
        .as_ref()
        .and_then(|m| m.get("format").cloned()))
}

/// Reads and checks a checkpoint file: complete, ours (`format` = `expected_format`), F32, every
/// value finite, and the metadata every checkpoint carries present and well-formed (`version`,
/// `env`, `env_steps` and `obs_dim` numbers, `action` a kind and a size; see
/// [`Checkpoint::check_metadata`]). [`load_policy`] then checks the metadata against the tensors
/// and the embedded config.
pub fn read(path: &Path, expected_format: &str) -> Result<Checkpoint, CheckpointError> {
    let ckpt = read_unchecked(path, expected_format)?;
    ckpt.check_metadata()?;
    ckpt.check_finite()?;
    Ok(ckpt)
}

/// As [`read`], without the metadata and finiteness checks: what `inspect` shows before it
/// refuses a file.
pub fn read_unchecked(path: &Path, expected_format: &str) -> Result<Checkpoint, CheckpointError> {
    let bytes = std::fs::read(path).map_err(|e| CheckpointError::Io {
        path: path.to_path_buf(),
        what: "cannot read checkpoint",
        error: e,
    })?;
    let st = SafeTensors::deserialize(&bytes).map_err(|e| CheckpointError::Corrupt {
        path: path.to_path_buf(),
        detail: format!("{e:?}"),
    })?;
    let (_, header) = SafeTensors::read_metadata(&bytes).map_err(|e| CheckpointError::Corrupt {
        path: path.to_path_buf(),
        detail: format!("{e:?}"),
    })?;
    let metadata: BTreeMap<String, String> = header
        .metadata()
        .clone()
        .unwrap_or_default()
        .into_iter()
        .collect();
    let foreign = |detail: String| CheckpointError::Foreign {
        path: path.to_path_buf(),
        detail,
    };
    match metadata.get("format").map(String::as_str) {
        None => {
            return Err(foreign(
                "not a flightschool checkpoint (no `format` in its metadata)".into(),
            ))
        }
        Some(f) if f == expected_format => {}
        Some(f) if f.split('/').next() == expected_format.split('/').next() => {
            return Err(foreign(format!(
                "checkpoint format version `{f}` is not supported (expected `{expected_format}`)"
            )))
        }
        Some(f) => {
            return Err(foreign(format!(
                "checkpoint format is `{f}`, expected `{expected_format}`"
            )))
        }
    }
    let mut tensors = BTreeMap::new();
    for (name, view) in st.tensors() {
        if view.dtype() != Dtype::F32 {
            return Err(CheckpointError::Tensor {
                path: path.to_path_buf(),
                name,
                detail: format!("dtype {:?}, expected F32", view.dtype()),
            });
        }
        let values: Vec<f32> = view
            .data()
            .chunks_exact(4)
            .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .collect();
        tensors.insert(name, (view.shape().to_vec(), values));
    }
    Ok(Checkpoint {
        path: path.to_path_buf(),
        metadata,
        tensors,
    })
}

/// The action kinds an `action` metadata value may name.
const ACTION_KINDS: [&str; 3] = ["bernoulli", "gaussian", "categorical"];

impl Checkpoint {
    /// A [`CheckpointError::Metadata`] for `key` of this file.
    fn bad_meta(&self, key: &str, found: String, expected: String) -> CheckpointError {
        CheckpointError::Metadata {
            path: self.path.clone(),
            key: key.into(),
            found,
            expected,
        }
    }

    /// A metadata value parsed as a whole number, refusing anything else.
    fn meta_number(&self, key: &str) -> Result<u64, CheckpointError> {
        let text = self.meta(key)?;
        text.parse()
            .map_err(|_| self.bad_meta(key, format!("{text:?}"), "a whole number".into()))
    }

    /// The `action` metadata value: its kind and size (the JSON [`action_json`] writes).
    pub fn action_kind_and_size(&self) -> Result<(String, u64), CheckpointError> {
        let text = self.meta("action")?;
        let expected = || {
            format!(
                "a JSON object with `kind` (one of {}) and a whole-number `size`",
                ACTION_KINDS.join(", ")
            )
        };
        let v: serde_json::Value = serde_json::from_str(text)
            .map_err(|_| self.bad_meta("action", format!("{text:?}"), expected()))?;
        match (v["kind"].as_str(), v["size"].as_u64()) {
            (Some(kind), Some(size)) if ACTION_KINDS.contains(&kind) => Ok((kind.into(), size)),
            _ => Err(self.bad_meta("action", text.into(), expected())),
        }
    }

    /// Checks the metadata every checkpoint carries: `version` and `env` present, `env_steps`,
    /// `obs_dim` (and `seed`, where present) whole numbers, `action` a kind and a size, and the
    /// embedded `config` present.
    pub fn check_metadata(&self) -> Result<(), CheckpointError> {
        for key in ["version", "env", "config"] {
            if self.meta(key)?.trim().is_empty() {
                return Err(self.bad_meta(key, "empty".into(), "a value".into()));
            }
        }
        self.meta_number("env_steps")?;
        self.meta_number("obs_dim")?;
        if self.metadata.contains_key("seed") {
            self.meta_number("seed")?;
        }
        self.action_kind_and_size()?;
        Ok(())
    }

    /// Refuses any tensor holding NaN or ±inf, naming the first such tensor and how many of its
    /// values are bad.
    pub fn check_finite(&self) -> Result<(), CheckpointError> {
        for (name, (_, values)) in &self.tensors {
            let nan = values.iter().filter(|x| x.is_nan()).count();
            let inf = values.iter().filter(|x| x.is_infinite()).count();
            if nan + inf > 0 {
                return Err(CheckpointError::NonFinite {
                    path: self.path.clone(),
                    name: name.clone(),
                    bad: nan + inf,
                    nan,
                    inf,
                    total: values.len(),
                });
            }
        }
        Ok(())
    }

    /// A metadata value, or a `Foreign` error naming the missing key.
    pub fn meta(&self, key: &str) -> Result<&str, CheckpointError> {
        self.metadata
            .get(key)
            .map(String::as_str)
            .ok_or_else(|| CheckpointError::Foreign {
                path: self.path.clone(),
                detail: format!("metadata has no `{key}`"),
            })
    }

    /// The resolved config the checkpoint was trained with.
    pub fn config(&self) -> Result<Config, CheckpointError> {
        let text = self.meta("config")?;
        Config::from_recorded_toml(text, "config").map_err(|e| CheckpointError::Foreign {
            path: self.path.clone(),
            detail: format!("its embedded {e}"),
        })
    }

    /// Refuses a checkpoint of another world than `expected`.
    pub fn expect_world(&self, expected: &str) -> Result<(), CheckpointError> {
        let found = self.meta("env")?;
        if found != expected {
            return Err(CheckpointError::WrongWorld {
                path: self.path.clone(),
                found: found.into(),
                expected: expected.into(),
            });
        }
        Ok(())
    }
}

/// The first place where `found` and `expected` differ, as a JSON path (`policy[2].out`) with
/// both values; `None` when they are equal.
fn first_difference(
    found: &serde_json::Value,
    expected: &serde_json::Value,
    at: String,
) -> Option<(String, String, String)> {
    use serde_json::Value;
    let leaf = |at: String| Some((at, found.to_string(), expected.to_string()));
    match (found, expected) {
        (Value::Object(f), Value::Object(e)) => {
            let keys: std::collections::BTreeSet<&String> = f.keys().chain(e.keys()).collect();
            keys.into_iter().find_map(|k| {
                let path = if at.is_empty() {
                    k.clone()
                } else {
                    format!("{at}.{k}")
                };
                let (fv, ev) = (&f.get(k), &e.get(k));
                match (fv, ev) {
                    (Some(fv), Some(ev)) => first_difference(fv, ev, path),
                    _ => Some((
                        path,
                        fv.map_or("absent".into(), Value::to_string),
                        ev.map_or("absent".into(), Value::to_string),
                    )),
                }
            })
        }
        (Value::Array(f), Value::Array(e)) if f.len() == e.len() => f
            .iter()
            .zip(e)
            .enumerate()
            .find_map(|(i, (fv, ev))| first_difference(fv, ev, format!("{at}[{i}]"))),
        (Value::Array(f), Value::Array(e)) => Some((
            at,
            format!("{} entries", f.len()),
            format!("{} entries", e.len()),
        )),
        _ if found == expected => None,
        _ => leaf(at),
    }
}

/// Loads a policy checkpoint: rebuilds the network from its config and fills in its tensors.
/// Refuses what [`read`] refuses, a `obs_dim`, `action` or `architecture` that disagrees with the
/// world and network its embedded config builds, missing tensors and shape mismatches. Returns the
/// policy and its config.
pub fn load_policy(path: &Path) -> Result<(ActorCritic, Config, Checkpoint), CheckpointError> {
    let ckpt = read(path, POLICY_FORMAT)?;
    let config = ckpt.config()?;
    ckpt.expect_world(config.env.name.as_str())?;
    let world = make_world(&config);
    let world_name = config.world_label();
    let obs_dim = ckpt.meta_number("obs_dim")?;
    if obs_dim != world.obs_dim() as u64 {
        return Err(ckpt.bad_meta(
            "obs_dim",
            obs_dim.to_string(),
            format!(
                "{} (the observation width of its config's world {world_name})",
                world.obs_dim()
            ),
        ));
    }
    let (kind, size) = ckpt.action_kind_and_size()?;
    let space = world.action_space();
    let want = action_json(&space);
    let (want_kind, want_size) = (want["kind"].as_str().unwrap_or(""), want["size"].as_u64());
    if kind != want_kind || Some(size) != want_size {
        return Err(ckpt.bad_meta(
            "action",
            format!("kind `{kind}` of size {size}"),
            format!(
                "kind `{want_kind}` of size {} (the action space of its config's world \
                 {world_name})",
                want_size.unwrap_or(0)
            ),
        ));
    }
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    let mut policy = ActorCritic::for_algo(
        &config.policy,
        config.train.algo,
        world.obs_dim(),
        &world.action_space(),
        &mut rng,
    )
    .map_err(|e| CheckpointError::Foreign {
        path: path.to_path_buf(),
        detail: format!("cannot build its network: {e}"),
    })?;
    let text = ckpt.meta("architecture")?;
    let arch: serde_json::Value = serde_json::from_str(text).map_err(|_| {
        ckpt.bad_meta(
            "architecture",
            "not valid JSON".into(),
            "the JSON description of the network".into(),
        )
    })?;
    let described = policy.describe();
    if let Some((at, found, expected)) = first_difference(&arch, &described, String::new()) {
        return Err(ckpt.bad_meta(
            "architecture",
            format!("{found} at `{at}`"),
            format!("{expected} (the network its config builds)"),
        ));
    }
    // The weights that read the observation: the trunk's first, or the policy's and value's.
    let parts: &[&str] = match described["trunk"].is_array() {
        true => &["trunk"],
        false => &["policy", "value"],
    };
    let first_layers: Vec<String> = parts
        .iter()
        .filter_map(|part| described[part].as_array()?.first()?["weight"].as_str())
        .map(String::from)
        .collect();
    for (name, shape) in policy.expected_shapes() {
        let tensor_err = |detail: String| CheckpointError::Tensor {
            path: path.to_path_buf(),
            name: name.clone(),
            detail,
        };
        let (found, values) = ckpt
            .tensors
            .get(&name)
            .ok_or_else(|| tensor_err("missing from the file".into()))?;
        if *found != shape {
            // A first layer's input width is the observation width.
            let inputs = match (found.last(), shape.last()) {
                (Some(&f), Some(&e)) if first_layers.contains(&name) && f != e => {
                    format!(" (it takes {f} inputs, metadata `obs_dim` is {obs_dim})")
                }
                _ => String::new(),
            };
            return Err(tensor_err(format!(
                "has shape {found:?}, expected {shape:?} for this architecture{inputs}"
            )));
        }
        policy
            .set_tensor(&name, values)
            .map_err(|e| tensor_err(e.to_string()))?;
    }
    Ok((policy, config, ckpt))
}
