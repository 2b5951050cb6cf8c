//! Bridges between the engine's files and the compute side's data: a cache read through the
//! engine becomes `CacheData` (rigs' images and light shaders: `relit_server::images::Files`).

use relit_compute::light::CacheData;
use relit_engine::Cache;

use crate::exit::{CliError, CliResult};

pub fn cache_data(cache: &Cache) -> CliResult<CacheData> {
    // A cache the kernels cannot use is bad input (exit 3), like an unreadable one.
    relit_server::cache_data(cache).map_err(CliError::input)
}
