//! A policy's exact training state — every variable and the observation normaliser's f64
//! statistics — saved into and restored from a [`Snapshot`] (checkpoints round the
//! normaliser to f32; a resumed run needs it exact).

use super::fused::kernels::with_f32;
use super::ActorCritic;
use crate::snapshot::Snapshot;
use anyhow::{Context, Result};
use candle_core::Tensor;

impl ActorCritic {
    /// Saves every variable (one flat vector each, in [`ActorCritic::vars`] order) and the
    /// normaliser's statistics under `prefix`.
    pub fn save_state(&self, s: &mut Snapshot, prefix: &str) -> Result<()> {
        for (i, var) in self.vars().iter().enumerate() {
            let values: Vec<f32> = var.as_tensor().flatten_all()?.to_vec1()?;
            s.put(&format!("{prefix}var{i}"), &values);
        }
        if let Some(n) = &self.obs_norm {
            s.put(&format!("{prefix}obs_norm.mean"), &n.mean);
            s.put(&format!("{prefix}obs_norm.var"), &n.var);
            s.put_scalar(&format!("{prefix}obs_norm.count"), n.count);
        }
        Ok(())
    }

    /// Restores what [`ActorCritic::save_state`] saved into this policy of the same architecture.
    pub fn load_state(&mut self, s: &Snapshot, prefix: &str) -> Result<()> {
        for (i, var) in self.vars().iter().enumerate() {
            let name = format!("{prefix}var{i}");
            let values = s.get_len::<f32>(&name, var.elem_count())?;
            var.set(&Tensor::from_vec(values, var.shape(), var.device())?)
                .with_context(|| format!("tensor `{name}`"))?;
        }
        if let Some(n) = &mut self.obs_norm {
            let d = n.mean.len();
            n.mean = s.get_len(&format!("{prefix}obs_norm.mean"), d)?;
            n.var = s.get_len(&format!("{prefix}obs_norm.var"), d)?;
            n.count = s.get_scalar(&format!("{prefix}obs_norm.count"))?;
        }
        Ok(())
    }

    /// The first variable holding a NaN or infinity, as (its index in [`ActorCritic::vars`],
    /// the number of bad values); `None` when every parameter is finite.
    pub fn first_non_finite_var(&self) -> Result<Option<(usize, usize)>> {
        for (i, var) in self.vars().iter().enumerate() {
            // Read in place: this runs after every update.
            let bad = with_f32(var.as_tensor(), "finite-check", |v| {
                v.iter().filter(|x| !x.is_finite()).count()
            })?;
            if bad > 0 {
                return Ok(Some((i, bad)));
            }
        }
        Ok(None)
    }
}
