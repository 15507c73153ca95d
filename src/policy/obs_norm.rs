//! Running observation normalisation, part of the policy and of its checkpoint.

/// Running mean and variance per observation value (parallel Welford update), applied as
/// `clip((x − mean) / sqrt(var + eps), ±clip)`.
#[derive(Debug, Clone, PartialEq)]
pub struct ObsNorm {
    /// Running mean.
    pub mean: Vec<f64>,
    /// Running (population) variance.
    pub var: Vec<f64>,
    /// Number of observations folded in (starts at a tiny prior, like Stable-Baselines3).
    pub count: f64,
    /// Clip bound of normalised values.
    pub clip: f32,
}

/// Added to the variance before the square root.
pub const OBS_NORM_EPS: f64 = 1e-8;
/// Clip bound of normalised observations.
pub const OBS_NORM_CLIP: f32 = 10.0;

impl ObsNorm {
    /// Identity statistics for `dim` values.
    pub fn new(dim: usize) -> ObsNorm {
        ObsNorm {
            mean: vec![0.0; dim],
            var: vec![1.0; dim],
            count: 1e-4,
            clip: OBS_NORM_CLIP,
        }
    }

    /// Folds a batch of rows (`rows × dim`) into the statistics.
    pub fn update(&mut self, batch: &[f32]) {
        let d = self.mean.len();
        let n = (batch.len() / d) as f64;
        if n == 0.0 {
            return;
        }
        for j in 0..d {
            let mut m = 0.0;
            for row in batch.chunks(d) {
                m += row[j] as f64;
            }
            m /= n;
            let mut v = 0.0;
            for row in batch.chunks(d) {
                let e = row[j] as f64 - m;
                v += e * e;
            }
            v /= n;
            let delta = m - self.mean[j];
            let total = self.count + n;
            let m2 = self.var[j] * self.count + v * n + delta * delta * self.count * n / total;
            self.mean[j] += delta * n / total;
            self.var[j] = m2 / total;
        }
        self.count += n;
    }

    /// Normalises rows of `src` into `dst`.
    pub fn apply(&self, src: &[f32], dst: &mut [f32]) {
        dst.copy_from_slice(src);
        self.apply_in_place(dst);
    }

    /// Normalises `rows` (`rows × dim`) in place.
    pub fn apply_in_place(&self, rows: &mut [f32]) {
        let d = self.mean.len();
        // The same quotient as per element, with each column's square root taken once.
        let denom: Vec<f64> = self.var.iter().map(|v| (v + OBS_NORM_EPS).sqrt()).collect();
        for row in rows.chunks_mut(d) {
            for j in 0..d {
                let z = (row[j] as f64 - self.mean[j]) / denom[j];
                row[j] = (z as f32).clamp(-self.clip, self.clip);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn running_stats_match_the_batch_stats() {
        let mut n = ObsNorm::new(2);
        let data: Vec<f32> = (0..100)
            .flat_map(|i| [i as f32, 2.0 * i as f32 + 1.0])
            .collect();
        n.update(&data[..60]);
        n.update(&data[60..]);
        assert!((n.mean[0] - 49.5).abs() < 1e-3);
        assert!((n.var[0] - 833.25).abs() < 0.1);
        assert!((n.mean[1] - 100.0).abs() < 1e-3);
        let mut out = vec![0.0; 2];
        n.apply(&[49.5, 100.0], &mut out);
        assert!(out[0].abs() < 1e-4 && out[1].abs() < 1e-4);
    }
}
