//! The `drape` binary: parse arguments, run, turn the result into an exit code.

fn main() {
    tune_allocator();
    let code = drape::cli::main(std::env::args_os());
    std::process::exit(code);
}

/// glibc's malloc, set for long recordings (BENCHMARKS.md, "Memory on long runs, third pass"): one arena
/// (`M_ARENA_MAX` 1) instead of one per thread that allocated, and blocks of 128 KiB and more always
/// mapped on their own (`M_MMAP_THRESHOLD`; glibc otherwise raises that threshold as large blocks are freed,
/// so the 2 MiB mesh chunks come from the heap and their pages stay resident around the footer's vectors that
/// grow between them). Together they take 10 x the frames from 1.05-1.09 x to about 1.0-1.07 x the peak
/// RSS of 300 frames, and 5-7 MB off the peak at 128^2. A setting in the environment (`MALLOC_ARENA_MAX`,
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
