//! The `gyrofuse` command line: parses arguments and calls the library (see `src/cli/`).

mod cli;

fn main() -> std::process::ExitCode {
    fixed_mmap_threshold();
    cli::main()
}

/// Makes glibc's allocator give large blocks back to the system when they are freed.
///
/// By default glibc raises its mmap threshold to the size of every large block freed (up to
/// 32 MB), so later large blocks (the readers' batches, the window estimates that worker
/// threads allocate and the fusion frees) come from the heaps and stay there, fragmented: a
/// day at 10 Hz grew the resident set by some 30 MB over the run with a flat heap. A fixed
/// threshold (glibc's initial 128 KiB) and trim threshold keep the resident set near the
/// heap. Other platforms' allocators are left as they are.
fn fixed_mmap_threshold() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only sets allocator parameters; it is called before any other thread
    // exists.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 128 * 1024);
        libc::mallopt(libc::M_TRIM_THRESHOLD, 128 * 1024);
    }
}
