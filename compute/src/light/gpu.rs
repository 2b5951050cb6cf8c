//! The GPU side of lights: cache and light buffers, the uberlight kernels.
