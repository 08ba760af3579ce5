//! Thread pools for the parallel work of the crate: cached local rayon pools (never the
//! global one, so callers' own rayon use is unaffected), their reset after `fork()`, and
//! the message of a caught panic.

use crate::error::{BlhError, Result};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

/// The message of a panic payload caught by `catch_unwind`.
pub fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        format!("panic: {s}")
    } else if let Some(s) = payload.downcast_ref::<String>() {
        format!("panic: {s}")
    } else {
        "panic".into()
    }
}

/// Resolves `n_threads` (0: all cores).
pub fn resolve_threads(n_threads: usize) -> usize {
    if n_threads == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        n_threads
    }
}

static POOLS: Mutex<Vec<(usize, Arc<rayon::ThreadPool>)>> = Mutex::new(Vec::new());
static FORKED: AtomicBool = AtomicBool::new(false);

/// Runs `f` inside a cached local rayon pool of `n_threads` threads (never the global
/// pool, so callers' own rayon use is unaffected).
pub fn with_threads<R: Send>(n_threads: usize, f: impl FnOnce() -> R + Send) -> Result<R> {
    let n = resolve_threads(n_threads);
    if n > 4096 {
        return Err(BlhError::InvalidParameter {
            name: "n_threads",
            value: n as f64,
            allowed: "an integer in [0, 4096] (0: all cores)",
        });
    }
    let pool = {
        let mut pools = POOLS.lock().unwrap_or_else(|e| e.into_inner());
        if FORKED.swap(false, Ordering::SeqCst) {
            // the pools' threads do not exist in a forked child: forget them, never join
            for (_, p) in pools.drain(..) {
                std::mem::forget(p);
            }
        }
        match pools.iter().find(|(k, _)| *k == n) {
            Some((_, p)) => p.clone(),
            None => {
                let p = Arc::new(
                    rayon::ThreadPoolBuilder::new()
                        .num_threads(n)
                        .thread_name(|i| format!("blh-{i}"))
                        .build()
                        .map_err(|e| BlhError::Internal(format!("thread pool: {e}")))?,
                );
                pools.push((n, p.clone()));
                p
            }
        }
    };
    Ok(pool.install(f))
}

/// To be called in the child after `fork()`: the cached thread pools are abandoned and
/// rebuilt on next use (their threads were not copied into the child).
pub fn after_fork_in_child() {
    FORKED.store(true, Ordering::SeqCst);
}
