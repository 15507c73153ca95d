//! Per-update metrics: the schema of `metrics.csv` (its row type and columns), the writer, the
//! reader the sweep uses, and the rolling episode window. The algorithms fill [`UpdateStats`];
//! everything that writes or reads the file goes through this module.

use crate::snapshot::Snapshot;
use crate::worlds::{EpisodeRecord, Outcome, MAX_REWARD_TERMS};
use anyhow::{Context, Result};
use std::collections::VecDeque;
use std::path::Path;

/// What one update learned and measured (the per-update metrics that are not episode
/// statistics).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct UpdateStats {
    /// Mean policy (surrogate) loss.
    pub policy_loss: f32,
    /// Mean value loss.
    pub value_loss: f32,
    /// Mean entropy of the action distribution.
    pub entropy: f32,
    /// Mean approximate KL divergence between old and new policy.
    pub approx_kl: f32,
    /// Fraction of samples whose ratio was clipped.
    pub clip_fraction: f32,
    /// Explained variance of the value predictions.
    pub explained_variance: f32,
    /// Learning rate used.
    pub learning_rate: f32,
    /// Global gradient norm before clipping (mean over steps).
    pub grad_norm: f32,
    /// SAC and TD3: the critics' mean Q on their batches.
    pub q_value: Option<f32>,
    /// SAC: the entropy temperature α.
    pub temperature: Option<f32>,
    /// SAC and TD3: transitions in the replay buffer.
    pub buffer_size: Option<u64>,
}

/// Episodes the rolling statistics average over (as Stable-Baselines3's `ep_info_buffer`).
pub const EPISODE_WINDOW: usize = 100;

/// One line of `metrics.csv`: the per-update metrics.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct MetricsRow {
    /// Env steps so far.
    pub env_steps: u64,
    /// Episodes finished so far.
    pub episodes: u64,
    /// Mean return over the last episodes.
    pub mean_return: f32,
    /// Success rate over the last episodes.
    pub success_rate: f32,
    /// Mean length over the last episodes.
    pub mean_length: f32,
    /// Mean targets (goals, pickups) reached per episode over the last episodes.
    pub mean_targets: f32,
    /// Loss and optimiser statistics of this update.
    pub stats: UpdateStats,
    /// Env steps per second, whole run so far.
    pub steps_per_second: f32,
    /// Seconds since the run started.
    pub wall_s: f32,
    /// Deterministic success rate on held-out episodes, when this update was evaluated.
    pub eval_success_rate: Option<f32>,
    /// Mean return of those held-out episodes, when this update was evaluated.
    pub eval_mean_return: Option<f32>,
    /// Each named reward term's mean per episode over the last episodes (the reward-term
    /// breakdown); written as extra `term_<name>` columns after [`COLUMNS`].
    pub terms: TermMeans,
}

/// The reward-term breakdown of one metrics row: the world's term names and each term's sum
/// per episode, averaged over the episode window. Empty (no names) where not tracked.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct TermMeans {
    /// The world's reward-term names ([`crate::worlds::World::reward_terms`]).
    pub names: &'static [&'static str],
    /// Mean per episode of each term, in `names` order (the rest are 0); `None` when no
    /// episode in the window tracked its terms (the columns are then left empty).
    pub means: Option<[f32; MAX_REWARD_TERMS]>,
}

/// Header names of the reward-term columns for terms `names`: `term_<name>`.
pub fn term_columns(names: &[&str]) -> Vec<String> {
    names.iter().map(|n| format!("term_{n}")).collect()
}

/// Column names of `metrics.csv`, in order.
pub const COLUMNS: [&str; 21] = [
    "env_steps",
    "episodes",
    "mean_return",
    "success_rate",
    "mean_length",
    "mean_targets",
    "policy_loss",
    "value_loss",
    "entropy",
    "approx_kl",
    "clip_fraction",
    "explained_variance",
    "learning_rate",
    "grad_norm",
    "q_value",
    "temperature",
    "buffer_size",
    "steps_per_second",
    "wall_s",
    "eval_success_rate",
    "eval_mean_return",
];

