//! Memory: what a cloth will need, what the machine can give, and what this process used at its peak.
//!
//! The estimate refuses a grid that cannot fit before anything is allocated; the peak is reported by
//! `drape bench`. Peak resident memory and CPU time come from `getrusage(2)` (exact, no clock ticks to
//! assume); the memory still available from Linux's `MemAvailable` (16 GiB is assumed elsewhere).

/// Memory a node costs, bytes, all buffers included: state, masses, adjacency, about six springs with their
/// scratch, two triangles, the largest integrator's buffers (implicit) and the recorder's. Measured peak RSS
/// on the 256 x 256 benchmark grid is below this.
pub const BYTES_PER_NODE: u64 = 2500;

/// Memory the machine can still give, bytes (`MemAvailable` on Linux; 16 GiB assumed elsewhere).
pub fn available_memory() -> u64 {
    let kib = || -> Option<u64> {
        let text = std::fs::read_to_string("/proc/meminfo").ok()?;
        let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
        line.split_whitespace().nth(1)?.parse().ok()
    };
    kib().map_or(16 << 30, |k| k * 1024)
}

/// What `getrusage(RUSAGE_SELF)` says of this process, all threads: peak resident memory (bytes) and CPU
/// time, user plus system (s); zeros where the call fails.
pub fn usage() -> (u64, f64) {
    // SAFETY: getrusage writes one plain struct, which is zeroed first.
    let mut r: libc::rusage = unsafe { std::mem::zeroed() };
    if unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut r) } != 0 {
        return (0, 0.0);
    }
    let secs = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    // Linux gives ru_maxrss in KiB.
    (r.ru_maxrss.max(0) as u64 * 1024, secs(r.ru_utime) + secs(r.ru_stime))
}

/// A byte count for people: MiB below a GiB, GiB below a TiB, then TiB.
pub fn human_bytes(n: u128) -> String {
    let gib = n as f64 / (1u64 << 30) as f64;
    if gib >= 1024.0 {
        format!("{:.1} TiB", gib / 1024.0)
    } else if gib >= 1.0 {
        format!("{gib:.1} GiB")
    } else {
        format!("{:.0} MiB", n as f64 / (1u64 << 20) as f64)
    }
}
