//! The `gyrofuse` command line: parses arguments and calls the library (see `src/cli/`).

mod cli;

fn main() -> std::process::ExitCode {
    fixed_mmap_threshold();
    cli::main()
}

/// Makes glibc's allocator give large blocks back to the system when they are freed, and
/// keep the blocks of a batch in its heaps.
///
/// By default glibc raises its mmap threshold to the size of every large block freed (up to
/// 32 MB), so later large blocks (the window estimates that worker threads allocate and the
/// fusion frees) come from the heaps and stay there, fragmented: a day at 10 Hz grew the
/// resident set by some 30 MB over the run with a flat heap. A fixed threshold keeps the
/// resident set near the heap. At glibc's initial 128 KiB every column of a reader's batch
/// (512 KiB) and every decompressed page was mapped afresh and faulted in, page by page:
/// half the system time of a run (13,000 maps in a 6 h board). At 1 MiB those come from
/// the heaps and are reused: a 6 h board's system time fell from 3.2 s to 1.4 s, for some
/// 8 MB more resident on a day at 10 Hz (62 to 70 MB). Other platforms' allocators are
/// left as they are.
fn fixed_mmap_threshold() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only sets allocator parameters; it is called before any other thread
    // exists.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 1 << 20);
        libc::mallopt(libc::M_TRIM_THRESHOLD, 1 << 20);
    }
}
