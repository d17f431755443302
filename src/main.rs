//! The `drape` binary: parse arguments, run, turn the result into an exit code.

fn main() {
    tune_allocator();
    let code = drape::cli::main(std::env::args_os());
    std::process::exit(code);
}

/// glibc's malloc, set for long recordings (benches/runs/2026-12-14-memory-long-runs-3.md): one arena
/// (`M_ARENA_MAX` 1) instead of one per thread that allocated, and blocks of 128 KiB and more always
/// mapped on their own (`M_MMAP_THRESHOLD`; glibc otherwise raises that threshold as large blocks are freed,
/// so the 2 MiB mesh buffers come from the heap and its pages stay resident around the footer's vectors that
/// grow between them). Measured: 3,000 frames against 300 went from 1.11 x to 1.09 x the peak RSS on the
/// small cloth and stayed 1.06-1.07 x at 128^2, with the worst pairs 1.16 x -> 1.11 x and 1.10 x -> 1.08 x,
/// and the peak at 128^2 5 MB lower. A setting in the environment (`MALLOC_ARENA_MAX`,
/// `MALLOC_MMAP_THRESHOLD_`) is left as the user gave it.
fn tune_allocator() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        let given = |name: &str| std::env::var_os(name).is_some();
        // SAFETY: mallopt only sets malloc's parameters, and runs here before any other thread exists.
        unsafe {
            if !given("MALLOC_ARENA_MAX") {
                libc::mallopt(libc::M_ARENA_MAX, 1);
            }
            if !given("MALLOC_MMAP_THRESHOLD_") {
                libc::mallopt(libc::M_MMAP_THRESHOLD, 128 << 10);
            }
        }
    }
}
