//! Bridges between the engine's files and the compute side's data: a cache read through the
//! engine becomes `CacheData`; cookie and environment images are read from PNG or EXR.

use relit_compute::light::CacheData;
use relit_engine::Cache;

use crate::exit::{CliError, CliResult};

pub fn cache_data(cache: &Cache) -> CliResult<CacheData> {
    // A cache the kernels cannot use is bad input (exit 3), like an unreadable one.
    relit_server::cache_data(cache).map_err(CliError::input)
}

pub use relit_server::images::load_image;
