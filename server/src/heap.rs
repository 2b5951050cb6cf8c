//! The process heap.

/// Sets the allocator up for a long-running server whose big blocks come and go with sessions.
/// glibc raises its mmap threshold to the size of each large block freed (up to 32 MiB), after
/// which light buffers (lavapipe allocates device memory on the heap) come from the arenas and
/// stay resident behind whatever small block was allocated after them. A fixed threshold keeps
/// every block of 256 KiB and more in its own mapping, given back the moment it is freed; the
/// cost is a page fault per 4 KiB the first time a new buffer is touched, microseconds against
/// a rig load or a frame. Called once, when the server starts.
pub fn for_a_server() {
    #[cfg(target_env = "gnu")]
    // SAFETY: mallopt only changes allocator parameters (under the allocator's own lock).
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 256 << 10);
    }
}

/// Returns freed heap memory to the system. glibc keeps freed chunks in its arenas (one per
/// thread that allocated, up to 8 a core), and a closed session's megabytes of buffers stayed
/// resident: 0.7 GB of 1.5 GB after four 100-light sessions closed, measured here. Called when
/// a session or a job has dropped what it held, and when one of the server's threads exits
/// (what its arena held for it is free by then).
pub fn give_back() {
    #[cfg(target_env = "gnu")]
    // SAFETY: malloc_trim only releases free memory; it may be called from any thread.
    unsafe {
        libc::malloc_trim(0);
    }
}
