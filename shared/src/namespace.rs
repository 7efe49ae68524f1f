//! A namespace's files: who holds it, who may write them, and removing what dead pipelines left.
//!
//! - **One holder per role.** Each of the five services, and the supervisor of `heliwind run`
//!   or `heliwind replay` (role `pipeline`), holds an exclusive `flock` on
//!   `<iceoryx2 root><prefix>heliwind.<role>.lock` for as long as it runs. A second one in the
//!   same namespace (a second `run`, a second sensor-bridge that would interleave its samples
//!   with the first) is refused with the pid of the holder. The kernel releases the lock when
//!   the holder dies, however it dies, so a restarted service takes it again at once.
//! - **Nobody else writes them.** iceoryx2 creates every file of a namespace owner-only, except
//!   the global management segment (`/dev/shm/<prefix>…global_mgmt`), which it makes
//!   world-writable: any local user could overwrite it and stop the namespace's services from
//!   ever starting. [`restrict_management_segment`] makes it owner-only (mode 0600) after the
//!   node exists; the deployment runs every service as one user.
//! - **Nothing left behind.** [`remove_namespace_files`] removes the resources of dead nodes and,
//!   once no live process is in the namespace, every file with its prefix (`/dev/shm`, the
//!   iceoryx2 root and its `services/` folder) and its lock files.

use std::fs::{File, OpenOptions};
use std::io::{Read as _, Seek as _, Write as _};
use std::os::fd::AsRawFd;
use std::os::unix::fs::{DirBuilderExt, MetadataExt, OpenOptionsExt, PermissionsExt};
use std::path::{Path, PathBuf};

use iceoryx2::config::Config;
use iceoryx2::node::{Node, NodeState, NodeView as _};
use iceoryx2::prelude::{CallbackProgression, ipc};

use crate::ipc::{IpcError, namespace_config, namespace_prefix, remove_stale_resources};

/// Where POSIX shared memory lives on Linux.
const SHM_DIR: &str = "/dev/shm";

/// A held role in a namespace; released when dropped (or when the process dies).
#[derive(Debug)]
pub struct Held {
    _file: File,
    path: PathBuf,
}

impl Held {
    /// The lock file.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

/// Why a role could not be held.
#[derive(Debug, thiserror::Error)]
pub enum HoldError {
    /// Another process holds it.
    #[error(
        "namespace `{namespace}` already has a {role}{holder} ({file}): one per namespace; stop it, or use another --namespace"
    )]
    Taken {
        /// The namespace.
        namespace: String,
        /// The role.
        role: String,
        /// " (pid N)" when the holder wrote its pid.
        holder: String,
        /// The lock file.
        file: String,
    },
    /// The lock file could not be made or opened.
    #[error("lock file {file}: {reason}")]
    Io {
        /// The lock file.
        file: String,
        /// Why.
        reason: String,
    },
    /// The namespace or the iceoryx2 configuration is unusable.
    #[error(transparent)]
    Ipc(#[from] IpcError),
}

fn root_of(config: &Config) -> PathBuf {
    PathBuf::from(config.global.root_path().to_string())
}

fn lock_path(config: &Config, prefix: &str, role: &str) -> PathBuf {
    root_of(config).join(format!("{prefix}heliwind.{role}.lock"))
}