impl MetricsRow {
    /// The row as CSV fields, in [`COLUMNS`] order.
    pub fn fields(&self) -> Vec<String> {
        let s = &self.stats;
        vec![
            self.env_steps.to_string(),
            self.episodes.to_string(),
            format!("{:.4}", self.mean_return),
            format!("{:.4}", self.success_rate),
            format!("{:.2}", self.mean_length),
            format!("{:.3}", self.mean_targets),
            format!("{:.6}", s.policy_loss),
            format!("{:.6}", s.value_loss),
            format!("{:.6}", s.entropy),
            format!("{:.6}", s.approx_kl),
            format!("{:.4}", s.clip_fraction),
            format!("{:.4}", s.explained_variance),
            format!("{:.3e}", s.learning_rate),
            format!("{:.4}", s.grad_norm),
            s.q_value.map(|v| format!("{v:.4}")).unwrap_or_default(),
            s.temperature.map(|v| format!("{v:.5}")).unwrap_or_default(),
            s.buffer_size.map(|v| v.to_string()).unwrap_or_default(),
            format!("{:.0}", self.steps_per_second),
            format!("{:.2}", self.wall_s),
            self.eval_success_rate
                .map(|v| format!("{v:.4}"))
                .unwrap_or_default(),
            self.eval_mean_return
                .map(|v| format!("{v:.4}"))
                .unwrap_or_default(),
        ]
        .into_iter()
        .chain((0..self.terms.names.len()).map(|i| {
            self.terms
                .means
                .map(|m| format!("{:.4}", m[i]))
                .unwrap_or_default()
        }))
        .collect()
    }
}

/// Appends rows to a CSV file, header first.
pub struct CsvLog {
    file: csv::Writer<std::fs::File>,
}

impl CsvLog {
    /// Creates (truncates) `path` and writes the header.
    pub fn create(path: &Path) -> std::io::Result<CsvLog> {
        CsvLog::create_with_terms(path, &[])
    }

    /// Like [`CsvLog::create`], with one `term_<name>` column per reward term after [`COLUMNS`]
    /// (rows then carry [`MetricsRow::terms`] with the same names).
    pub fn create_with_terms(path: &Path, names: &[&str]) -> std::io::Result<CsvLog> {
        let mut file = crate::fsio::csv_writer(std::fs::File::create(path)?);
        let header: Vec<String> = COLUMNS
            .iter()
            .map(|c| c.to_string())
            .chain(term_columns(names))
            .collect();
        file.write_record(&header)?;
        file.flush()?;
        Ok(CsvLog { file })
    }

    /// Continues a log a killed or stopped run wrote: keeps its first `keep_bytes` bytes (the
    /// header and the rows up to the run's saved state; rows written after it are dropped, the
    /// resumed run writes them again) and appends after them. Fails when the file is shorter.
    pub fn resume(path: &Path, keep_bytes: u64) -> Result<CsvLog> {
        let mut file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .open(path)
            .with_context(|| {
                format!("{}: cannot open to continue the run's log", path.display())
            })?;
        let len = file.metadata()?.len();
        if len < keep_bytes {
            anyhow::bail!(
                "{}: has {len} bytes, fewer than the {keep_bytes} the saved state counted \
                 (rows were lost)",
                path.display()
            );
        }
        file.set_len(keep_bytes)?;
        use std::io::Seek;
        file.seek(std::io::SeekFrom::End(0))?;
        Ok(CsvLog {
            file: crate::fsio::csv_writer(file),
        })
    }

    /// Bytes in the file so far (every written row is flushed).
    pub fn bytes(&self) -> std::io::Result<u64> {
        Ok(self.file.get_ref().metadata()?.len())
    }

    /// Flushes the file to disk (fsync), so a saved state never counts rows the disk lost.
    pub fn sync(&mut self) -> std::io::Result<()> {
        self.file.flush()?;
        self.file.get_ref().sync_data()
    }

