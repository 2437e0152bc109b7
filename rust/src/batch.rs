//! Many particles in parallel.
//!
//! Work is split over particles only (the machines here have two cores); each particle's result
//! is computed by the same sequential code whatever thread runs it and collected in particle
//! order, so every output is bit-identical for any thread count.

use std::collections::HashMap;
use std::sync::{Arc, Mutex, OnceLock};

use rayon::prelude::*;
use rayon::ThreadPool;

use crate::error::{CoreError, Result};

/// A cached pool of `threads` workers (0 means one per core).
pub fn pool(threads: usize) -> Result<Arc<ThreadPool>> {
    static POOLS: OnceLock<Mutex<HashMap<usize, Arc<ThreadPool>>>> = OnceLock::new();
    let n = if threads == 0 { std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1) } else { threads };
    if n > 256 {
        return Err(CoreError::Invalid { what: "threads", reason: format!("{n} is more than 256") });
    }
    let pools = POOLS.get_or_init(|| Mutex::new(HashMap::new()));
    let mut guard = pools.lock().unwrap_or_else(|e| e.into_inner());
    if let Some(p) = guard.get(&n) {
        return Ok(p.clone());
    }
    let p = rayon::ThreadPoolBuilder::new()
        .num_threads(n)
        .thread_name(|i| format!("hybridtrack-{i}"))
        .build()
        .map_err(|e| CoreError::Invalid { what: "threads", reason: e.to_string() })?;
    let p = Arc::new(p);
    guard.insert(n, p.clone());
    Ok(p)
}

/// `f(0), f(1), ..., f(n - 1)` on `threads` workers, in index order.
pub fn map_indexed<T, F>(n: usize, threads: usize, f: F) -> Result<Vec<T>>
where
    T: Send,
    F: Fn(usize) -> T + Sync + Send,
{
    if threads == 1 || n <= 1 {
        return Ok((0..n).map(f).collect());
    }
    let p = pool(threads)?;
    Ok(p.install(|| (0..n).into_par_iter().with_max_len(1).map(&f).collect()))
}