/// Holds `role` in `namespace` until the returned guard is dropped or the process ends.
pub fn hold(namespace: &str, role: &str, iox2_config: Option<&Path>) -> Result<Held, HoldError> {
    let config = namespace_config(namespace, iox2_config)?;
    let prefix = namespace_prefix(namespace)?;
    let path = lock_path(&config, &prefix, role);
    let io = |e: std::io::Error| HoldError::Io {
        file: path.display().to_string(),
        reason: e.to_string(),
    };
    if let Some(root) = path.parent() {
        std::fs::DirBuilder::new()
            .recursive(true)
            .mode(0o750)
            .create(root)
            .map_err(io)?;
    }
    let mut file = OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .mode(0o600)
        .open(&path)
        .map_err(io)?;
    // SAFETY: flock(2) on a descriptor this function owns.
    let rc = unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) };
    if rc != 0 {
        let err = std::io::Error::last_os_error();
        if err.raw_os_error() != Some(libc::EWOULDBLOCK) {
            return Err(io(err));
        }
        let mut text = String::new();
        let _ = file.read_to_string(&mut text);
        let holder = text
            .trim()
            .parse::<u32>()
            .map(|pid| format!(" (pid {pid})"))
            .unwrap_or_default();
        return Err(HoldError::Taken {
            namespace: namespace.to_owned(),
            role: role.to_owned(),
            holder,
            file: path.display().to_string(),
        });
    }
    file.set_len(0).map_err(io)?;
    file.rewind().map_err(io)?;
    write!(file, "{}", std::process::id()).map_err(io)?;
    Ok(Held { _file: file, path })
}

/// Whether some process holds `role` in the namespace of `config` (`prefix`).
fn is_held(config: &Config, prefix: &str, role: &str) -> bool {
    let Ok(file) = File::open(lock_path(config, prefix, role)) else {
        return false;
    };
    // SAFETY: flock(2) on a descriptor this function owns; released when it is closed.
    unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_SH | libc::LOCK_NB) != 0 }
}

/// Whether `name` is a file of the namespace with `prefix`: the prefix, then an iceoryx2 name
/// (a run of at least 20 hex or decimal digits up to the next `_` or `.`), or one of
/// heliwind's lock files. A longer namespace that merely starts like this one
/// (`heliwind_2` for `heliwind`) does not match.
fn belongs(name: &str, prefix: &str) -> bool {
    let Some(rest) = name.strip_prefix(prefix) else {
        return false;
    };
    if rest.starts_with("heliwind.") && rest.ends_with(".lock") {
        return true;
    }
    let digits = rest.bytes().take_while(|b| b.is_ascii_hexdigit()).count();
    digits >= 20 && matches!(rest.as_bytes().get(digits), Some(b'_' | b'.') | None)
}

/// How old a segment still under construction must be before it counts as orphaned: a live
/// creator sizes and initialises its segment within microseconds.
pub const ORPHAN_AGE: std::time::Duration = std::time::Duration::from_secs(1);

/// Removes the namespace's shared-memory segments that a process killed while creating them
/// left behind: empty (never sized) and not yet readable by their owner (iceoryx2 makes a
/// segment readable once it is initialised), older than [`ORPHAN_AGE`]. iceoryx2 0.10 waits
/// without a timeout for such a segment to be sized when it opens it — in the dead-node cleanup
/// every node creation runs — so one of them would hang every later start of the namespace.
/// Returns how many were removed. A younger candidate is left alone: it may be a segment a live
/// process is creating right now (see [`remove_namespace_files`], which waits for it).
pub fn remove_orphaned_segments(namespace: &str) -> Result<usize, IpcError> {
    let prefix = namespace_prefix(namespace)?;
    Ok(remove_orphans_older_than(&prefix, ORPHAN_AGE).0)
}

/// Removes the half-created segments (see [`remove_orphaned_segments`]) at least `age` old, and
/// says how long the youngest other candidate still needs to reach it.
fn remove_orphans_older_than(
    prefix: &str,
    age: std::time::Duration,
) -> (usize, Option<std::time::Duration>) {
    use std::os::unix::fs::PermissionsExt as _;
    let Ok(entries) = std::fs::read_dir(SHM_DIR) else {
        return (0, None);
    };
    let now = std::time::SystemTime::now();
    let mut removed = 0;
    let mut young: Option<std::time::Duration> = None;
    for e in entries.flatten() {
        let name = e.file_name();
        let Some(name) = name.to_str() else { continue };
        let Ok(meta) = e.metadata() else { continue };
        let candidate = belongs(name, prefix)
            && meta.is_file()
            && meta.len() == 0
            && meta.permissions().mode() & 0o400 == 0;
        if !candidate {
            continue;
        }
        let since = meta
            .modified()
            .ok()
            .and_then(|t| now.duration_since(t).ok())
            .unwrap_or_default();
        if since < age {
            let left = age - since;
            young = Some(young.map_or(left, |y| y.max(left)));
            continue;
        }
        if std::fs::remove_file(e.path()).is_ok() {
            tracing::warn!(
                segment = name,
                "removed a segment a killed process left half-created"
            );
            removed += 1;
        }
    }
    (removed, young)
}

