//! The process heap.

/// Returns freed heap memory to the system. glibc keeps freed chunks in its arenas (one per
/// thread that allocated, up to 8 a core), and a closed session's megabytes of buffers (lavapipe
/// allocates device memory on the heap) stayed resident: 0.7 GB of 1.5 GB after four 100-light
/// sessions closed, measured here. Called when a session or a job has dropped what it held.
pub fn give_back() {
    #[cfg(target_env = "gnu")]
    // SAFETY: malloc_trim only releases free memory; it may be called from any thread.
    unsafe {
        libc::malloc_trim(0);
    }
}
