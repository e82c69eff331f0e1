//! CPU time of the calling thread, shared by the timing examples.

/// User CPU seconds of this thread (`/proc/thread-self/stat`, 10 ms ticks); 0 if unreadable.
pub fn thread_cpu_seconds() -> f64 {
    let s = std::fs::read_to_string("/proc/thread-self/stat").unwrap_or_default();
    let f: Vec<&str> = s
        .rsplit(')')
        .next()
        .unwrap_or("")
        .split_whitespace()
        .collect();
    let ticks: f64 = f.get(11).and_then(|v| v.parse().ok()).unwrap_or(0.0);
    ticks / 100.0
}