/// The global management segment of the namespace with `prefix`, in `/dev/shm`.
fn management_segments(config: &Config, prefix: &str) -> Vec<PathBuf> {
    let suffix = config.global.node.global_mgmt_suffix.to_string();
    let Ok(entries) = std::fs::read_dir(SHM_DIR) else {
        return Vec::new();
    };
    entries
        .flatten()
        .map(|e| e.path())
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| belongs(n, prefix) && n.ends_with(&suffix))
        })
        .collect()
}

/// Makes the namespace's global management segment owner-only (iceoryx2 creates it
/// world-writable); a segment of another owner is left as it is.
pub fn restrict_management_segment(
    namespace: &str,
    iox2_config: Option<&Path>,
) -> Result<(), IpcError> {
    let config = namespace_config(namespace, iox2_config)?;
    let prefix = namespace_prefix(namespace)?;
    // SAFETY: geteuid has no preconditions.
    let me = unsafe { libc::geteuid() };
    for path in management_segments(&config, &prefix) {
        let Ok(meta) = std::fs::metadata(&path) else {
            continue;
        };
        if meta.uid() == me && meta.mode() & 0o077 != 0 {
            std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o600)).map_err(
                |e| IpcError::Open {
                    what: "management segment",
                    name: path.display().to_string(),
                    reason: e.to_string(),
                },
            )?;
        }
    }
    Ok(())
}

/// What [`remove_namespace_files`] did.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Cleaned {
    /// Dead nodes whose resources were removed.
    pub dead_nodes: usize,
    /// Files removed.
    pub files: usize,
    /// Why the rest was kept: live processes are still in the namespace.
    pub in_use: Option<String>,
}

/// The live nodes of a namespace, by name.
fn live_nodes(config: &Config) -> Vec<String> {
    let mut live = Vec::new();
    let _ = Node::<ipc::Service>::list(config, |state| {
        if let NodeState::Alive(view) = state {
            live.push(
                view.details()
                    .as_ref()
                    .map(|d| d.name().to_string())
                    .unwrap_or_else(|| "?".into()),
            );
        }
        CallbackProgression::Continue
    });
    live
}

/// Removes what dead processes left in `namespace`; if no live process is in it any more (no
/// live iceoryx2 node, no held role), every file with its prefix too.
pub fn remove_namespace_files(
    namespace: &str,
    iox2_config: Option<&Path>,
) -> Result<Cleaned, IpcError> {
    let config = namespace_config(namespace, iox2_config)?;
    let prefix = namespace_prefix(namespace)?;
    // Before iceoryx2's cleanup, which would wait on them for good. A candidate younger than
    // ORPHAN_AGE (a service killed a moment ago, as when a run has just ended) is waited for
    // until it is that old — at most ORPHAN_AGE, and only when one exists — and then removed if
    // it still is one; a live creator sizes its segment long before.
    let (_, young) = remove_orphans_older_than(&prefix, ORPHAN_AGE);
    if let Some(wait) = young {
        std::thread::sleep(wait);
        remove_orphans_older_than(&prefix, ORPHAN_AGE);
    }
    let mut cleaned = Cleaned {
        dead_nodes: remove_stale_resources(&config),
        ..Cleaned::default()
    };
    let live = live_nodes(&config);
    let held: Vec<&str> = ["pipeline"]
        .into_iter()
        .chain(crate::topics::SERVICES)
        .filter(|role| is_held(&config, &prefix, role))
        .collect();
    if !live.is_empty() || !held.is_empty() {
        cleaned.in_use = Some(format!(
            "live: {}",
            live.iter()
                .map(String::as_str)
                .chain(held)
                .collect::<Vec<_>>()
                .join(", ")
        ));
        return Ok(cleaned);
    }
    let root = root_of(&config);
    for dir in [PathBuf::from(SHM_DIR), root.clone(), root.join("services")] {
        let Ok(entries) = std::fs::read_dir(&dir) else {
            continue;
        };
        for e in entries.flatten() {
            let name = e.file_name();
            let Some(name) = name.to_str() else { continue };
            if belongs(name, &prefix)
                && e.file_type().is_ok_and(|t| !t.is_dir())
                && std::fs::remove_file(e.path()).is_ok()
            {
                cleaned.files += 1;
            }
        }
    }
    Ok(cleaned)
}

