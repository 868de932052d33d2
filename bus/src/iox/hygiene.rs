//! Shared-memory hygiene: unique prefixes, removing what dead processes left, and removing a
//! finished run's last files.

use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{SystemTime, UNIX_EPOCH};

use iceoryx2::prelude::*;

use super::{config_for, validate_prefix};
use crate::BusError;

/// A prefix no other run uses: `<tag>_<pid>_<counter>_<nanoseconds>_`, in hex. The trailing `_`
/// keeps it from being the beginning of another run's prefix, which
/// [`remove_prefix_leftovers`] relies on.
pub fn unique_prefix(tag: &str) -> String {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let count = COUNTER.fetch_add(1, Ordering::Relaxed);
    let nanos = SystemTime::now().duration_since(UNIX_EPOCH).map_or(0, |d| d.as_nanos() as u64);
    format!("{tag}_{:x}_{count:x}_{nanos:x}_", std::process::id())
}

/// Removes the resources of every dead node (a process that died without cleaning up, e.g.
/// after `kill -9`) on `prefix` and returns how many nodes were cleaned. Safe while other
/// processes use the prefix: live nodes are not touched. [`super::IoxWorld::create`] calls it.
pub fn cleanup_stale(prefix: &str) -> Result<usize, BusError> {
    let config = config_for(prefix)?;
    let mut dead = Vec::new();
    Node::<ipc::Service>::list(&config, |node_state| {
        if let NodeState::Dead(view) = node_state {
            dead.push(view);
        }
        CallbackProgression::Continue
    })
    .map_err(|e| BusError::iceoryx(format!("listing the nodes of prefix {prefix}"), e))?;
    let mut cleaned = 0;
    for view in dead {
        match view.try_remove_stale_resources() {
            Ok(()) => cleaned += 1,
            Err(e) => {
                tracing::warn!(prefix, error = ?e, "could not remove a dead node's resources")
            }
        }
    }
    Ok(cleaned)
}

/// After a run: cleans dead nodes, and if no live node remains on `prefix`, deletes every file
/// of the prefix in `/dev/shm` and under [`super::ROOT_DIR`], including the one
/// `…global_mgmt` segment iceoryx2 itself never removes. Returns the number of files deleted;
/// deletes nothing while a node on the prefix is alive. The prefix must not be the beginning of
/// another live run's prefix (those from [`unique_prefix`] never are).
pub fn remove_prefix_leftovers(prefix: &str) -> Result<usize, BusError> {
    cleanup_stale(prefix)?;
    let config = config_for(prefix)?;
    let mut any_alive = false;
    Node::<ipc::Service>::list(&config, |_| {
        any_alive = true;
        CallbackProgression::Stop
    })
    .map_err(|e| BusError::iceoryx(format!("listing the nodes of prefix {prefix}"), e))?;
    if any_alive {
        return Ok(0);
    }
    validate_prefix(prefix)?;
    let root = config.global.root_path().to_string();
    let mut removed = remove_matching(Path::new("/dev/shm"), prefix, false);
    removed += remove_matching(Path::new(&root), prefix, true);
    Ok(removed)
}

/// Deletes the files in `dir` whose names start with `prefix`, descending into subdirectories
/// when `recursive`. Files that vanish meanwhile or cannot be deleted are skipped.
fn remove_matching(dir: &Path, prefix: &str, recursive: bool) -> usize {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return 0;
    };
    let mut removed = 0;
    for entry in entries.flatten() {
        let Ok(file_type) = entry.file_type() else {
            continue;
        };
        if file_type.is_dir() {
            if recursive {
                removed += remove_matching(&entry.path(), prefix, true);
            }
        } else if entry.file_name().to_string_lossy().starts_with(prefix) && std::fs::remove_file(entry.path()).is_ok()
        {
            removed += 1;
        }
    }
    removed
}
