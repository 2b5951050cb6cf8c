//! ListCaches: what a cache browser shows of one folder under the root: its folders and its
//! EXR files, each file probed (size, fragments) or given the reason it is not a cache.
use relit_proto::pb::{self, envelope::Body};

use super::{blocking, Reply};
use crate::sandbox;
use crate::service::error::{Result, ServiceError};
use crate::service::handler::Handler;

/// Entries a listing holds at most (a folder of a whole show's frames is cut, and says so).
pub const MAX_ENTRIES: usize = 1000;

pub async fn list_caches(h: &mut Handler, m: pb::ListCaches) -> Result<Reply> {
    let root = h.config.root.clone();
    let list = blocking("listing caches", move || {
        let dir = m.dir.trim_end_matches('/').to_string();
        let at_root = dir.is_empty() || dir == ".";
        let path = if at_root { root.clone() } else { sandbox::resolve(&root, &dir).map_err(ServiceError::path)? };
        if !path.is_dir() {
            return Err(ServiceError::path(format!("{dir}: not a folder")));
        }
        let read = std::fs::read_dir(&path).map_err(|e| ServiceError::path(format!("{dir}: {e}")))?;
        let mut entries = Vec::new();
        let mut truncated = false;
        for entry in read.flatten() {
            // Names that are not UTF-8 cannot be sent or opened through the protocol.
            let Ok(name) = entry.file_name().into_string() else { continue };
            if name.starts_with('.') {
                continue;
            }
            let rel = if at_root { name.clone() } else { format!("{dir}/{name}") };
            // Followed and checked like any path a client names: a link out of the root is not listed.
            let Ok(full) = sandbox::resolve(&root, &rel) else { continue };
            let folder = full.is_dir();
            let exr = name.rsplit_once('.').is_some_and(|(_, ext)| ext.eq_ignore_ascii_case("exr"));
            if !folder && !exr {
                continue;
            }
            if entries.len() == MAX_ENTRIES {
                truncated = true;
                break;
            }
            let mut e = pb::CacheEntry { path: rel, folder, ..Default::default() };
            if !folder {
                e.bytes = full.metadata().map(|md| md.len()).unwrap_or(0);
                match relit_engine::Cache::probe(&full) {
                    Ok(p) if p.version == 0 => {
                        e.error = "not a relit cache (no relit.cache attribute): a rendered frame, or another renderer's cache, \
                                   which opens with a channel mapping (OpenSession.mapping)"
                            .into()
                    }
                    Ok(p) => {
                        e.width = p.width;
                        e.height = p.height;
                        e.fragments = p.fragments;
                    }
                    Err(err) => e.error = err.to_string(),
                }
            }
            entries.push(e);
        }
        // Folders first, then files, each by name.
        entries.sort_by(|a, b| b.folder.cmp(&a.folder).then_with(|| a.path.cmp(&b.path)));
        Ok(pb::CacheList { dir, entries, truncated })
    })
    .await?;
    Ok(Reply::Body(Body::CacheList(list)))
}
