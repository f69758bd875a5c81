//! The machine's measured rates, the denominators of the kernels' floors in
//! `cargo xtask bench kernels`: a one-core dense matrix multiply (flop/s) and the
//! one-core memory read rate (bytes/s). They live here, in an optimised crate, because
//! faer's generic kernels are compiled in the crate that calls them.

use faer::{Accum, Mat, Par};
use std::time::Instant;

/// Best of `reps` timings of `f`, seconds.
fn best_of(reps: usize, mut f: impl FnMut()) -> f64 {
    (0..reps)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min)
}

/// One-core dense matrix-multiply rate, flop/s: faer `matmul`, n = 1024, best of 5.
pub fn dgemm_rate() -> f64 {
    let n = 1024;
    let a = Mat::<f64>::from_fn(n, n, |i, j| ((i * 7 + j * 3) % 11) as f64 * 0.1);
    let b = Mat::<f64>::from_fn(n, n, |i, j| ((i * 5 + j) % 13) as f64 * 0.1);
    let mut c = Mat::<f64>::zeros(n, n);
    let t = best_of(5, || {
        faer::linalg::matmul::matmul(
            c.as_mut(),
            Accum::Replace,
            a.as_ref(),
            b.as_ref(),
            1.0,
            Par::Seq,
        );
    });
    std::hint::black_box(&c);
    2.0 * (n as f64).powi(3) / t
}

/// One-core memory read rate, bytes/s: the sum of a 256 MB array (32 Mi doubles, far
/// beyond any cache) with eight independent accumulators, best of 5. A sparse triangular
/// solve streams its factor the same way.
pub fn read_rate() -> f64 {
    let n = 1usize << 25;
    let a: Vec<f64> = (0..n).map(|i| (i % 7) as f64).collect();
    let t = best_of(5, || {
        let mut acc = [0.0f64; 8];
        for c in a.chunks_exact(8) {
            for k in 0..8 {
                acc[k] += c[k];
            }
        }
        std::hint::black_box(acc);
    });
    8.0 * n as f64 / t
}
