//! The allocator's settings for a whole process: the command line calls [`tune`] first,
//! and the benchmarks' child processes do too, so that they measure what users run.

/// Fixes glibc's mmap and trim thresholds at 32 and 64 MiB, so that the blocks of a
/// reader's batch come from the heaps and are reused, and the heaps do not grow with
/// fragments.
///
/// By default glibc raises its mmap threshold to the size of every large block freed (up
/// to 32 MB), so later large blocks (the window estimates that worker threads allocate
/// and the fusion frees) came from the heaps and stayed there, fragmented: a day at 10 Hz
/// grew the resident set by some 30 MB over the run with a flat heap. A fixed threshold
/// keeps the resident set near the heap. It must stay above the blocks a reader frees
/// and allocates again for every row group: at 128 KiB (glibc's initial value) and at
/// 1 MiB (here until 2026-12-24) a 2^17-row group's decompressed column chunks (1 MiB of
/// `f64` each, a few bytes more with their headers) were mapped afresh and faulted in page
/// by page: 460,000 minor faults and 1.0 s of system time in a scan of a day at 200 Hz
/// (3.5 s in all); 5,400 and 0.2 s at 32 MiB. The trim threshold, twice that, keeps
/// the top of the heap from going back to the system between two row groups. Measured:
/// a day at 10 Hz peaks at 84 MB (80 MB at 1 MiB), a day at 1 Hz at 56 MB (55 MB).
/// Other platforms' allocators are left as they are.
pub fn tune() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only sets allocator parameters; it is called before any other thread
    // exists.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 32 << 20);
        libc::mallopt(libc::M_TRIM_THRESHOLD, 64 << 20);
    }
}
