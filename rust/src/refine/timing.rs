//! Timing of the refinement's per-point work, for `bench/bench_nearest.py`.

use std::time::Instant;

use crate::body::N_PARTS;
use crate::likelihood::{LikelihoodConfig, Scene};
use crate::nearest::PosedBody;

use super::sums::{evaluate, PartStats, NO_HINT};

/// Nanoseconds per point of one refinement pass at `body` (the nearest points, D and the per-part
/// force sums), hinted by a pass at the same pose, the best of `repeats`.
pub fn time_evaluate(body: &PosedBody, scene: &Scene, lk: &LikelihoodConfig, repeats: usize) -> f64 {
    let mut hints = vec![NO_HINT; scene.len()];
    let mut stats = [PartStats::ZERO; N_PARTS];
    evaluate(body, scene, lk, &mut hints, &mut stats);
    let mut best = f64::INFINITY;
    for _ in 0..repeats.max(1) {
        let t = Instant::now();
        std::hint::black_box(evaluate(body, std::hint::black_box(scene), lk, &mut hints, &mut stats));
        best = best.min(t.elapsed().as_secs_f64() * 1e9 / scene.len().max(1) as f64);
    }
    best
}
