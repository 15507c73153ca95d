//! Weight initialisation drawn from our own seeded generator (candle's cannot be seeded).

use rand::Rng;
use rand_distr::{Distribution, StandardNormal};

/// An `rows × cols` matrix (row-major) with orthonormal rows or columns, scaled by `gain`, as
/// `torch.nn.init.orthogonal_` makes it: QR of a Gaussian matrix with the signs of R's diagonal.
pub fn orthogonal(rows: usize, cols: usize, gain: f32, rng: &mut impl Rng) -> Vec<f32> {
    // Work on the tall orientation (n ≥ m), orthonormalise its m columns, transpose back if needed.
    let (n, m) = if rows >= cols {
        (rows, cols)
    } else {
        (cols, rows)
    };
    let mut a: Vec<Vec<f64>> = (0..m)
        .map(|_| (0..n).map(|_| StandardNormal.sample(rng)).collect())
        .collect();
    // Modified Gram–Schmidt on the columns a[j] (each of length n); the sign convention of QR
    // with a positive diagonal of R is what Gram–Schmidt gives directly.
    for j in 0..m {
        for k in 0..j {
            let dot: f64 = (0..n).map(|i| a[j][i] * a[k][i]).sum();
            for i in 0..n {
                a[j][i] -= dot * a[k][i];
            }
        }
        let norm = a[j].iter().map(|v| v * v).sum::<f64>().sqrt().max(1e-12);
        for v in a[j].iter_mut() {
            *v /= norm;
        }
    }
    let mut out = vec![0.0f32; rows * cols];
    for r in 0..rows {
        for c in 0..cols {
            // Tall case: element (r, c) is column c's entry r; wide case: the transpose.
            let v = if rows >= cols { a[c][r] } else { a[r][c] };
            out[r * cols + c] = (v * gain as f64) as f32;
        }
    }
    out
}

/// Uniform values in ±bound (PyTorch's default `nn.Linear` init uses bound = 1/√fan_in).
pub fn uniform(len: usize, bound: f32, rng: &mut impl Rng) -> Vec<f32> {
    (0..len).map(|_| rng.random_range(-bound..=bound)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn orthogonal_rows_or_columns_are_orthonormal() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for &(r, c) in &[(64usize, 15usize), (3, 64), (8, 8)] {
            let w = orthogonal(r, c, 1.0, &mut rng);
            let (outer, inner) = if r >= c { (c, r) } else { (r, c) };
            for a in 0..outer {
                for b in 0..outer {
                    let dot: f32 = (0..inner)
                        .map(|i| {
                            let (x, y) = if r >= c {
                                (w[i * c + a], w[i * c + b])
                            } else {
                                (w[a * c + i], w[b * c + i])
                            };
                            x * y
                        })
                        .sum();
                    let want = if a == b { 1.0 } else { 0.0 };
                    assert!((dot - want).abs() < 1e-4, "{r}x{c}: <{a},{b}> = {dot}");
                }
            }
        }
    }
}
