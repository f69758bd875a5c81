//! Long calls (eigen, reduce, simulate, the procedure) run off the GIL on a worker
//! thread while the calling thread waits in 50 ms slices and checks for signals: Ctrl-C
//! sets the work's stop flag, which the simulation checks after every step and the
//! procedure before every run and reduction, and `KeyboardInterrupt` is raised as soon
//! as the work has stopped. Work without a stop check (one eigen solve, one reduction)
//! runs to its end first (seconds). A panic in the work is a `FlexmbError`.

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
            // A panic is caught here, so the scope never re-raises it: it becomes the
            // call's FlexmbError with the panic's message.
            let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| work(flag)))
                .unwrap_or_else(|p| {
                    let what = p
                        .downcast_ref::<&str>()
                        .map(|s| s.to_string())
                        .or_else(|| p.downcast_ref::<String>().cloned())
                        .unwrap_or_default();
                    Err(format!(
                        "flexmb: internal error (a panic, please report it): {what}"
                    ))
                });
            let _ = tx.send(r);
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
