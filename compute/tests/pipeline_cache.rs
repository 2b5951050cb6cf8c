//! The pipeline cache on disk: written when a context ends, read by the next one on the same
//! device, and a damaged, truncated, foreign or other device's file ignored with its reason
//! while pipelines still compile and run. Each test has its own folder (never ~/.cache).
mod common;

use std::path::Path;

use relit_compute::frame::FramePipelines;
use relit_compute::pipeline_disk::{encode, DiskCache};
use relit_compute::{Context, DeviceSelector};

fn context_in(dir: &Path) -> Context {
    Context::with_pipeline_cache(DeviceSelector::from_env(), Some(dir.to_path_buf())).expect("a Vulkan device")
}

/// Compiles the frame's pipelines and runs each once: the cache has something to keep.
fn use_pipelines(ctx: &Context) {
    FramePipelines::new(ctx).unwrap().warm(ctx).unwrap();
}

fn temp(tag: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("relit-pipeline-cache-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

#[test]
fn the_cache_is_saved_at_the_end_and_loaded_by_the_next_context() {
    let dir = temp("roundtrip");
    let ctx = context_in(&dir);
    let path = match ctx.pipeline_disk_cache() {
        DiskCache::Fresh { path } => path.clone(),
        other => panic!("a new folder has no cache yet: {other:?}"),
    };
    assert!(path.starts_with(&dir) && path.file_name().unwrap().to_str().unwrap().starts_with("pipelines-"), "{path:?}");
    use_pipelines(&ctx);
    drop(ctx);
    let saved = std::fs::read(&path).expect("the cache was written when the context ended");
    assert_eq!(&saved[..8], b"RELITPC1");
    let ctx = context_in(&dir);
    match ctx.pipeline_disk_cache() {
        DiskCache::Loaded { path: p, bytes } => {
            assert_eq!(p, &path);
            assert_eq!(*bytes, saved.len() - 24, "every byte of the driver's data was given back to it");
        }
        other => panic!("the saved cache was not loaded: {other:?}"),
    }
    use_pipelines(&ctx);
    // Saved on request too, and nowhere at all when off.
    assert_eq!(ctx.save_pipeline_cache().unwrap().as_deref(), Some(path.as_path()));
    let off = Context::with_pipeline_cache(DeviceSelector::from_env(), None).unwrap();
    assert_eq!(off.pipeline_disk_cache(), &DiskCache::Off);
    assert_eq!(off.save_pipeline_cache().unwrap(), None);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_damaged_or_foreign_cache_file_is_ignored_with_its_reason_and_replaced() {
    let dir = temp("damaged");
    let ctx = context_in(&dir);
    use_pipelines(&ctx);
    let path = ctx.save_pipeline_cache().unwrap().unwrap();
    drop(ctx);
    let good = std::fs::read(&path).unwrap();
    let data = good[24..].to_vec();
    let mut flipped = good.clone();
    let last = flipped.len() - 1;
    flipped[last] ^= 0x55;
    let mut other_device = data.clone();
    other_device[8] ^= 0xff; // the Vulkan header's vendor ID, with a valid checksum around it
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        ("a flipped byte", flipped, "checksum"),
        ("truncated", good[..good.len() / 2].to_vec(), "truncated"),
        ("garbage", b"this is not a pipeline cache at all".to_vec(), "no RELITPC1 header"),
        ("empty", Vec::new(), "no RELITPC1 header"),
        ("another device's", encode(&other_device), "another device"),
        ("too short for Vulkan's header", encode(&data[..16]), "shorter than Vulkan's"),
    ];
    for (what, bytes, says) in cases {
        std::fs::write(&path, &bytes).unwrap();
        let ctx = context_in(&dir);
        match ctx.pipeline_disk_cache() {
            DiskCache::Ignored { path: p, reason } => {
                assert_eq!(p, &path);
                assert!(reason.contains(says), "{what}: the reason {reason:?} should say {says:?}");
            }
            other => panic!("{what}: not ignored: {other:?}"),
        }
        // Pipelines still compile and run; the end of the context writes a good file again.
        use_pipelines(&ctx);
        drop(ctx);
        let ctx = context_in(&dir);
        assert!(matches!(ctx.pipeline_disk_cache(), DiskCache::Loaded { .. }), "{what}: replaced by a good file");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
