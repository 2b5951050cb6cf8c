//! The Vulkan pipeline cache kept on disk between runs, so a program's second run does not
//! compile again what its first compiled (a GPU driver's compile of the uberlight's
//! specialisations takes seconds in all).
//!
//! One file per device and driver: `DIR/pipelines-VENDOR-DEVICE-DRIVER-UUID.bin`, where DIR is
//! `RELIT_PIPELINE_CACHE_DIR`, else `$XDG_CACHE_HOME/relit`, else `~/.cache/relit`
//! ([`location_from_env`]; `RELIT_PIPELINE_CACHE_DIR=off` keeps nothing). The file is this
//! module's header (a magic, the data's length and an FNV-1a checksum of it) and then what
//! `vkGetPipelineCacheData` gave, whose own header names the vendor, device and cache UUID. A
//! file that is short, damaged, of another format or of another device is ignored with a
//! warning naming it and why (a driver is not asked to make sense of it), and replaced at the
//! next save. Saves write a temporary file beside it and rename it over, so two processes
//! saving at once leave one whole file.
use std::path::{Path, PathBuf};

use ash::vk;

const MAGIC: &[u8; 8] = b"RELITPC1";
const HEADER: usize = 8 + 8 + 8;
/// A file larger than this is not read (a pipeline cache of every relit kernel is a few MB).
const MAX_BYTES: u64 = 256 << 20;

/// What became of the cache file when the context started.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum DiskCache {
    /// No file is read or written.
    Off,
    /// No file yet: one is written when pipelines are saved.
    Fresh { path: PathBuf },
    /// The file's pipeline data was given to the driver.
    Loaded { path: PathBuf, bytes: usize },
    /// The file was not used, for this reason; it is replaced at the next save.
    Ignored { path: PathBuf, reason: String },
}

impl DiskCache {
    pub fn path(&self) -> Option<&Path> {
        match self {
            DiskCache::Off => None,
            DiskCache::Fresh { path } | DiskCache::Loaded { path, .. } | DiskCache::Ignored { path, .. } => Some(path),
        }
    }
}

/// The folder the environment names for the cache file (None: off).
pub fn location_from_env() -> Option<PathBuf> {
    match std::env::var_os("RELIT_PIPELINE_CACHE_DIR") {
        Some(v) if v == "off" || v == "0" => None,
        Some(v) if !v.is_empty() => Some(PathBuf::from(v)),
        _ => match std::env::var_os("XDG_CACHE_HOME") {
            Some(x) if !x.is_empty() => Some(PathBuf::from(x).join("relit")),
            _ => std::env::var_os("HOME").filter(|h| !h.is_empty()).map(|h| PathBuf::from(h).join(".cache").join("relit")),
        },
    }
}

/// The cache file's name for this device and driver.
pub(crate) fn file_name(p: &vk::PhysicalDeviceProperties) -> String {
    let uuid: String = p.pipeline_cache_uuid.iter().map(|b| format!("{b:02x}")).collect();
    format!("pipelines-{:04x}-{:04x}-{:08x}-{uuid}.bin", p.vendor_id, p.device_id, p.driver_version)
}

/// FNV-1a, 64 bit: a checksum against damage (not against an adversary, who could write any
/// valid cache: the cache folder is the user's own).
fn fnv1a(data: &[u8]) -> u64 {
    data.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3))
}

/// Reads `path` for device `p`: the pipeline data, or why not. Ok(None): there is no file.
pub(crate) fn read(path: &Path, p: &vk::PhysicalDeviceProperties) -> Result<Option<Vec<u8>>, String> {
    let meta = match std::fs::metadata(path) {
        Ok(m) => m,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(format!("cannot read it: {e}")),
    };
    if !meta.is_file() {
        return Err("not a regular file".into());
    }
    if meta.len() > MAX_BYTES {
        return Err(format!("{} bytes, more than a pipeline cache holds ({MAX_BYTES} at most)", meta.len()));
    }
    let bytes = std::fs::read(path).map_err(|e| format!("cannot read it: {e}"))?;
    if bytes.len() < HEADER || &bytes[..8] != MAGIC {
        return Err("not a relit pipeline cache (no RELITPC1 header)".into());
    }
    let len = u64::from_le_bytes(bytes[8..16].try_into().unwrap());
    let sum = u64::from_le_bytes(bytes[16..24].try_into().unwrap());
    let data = &bytes[HEADER..];
    if len != data.len() as u64 {
        return Err(format!("says {len} bytes of data, holds {} (truncated or damaged)", data.len()));
    }
    if fnv1a(data) != sum {
        return Err("checksum mismatch (damaged)".into());
    }
    // VkPipelineCacheHeaderVersionOne: header size, version, vendor, device, cache UUID.
    if data.len() < 32 {
        return Err(format!("{} bytes of data, shorter than Vulkan's pipeline cache header (32)", data.len()));
    }
    let word = |i: usize| u32::from_le_bytes(data[i..i + 4].try_into().unwrap());
    let (size, version, vendor, device) = (word(0), word(4), word(8), word(12));
    if size < 32 || version != vk::PipelineCacheHeaderVersion::ONE.as_raw() as u32 {
        return Err(format!("a Vulkan pipeline cache header of size {size}, version {version} (expected 32+, 1)"));
    }
    if vendor != p.vendor_id || device != p.device_id || data[16..32] != p.pipeline_cache_uuid {
        return Err(format!(
            "made by another device or driver (vendor {vendor:#06x}, device {device:#06x}; this one is {:#06x}, {:#06x})",
            p.vendor_id, p.device_id
        ));
    }
    Ok(Some(data.to_vec()))
}

/// The file's bytes around `data`: this module's header, then the data.
pub fn encode(data: &[u8]) -> Vec<u8> {
    let mut bytes = Vec::with_capacity(HEADER + data.len());
    bytes.extend_from_slice(MAGIC);
    bytes.extend_from_slice(&(data.len() as u64).to_le_bytes());
    bytes.extend_from_slice(&fnv1a(data).to_le_bytes());
    bytes.extend_from_slice(data);
    bytes
}

/// Writes `data` (from vkGetPipelineCacheData) to `path`, through a temporary file renamed over it.
pub(crate) fn write(path: &Path, data: &[u8]) -> std::io::Result<()> {
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir)?;
    }
    static COUNTER: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let n = COUNTER.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let tmp = path.with_extension(format!("tmp.{}.{n}", std::process::id()));
    std::fs::write(&tmp, encode(data))?;
    std::fs::rename(&tmp, path).inspect_err(|_| {
        let _ = std::fs::remove_file(&tmp);
    })
}