    /// Writes one row and flushes, so a killed run keeps its curve.
    pub fn write(&mut self, row: &MetricsRow) -> std::io::Result<()> {
        self.file.write_record(row.fields())?;
        self.file.flush()
    }
}

/// The last [`EPISODE_WINDOW`] finished episodes.
#[derive(Debug, Default, Clone)]
pub struct EpisodeWindow {
    recent: VecDeque<EpisodeRecord>,
    /// Episodes seen in total.
    pub total: u64,
}

impl EpisodeWindow {
    /// Adds finished episodes.
    pub fn extend(&mut self, eps: &[EpisodeRecord]) {
        for e in eps {
            if self.recent.len() == EPISODE_WINDOW {
                self.recent.pop_front();
            }
            self.recent.push_back(*e);
            self.total += 1;
        }
    }

    /// (mean return, success rate, mean length) over the window; zeros when empty.
    pub fn means(&self) -> (f32, f32, f32) {
        let n = self.recent.len().max(1) as f32;
        let ret = self.recent.iter().map(|e| e.ret).sum::<f32>() / n;
        let succ = self.recent.iter().filter(|e| e.success).count() as f32 / n;
        let len = self.recent.iter().map(|e| e.length as f32).sum::<f32>() / n;
        (ret, succ, len)
    }

    /// Each reward term's mean per episode over the window's episodes that tracked their terms
    /// (`names`: the world's term names); zeros when none did.
    pub fn term_means(&self, names: &'static [&'static str]) -> TermMeans {
        let mut means = [0.0; MAX_REWARD_TERMS];
        let mut n = 0usize;
        for terms in self.recent.iter().filter_map(|e| e.terms) {
            n += 1;
            for (m, t) in means.iter_mut().zip(terms) {
                *m += t;
            }
        }
        for m in &mut means {
            *m /= n.max(1) as f32;
        }
        TermMeans {
            names,
            means: (n > 0).then_some(means),
        }
    }

    /// Saves the window's episodes and count under `prefix`.
    pub fn save_state(&self, s: &mut Snapshot, prefix: &str) {
        let e = &self.recent;
        s.put(
            &format!("{prefix}ret"),
            &e.iter().map(|e| e.ret).collect::<Vec<_>>(),
        );
        s.put(
            &format!("{prefix}length"),
            &e.iter().map(|e| e.length).collect::<Vec<_>>(),
        );
        s.put(
            &format!("{prefix}targets"),
            &e.iter().map(|e| e.targets).collect::<Vec<_>>(),
        );
        let outcome = |o: Outcome| Outcome::ALL.iter().position(|&a| a == o).unwrap_or(0) as u8;
        s.put(
            &format!("{prefix}outcome"),
            &e.iter().map(|e| outcome(e.outcome)).collect::<Vec<_>>(),
        );
        let flags = |e: &EpisodeRecord| e.success as u8 | ((e.terms.is_some() as u8) << 1);
        s.put(
            &format!("{prefix}flags"),
            &e.iter().map(flags).collect::<Vec<_>>(),
        );
        let terms: Vec<f32> = e.iter().flat_map(|e| e.terms.unwrap_or_default()).collect();
        s.put(&format!("{prefix}terms"), &terms);
        s.put_scalar(&format!("{prefix}total"), self.total);
    }

    /// Restores what [`EpisodeWindow::save_state`] saved.
    pub fn load_state(s: &Snapshot, prefix: &str) -> Result<EpisodeWindow> {
        let ret = s.get::<f32>(&format!("{prefix}ret"))?;
        let n = ret.len();
        let length = s.get_len::<u32>(&format!("{prefix}length"), n)?;
        let targets = s.get_len::<u32>(&format!("{prefix}targets"), n)?;
        let outcome = s.get_len::<u8>(&format!("{prefix}outcome"), n)?;
        let flags = s.get_len::<u8>(&format!("{prefix}flags"), n)?;
        let terms = s.get_len::<f32>(&format!("{prefix}terms"), n * MAX_REWARD_TERMS)?;
        let recent = (0..n)
            .map(|i| EpisodeRecord {
                ret: ret[i],
                length: length[i],
                outcome: Outcome::ALL[(outcome[i] as usize).min(Outcome::ALL.len() - 1)],
                success: flags[i] & 1 != 0,
                targets: targets[i],
                terms: (flags[i] & 2 != 0).then(|| {
                    terms[i * MAX_REWARD_TERMS..(i + 1) * MAX_REWARD_TERMS]
                        .try_into()
                        .expect("MAX_REWARD_TERMS values")
                }),
            })
            .collect();
        Ok(EpisodeWindow {
            recent,
            total: s.get_scalar(&format!("{prefix}total"))?,
        })
    }

    /// Mean targets reached per episode over the window; 0 when empty.
    pub fn mean_targets(&self) -> f32 {
        let n = self.recent.len().max(1) as f32;
        self.recent.iter().map(|e| e.targets as f32).sum::<f32>() / n
    }
}

