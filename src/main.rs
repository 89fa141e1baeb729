//! The `collide` binary: argument parsing and dispatch only; the libraries do the work.

fn main() -> std::process::ExitCode {
    keep_freed_memory();
    collide::cli::main()
}

/// Tells glibc's allocator to keep the memory a run frees for its next allocations, instead of
/// handing large blocks back to the system and asking for them again.
///
/// Every step of a run allocates and frees arrays of a few MB per field (the rates, the
/// partner records, the tree), and by default glibc serves blocks above a threshold it moves
/// at run time with `mmap`, and trims the heap's top when it frees, so that, depending only on
/// the arrays' sizes, each step may map fresh pages and fault on every one of them: on the
/// matched benchmark a 24-byte change to one record moved the run from 52k to 492k page
/// faults and made it 10 % slower (ARCHITECTURE.md, "Memory"). With fixed thresholds (blocks
/// up to glibc's largest threshold, 32 MiB, from the heap; no trimming below 1 GiB) freed
/// blocks are reused: 11k faults, the fastest of the three, and the peak resident memory the
/// same or lower. The memory stays with the process for its next run.
fn keep_freed_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only sets the allocator's parameters; it is called before any thread
    // exists.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 32 << 20);
        libc::mallopt(libc::M_TRIM_THRESHOLD, 1 << 30);
    }
}
