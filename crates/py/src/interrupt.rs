//! Long calls (eigen, reduce, simulate, the procedure) run off the GIL on a worker
//! thread while the calling thread waits in short slices and checks for signals: Ctrl-C
//! raises `KeyboardInterrupt` at once and sets the work's stop flag, which the
//! simulation checks after every step and the procedure before every run and reduction.
//! Work without a stop check (one eigen solve) finishes before the exception returns.

use pyo3::prelude::*;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{channel, RecvTimeoutError};
use std::sync::Arc;
use std::time::Duration;

/// Runs `work` off the GIL; its error becomes a `FlexmbError`, a signal's exception
/// (Ctrl-C: `KeyboardInterrupt`) is raised once `work` has returned.
pub fn run<T: Send>(
    py: Python<'_>,
    work: impl FnOnce(Arc<AtomicBool>) -> Result<T, String> + Send,
) -> PyResult<T> {
    let stop = Arc::new(AtomicBool::new(false));
    let (tx, rx) = channel();
    std::thread::scope(|s| {
        let flag = stop.clone();
        s.spawn(move || {
            let _ = tx.send(work(flag));
        });
        let mut signal: Option<PyErr> = None;
        let mut rx = rx;
        loop {
            // The receiver goes into the GIL-free slice and comes back (it is Send, not
            // Sync).
            let (got, back) = py.detach(move || (rx.recv_timeout(Duration::from_millis(50)), rx));
            rx = back;
            match got {
                Ok(r) => {
                    return match signal {
                        Some(e) => Err(e),
                        None => r.map_err(crate::error),
                    }
                }
                Err(RecvTimeoutError::Timeout) => {
                    if signal.is_none() {
                        if let Err(e) = py.check_signals() {
                            stop.store(true, Ordering::Relaxed);
                            signal = Some(e);
                        }
                    }
                }
                Err(RecvTimeoutError::Disconnected) => return Err(crate::error(
                    "flexmb: the computation ended without a result (a panic: please report it)",
                )),
            }
        }
    })
}