/// Reads a run's `metrics.csv` back with every column the learning curves draw: the statistics,
/// timings, held-out success and the reward terms of `names` (a resumed run plots its whole
/// history from it). A column the file lacks reads as 0 (held-out success and reward terms as
/// none); an empty held-out success or reward-term cell reads as none (updates without an
/// evaluation, episodes without terms). Any other cell that is not a number is an error that
/// names the file, the row (1 = the first after the header) and the column.
pub fn read_metrics_with_terms(
    path: &Path,
    names: &'static [&'static str],
) -> Result<Vec<MetricsRow>> {
    let text = std::fs::read(path).with_context(|| format!("{}: cannot read", path.display()))?;
    let mut reader = crate::fsio::csv_reader(&text);
    let header = reader
        .headers()
        .with_context(|| format!("{}: cannot read the header", path.display()))?
        .clone();
    let col = |name: &str| header.iter().position(|h| h == name);
    let term_cols: Vec<(String, Option<usize>)> = term_columns(names)
        .into_iter()
        .map(|c| {
            let i = col(&c);
            (c, i)
        })
        .collect();
    let mut rows = Vec::new();
    for (i, record) in reader.records().enumerate() {
        let row = i + 1;
        let record = record.with_context(|| format!("{}: row {row}", path.display()))?;
        // The cell of column `name` (at `index`): none where the file lacks the column or the
        // cell is empty, an error where it is not a number.
        let cell = |name: &str, index: Option<usize>| -> Result<Option<f64>> {
            match index.and_then(|i| record.get(i)) {
                None | Some("") => Ok(None),
                Some(v) => v.parse::<f64>().map(Some).map_err(|_| {
                    anyhow::anyhow!(
                        "{}: row {row}, column `{name}`: {v:?} is not a number",
                        path.display()
                    )
                }),
            }
        };
        let get = |name: &str| cell(name, col(name));
        // A column every row fills: an empty cell is an error too.
        let required = |name: &str| -> Result<f64> {
            let index = col(name);
            if index.and_then(|i| record.get(i)) == Some("") {
                anyhow::bail!(
                    "{}: row {row}, column `{name}`: \"\" is not a number",
                    path.display()
                );
            }
            Ok(cell(name, index)?.unwrap_or(0.0))
        };
        let num = |name: &str| -> Result<f32> { Ok(required(name)? as f32) };
        let mut means = [0.0; MAX_REWARD_TERMS];
        let mut any = false;
        for (m, (name, c)) in means.iter_mut().zip(&term_cols) {
            if let Some(v) = cell(name, *c)? {
                *m = v as f32;
                any = true;
            }
        }
        rows.push(MetricsRow {
            env_steps: required("env_steps")? as u64,
            episodes: required("episodes")? as u64,
            mean_return: num("mean_return")?,
            success_rate: num("success_rate")?,
            mean_length: num("mean_length")?,
            mean_targets: num("mean_targets")?,
            stats: UpdateStats {
                policy_loss: num("policy_loss")?,
                value_loss: num("value_loss")?,
                entropy: num("entropy")?,
                approx_kl: num("approx_kl")?,
                clip_fraction: num("clip_fraction")?,
                explained_variance: num("explained_variance")?,
                learning_rate: num("learning_rate")?,
                grad_norm: num("grad_norm")?,
                q_value: get("q_value")?.map(|v| v as f32),
                temperature: get("temperature")?.map(|v| v as f32),
                buffer_size: get("buffer_size")?.map(|v| v as u64),
            },
            steps_per_second: num("steps_per_second")?,
            wall_s: num("wall_s")?,
            eval_success_rate: get("eval_success_rate")?.map(|v| v as f32),
            eval_mean_return: get("eval_mean_return")?.map(|v| v as f32),
            terms: TermMeans {
                names,
                means: any.then_some(means),
            },
        });
    }
    Ok(rows)
}

