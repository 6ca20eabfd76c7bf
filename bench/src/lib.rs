//! Shared pieces of the benchmark binaries (`flow-bench`, `solid-bench`). Measurement
//! helpers only; the physics comes from the server libraries.

/// This process's peak resident set (`VmHWM` of `/proc/self/status`), MiB; NaN where it
/// cannot be read.
pub fn peak_rss_mb() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines().find(|l| l.starts_with("VmHWM:")).and_then(|l| {
                l.split_whitespace()
                    .nth(1)
                    .and_then(|v| v.parse::<f64>().ok())
            })
        })
        .map(|kb| kb / 1024.0)
        .unwrap_or(f64::NAN)
}
