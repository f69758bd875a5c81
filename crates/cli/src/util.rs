//! Small shared helpers of the command line.

use std::path::Path;

pub type AnyResult<T> = Result<T, Box<dyn std::error::Error>>;

/// Peak resident memory of this process (VmHWM), MiB; 0 where /proc is unavailable.
pub fn peak_rss_mib() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines().find(|l| l.starts_with("VmHWM:")).and_then(|l| {
                l.split_whitespace()
                    .nth(1)
                    .and_then(|v| v.parse::<f64>().ok())
            })
        })
        .map_or(0.0, |kib| kib / 1024.0)
}

/// Writes text atomically (temp file + rename).
pub fn write_text(path: &Path, text: &str) -> AnyResult<()> {
    fem::io::write_atomic(path, text.as_bytes())?;
    Ok(())
}