/// The namespaces that have a management segment in `/dev/shm` (every namespace that was ever
/// used since boot and not cleaned), by name.
pub fn known_namespaces() -> Vec<String> {
    let config = Config::default();
    let suffix = config.global.node.global_mgmt_suffix.to_string();
    let Ok(entries) = std::fs::read_dir(SHM_DIR) else {
        return Vec::new();
    };
    let mut out: Vec<String> = entries
        .flatten()
        .filter_map(|e| e.file_name().to_str().map(str::to_owned))
        .filter(|n| n.ends_with(&suffix))
        .filter_map(|n| {
            // <namespace>_<40 hex>_node.<version><suffix>
            let (head, _) = n.split_once("_node.")?;
            let (namespace, hash) = head.rsplit_once('_')?;
            (hash.len() == 40 && hash.bytes().all(|b| b.is_ascii_hexdigit()))
                .then(|| namespace.to_owned())
        })
        .filter(|ns| namespace_prefix(ns).is_ok())
        .collect();
    out.sort();
    out.dedup();
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_longer_namespace_is_not_mistaken_for_a_shorter_one() {
        let mgmt = "heliwind_9204dd183d1c4d8e1ff592a30766ffa6765aa8b5_node.0_10_0.global_mgmt";
        assert!(belongs(mgmt, "heliwind_"));
        assert!(belongs(
            "heliwind_1029966679665394057303644177504.event",
            "heliwind_"
        ));
        assert!(belongs("heliwind_heliwind.logger.lock", "heliwind_"));
        assert!(!belongs(
            &mgmt.replace("heliwind_", "heliwind_2_"),
            "heliwind_"
        ));
        assert!(!belongs(
            "heliwind_b_0354a209029e7d094a819e2d4030ea331e6caaf0.service",
            "heliwind_"
        ));
        assert!(!belongs(
            "other_0354a209029e7d094a819e2d4030ea331e6caaf0.service",
            "heliwind_"
        ));
    }

    #[test]
    fn a_role_is_held_once_and_released_on_drop() {
        let ns = format!("tlock{}", std::process::id());
        let first = hold(&ns, "logger", None).unwrap();
        let mode = std::fs::metadata(first.path()).unwrap().mode() & 0o777;
        assert_eq!(mode, 0o600, "owner-only lock file");
        match hold(&ns, "logger", None) {
            Err(HoldError::Taken { holder, .. }) => {
                assert_eq!(holder, format!(" (pid {})", std::process::id()))
            }
            other => panic!("a second holder: {other:?}"),
        }
        let other = hold(&ns, "estimator", None).unwrap();
        let path = first.path().to_path_buf();
        drop(first);
        let again = hold(&ns, "logger", None).unwrap();
        for held in [again, other] {
            std::fs::remove_file(held.path()).unwrap();
        }
        assert!(!path.exists());
    }
}
