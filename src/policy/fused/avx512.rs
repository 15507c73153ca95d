//! An AVX-512 matrix product that gives exactly the bits of the `gemm` crate's general kernel.
//!
//! `gemm` 0.19 on stable Rust runs its AVX2 micro-kernel even where the CPU has AVX-512. In its
//! general path (what [`general_path`] names) every output element is one chain of fused
//! multiply-adds over the summed index in order, started from zero, and then added to the
//! destination (or stored, when the destination is not read) in one rounding. This kernel keeps
//! that chain per element and only changes how many elements are in flight: 16-float vectors,
//! 6 rows × 4 vectors of accumulators in registers. So a run trains on the same numbers with it
//! or without it (tested bit for bit against `gemm` in `tests/fused_ops.rs`), and products
//! outside the general path still go to `gemm`.

use super::kernels::Mat;
use std::cell::RefCell;

/// Rows of the output handled together.
const ROWS: usize = 6;
/// 16-float column vectors handled together.
const VECTORS: usize = 4;
/// Columns handled together.
const COLS: usize = 16 * VECTORS;
/// Below this many rows a product whose right operand needs repacking goes to `gemm` (packing
/// would cost more than the faster kernel saves).
const MIN_ROWS_TO_PACK: usize = 32;
/// Narrower products go to `gemm`: most of each vector would be idle (measured slower for the
/// 4-wide head and the 8-wide first layer's weight gradient).
const MIN_COLS: usize = 16;

/// Whether `gemm` computes an `m × n` product `k` deep (destination row-major) with its general
/// kernel in one block of depth: not its kernels for small products (m·n ≤ 256), single rows or
/// columns, or depth ≤ 2, and no split of the sum (it blocks depth by at least 512).
pub fn general_path(m: usize, n: usize, k: usize) -> bool {
    m > 1 && n > 1 && m * n > 256 && k > 2 && k <= 512
}

/// Whether this CPU runs the kernel (AVX-512F; FMA comes with it).
pub fn available() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx512f")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

thread_local! {
    /// Scratch space for a right operand repacked row-major.
    static PACKED: RefCell<Vec<f32>> = const { RefCell::new(Vec::new()) };
}

/// `dst[m × n]` (row-major) ← `lhs · rhs`, added to `dst` when `accumulate`, as `gemm`'s general
/// kernel computes it. Returns false (and does nothing) when the product is outside
/// [`general_path`], the CPU lacks AVX-512, or repacking would not pay.
pub fn try_product(
    m: usize,
    n: usize,
    k: usize,
    dst: &mut [f32],
    accumulate: bool,
    lhs: Mat,
    rhs: Mat,
) -> bool {
    if !general_path(m, n, k)
        || n < MIN_COLS
        || !available()
        || (rhs.cs != 1 && m < MIN_ROWS_TO_PACK)
    {
        return false;
    }
    #[cfg(target_arch = "x86_64")]
    {
        let mut run = |b: &[f32], ldb: usize| {
            // SAFETY: AVX-512F is present (checked above); `matmul` checked that every element
            // of `lhs`, `rhs` and `dst` it names is in bounds, and the packed copy is k × n.
            unsafe { product(m, n, k, dst, accumulate, lhs, b, ldb) }
        };
        if rhs.cs == 1 {
            run(rhs.data, rhs.rs);
        } else {
            PACKED.with(|p| {
                let mut packed = p.borrow_mut();
                packed.clear();
                packed.resize(k * n, 0.0);
                // Column j of the operand (contiguous when it is a transposed weight) becomes
                // column j of the packed rows.
                for j in 0..n {
                    let column = &rhs.data[j * rhs.cs..];
                    for (kk, to) in packed[j..].iter_mut().step_by(n).enumerate() {
                        *to = column[kk * rhs.rs];
                    }
                }
                run(&packed, n);
            });
        }
        true
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        let _ = (dst, accumulate, lhs, rhs);
        false
    }
}

/// The product over row tiles and column tiles; `b` is row-major with row stride `ldb`.
#[cfg(target_arch = "x86_64")]
#[allow(clippy::too_many_arguments)]
#[target_feature(enable = "avx512f")]
unsafe fn product(
    m: usize,
    n: usize,
    k: usize,
    dst: &mut [f32],
    accumulate: bool,
    lhs: Mat,
    b: &[f32],
    ldb: usize,
) {
    let mut j0 = 0;
    while j0 < n {
        let width = (n - j0).min(COLS);
        let vectors = width.div_ceil(16);
        let mut masks = [0u16; VECTORS];
        for (v, mask) in masks.iter_mut().enumerate().take(vectors) {
            let lanes = (width - 16 * v).min(16);
            *mask = if lanes == 16 {
                u16::MAX
            } else {
                (1u16 << lanes) - 1
            };
        }
        let mut i0 = 0;
        while i0 < m {
            let rows = (m - i0).min(ROWS);
            let tile = Tile {
                k,
                a: lhs.data.as_ptr().add(i0 * lhs.rs),
                ars: lhs.rs,
                acs: lhs.cs,
                b: b.as_ptr().add(j0),
                ldb,
                c: dst.as_mut_ptr().add(i0 * n + j0),
                ldc: n,
                masks,
                accumulate,
            };
            macro_rules! by_vectors {
                ($r:literal) => {
                    match vectors {
                        1 => tile_product::<$r, 1>(&tile),
                        2 => tile_product::<$r, 2>(&tile),
                        3 => tile_product::<$r, 3>(&tile),
                        _ => tile_product::<$r, 4>(&tile),
                    }
                };
            }
            match rows {
                1 => by_vectors!(1),
                2 => by_vectors!(2),
                3 => by_vectors!(3),
                4 => by_vectors!(4),
                5 => by_vectors!(5),
                _ => by_vectors!(6),
            }
            i0 += rows;
        }
        j0 += width;
    }
}

/// One tile's operands, with pointers already at the tile.
#[cfg(target_arch = "x86_64")]
struct Tile {
    k: usize,
    a: *const f32,
    ars: usize,
    acs: usize,
    b: *const f32,
    ldb: usize,
    c: *mut f32,
    ldc: usize,
    masks: [u16; VECTORS],
    accumulate: bool,
}

/// `R` rows × `V` vectors of output: each element's chain of multiply-adds from zero over the
/// whole depth in registers, then added to the destination (or stored) once.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn tile_product<const R: usize, const V: usize>(t: &Tile) {
    use std::arch::x86_64::*;
    let mut acc = [[_mm512_setzero_ps(); V]; R];
    for kk in 0..t.k {
        let mut w = [_mm512_setzero_ps(); V];
        for (v, w) in w.iter_mut().enumerate() {
            *w = _mm512_maskz_loadu_ps(t.masks[v], t.b.add(kk * t.ldb + 16 * v));
        }
        for (r, row) in acc.iter_mut().enumerate() {
            let x = _mm512_set1_ps(*t.a.add(r * t.ars + kk * t.acs));
            for (v, a) in row.iter_mut().enumerate() {
                *a = _mm512_fmadd_ps(x, w[v], *a);
            }
        }
    }
    for (r, row) in acc.iter().enumerate() {
        for (v, a) in row.iter().enumerate() {
            let at = t.c.add(r * t.ldc + 16 * v);
            let out = if t.accumulate {
                _mm512_add_ps(_mm512_maskz_loadu_ps(t.masks[v], at), *a)
            } else {
                *a
            };
            _mm512_mask_storeu_ps(at, t.masks[v], out);
        }
    }
}