/// Reads a run's `metrics.csv` back without its reward terms (what the sweep plots).
pub fn read_metrics(path: &Path) -> Result<Vec<MetricsRow>> {
    read_metrics_with_terms(path, &[])
}

#[cfg(test)]
mod tests {
    use super::*;

    fn temp_dir(name: &str) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("metrics-{name}-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn the_log_reads_back_with_its_empty_cells_as_none() {
        let dir = temp_dir("roundtrip");
        let path = dir.join("metrics.csv");
        const NAMES: &[&str] = &["a", "b"];
        let mut log = CsvLog::create_with_terms(&path, NAMES).unwrap();
        let mut row = MetricsRow {
            env_steps: 2048,
            episodes: 3,
            mean_return: -1.25,
            success_rate: 0.5,
            eval_success_rate: Some(0.75),
            terms: TermMeans {
                names: NAMES,
                means: Some([0.5; MAX_REWARD_TERMS]),
            },
            ..MetricsRow::default()
        };
        row.stats.learning_rate = 3e-4;
        log.write(&row).unwrap();
        let bare = MetricsRow {
            env_steps: 4096,
            eval_success_rate: None,
            terms: TermMeans {
                names: NAMES,
                means: None,
            },
            ..row
        };
        log.write(&bare).unwrap();
        drop(log);
        let text = std::fs::read_to_string(&path).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[0], format!("{},term_a,term_b", COLUMNS.join(",")));
        assert_eq!(lines[1], row.fields().join(","));
        assert!(lines[2].ends_with(",,,"), "{}", lines[2]);
        let back = read_metrics_with_terms(&path, NAMES).unwrap();
        assert_eq!(back.len(), 2);
        assert_eq!(back[0].eval_success_rate, Some(0.75));
        assert_eq!(back[0].terms.means.map(|m| m[1]), Some(0.5));
        assert_eq!(back[0].stats.learning_rate, 3e-4);
        assert_eq!(back[1].env_steps, 4096);
        assert_eq!(back[1].eval_success_rate, None);
        assert_eq!(back[1].terms.means, None);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_bad_cell_is_an_error_naming_file_row_and_column() {
        let dir = temp_dir("bad");
        let path = dir.join("metrics.csv");
        let mut log = CsvLog::create(&path).unwrap();
        for k in 0..12 {
            log.write(&MetricsRow {
                env_steps: k,
                ..MetricsRow::default()
            })
            .unwrap();
        }
        drop(log);
        let text = std::fs::read_to_string(&path).unwrap();
        let mut lines: Vec<String> = text.lines().map(String::from).collect();
        let mut cells: Vec<&str> = lines[12].split(',').collect();
        cells[2] = "abc";
        lines[12] = cells.join(",");
        std::fs::write(&path, lines.join("\n") + "\n").unwrap();
        let err = read_metrics(&path).unwrap_err().to_string();
        assert_eq!(
            err,
            format!(
                "{}: row 12, column `mean_return`: \"abc\" is not a number",
                path.display()
            )
        );
        let mut cells: Vec<&str> = lines[3].split(',').collect();
        cells[0] = "";
        lines[3] = cells.join(",");
        std::fs::write(&path, lines.join("\n") + "\n").unwrap();
        let err = read_metrics(&path).unwrap_err().to_string();
        assert!(
            err.ends_with("row 3, column `env_steps`: \"\" is not a number"),
            "{err}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
