//! Where iceoryx2 keeps the files of this user's runs, defined once for every process of the
//! harness (monitor, plant-proc, controller-proc, the tests), which therefore all agree on it.
//!
//! * **The root directory** holds iceoryx2's node and service files and its event sockets:
//!   `/tmp/pendulum-hil-<uid>`, or the absolute directory named by [`ROOT_ENV`] (every process
//!   of a run inherits it from the monitor). It is this user's alone: created with mode 0700
//!   if missing, and refused, as ssh refuses a key file that others can read, when it belongs
//!   to another user, has a looser mode, is a symbolic link, or lies in a directory that
//!   another user could change (one writable by others without the sticky bit, or owned by
//!   someone other than this user or root). Another user can then neither rename nor replace a
//!   live run's files, nor make this user's runs use theirs.
//! * **The shared-memory segments** live in [`SHM_DIR`], which every user shares; their names
//!   start with [`IpcRoot::shm_prefix`] (`iox2_hil_<uid>_<hash of the root>_`), so that the
//!   segments of two users, or of two roots of one user, never share a name. Among them is
//!   iceoryx2's node counter segment (`..._node.<version>.global_mgmt`), which iceoryx2 makes
//!   0666: it is narrowed to 0600 once the node is created, refused when another user made it,
//!   and named, with how to clear it, when it is damaged.
//!
//! This module names no iceoryx2 type: `transport` builds iceoryx2's configuration from it.

use std::os::unix::fs::{DirBuilderExt as _, MetadataExt as _, PermissionsExt as _};
use std::path::{Component, Path, PathBuf};

/// The environment variable that names another root directory (an absolute path).
pub const ROOT_ENV: &str = "PENDULUM_HIL_IPC_ROOT";
/// Where POSIX shared memory lives on Linux (shared by every user).
pub const SHM_DIR: &str = "/dev/shm";
/// The end of the name of iceoryx2's node counter segment.
pub const GLOBAL_SEGMENT_SUFFIX: &str = ".global_mgmt";
/// Longest root directory accepted [bytes]: iceoryx2 puts its event sockets in it, and a Unix
/// socket's path has at most 107 bytes, of which a socket's name takes up to 75 (`/`, the
/// segment prefix with a 10-digit uid, a 39-digit id, `.event`).
pub const MAX_ROOT_LEN: usize = 32;

/// Why iceoryx2's files cannot be used. Each names the directory or the segment, what is wrong,
/// and what to do.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum RootError {
    /// [`ROOT_ENV`] is not a usable directory name.
    #[error("{ROOT_ENV}={value:?}: {reason}")]
    InvalidPath {
        /// Its value.
        value: String,
        /// What is wrong with it.
        reason: String,
    },
    /// The root directory could not be created or looked at.
    #[error("iceoryx2's directory {}: {reason}", dir.display())]
    Inaccessible {
        /// The root directory.
        dir: PathBuf,
        /// The OS error.
        reason: String,
    },
    /// The root directory belongs to another user, or others may use it.
    #[error("{}", not_private(dir, *owner, *mode, *uid))]
    NotPrivate {
        /// The root directory.
        dir: PathBuf,
        /// Its owner.
        owner: u32,
        /// Its permission bits.
        mode: u32,
        /// This process's user.
        uid: u32,
    },
    /// The root is not a directory (a symbolic link, a file).
    #[error(
        "iceoryx2's directory {} is {found}: it must be a directory of this user's alone, mode \
         0700; remove it, or name another with {ROOT_ENV}",
        dir.display()
    )]
    NotADirectory {
        /// The root directory.
        dir: PathBuf,
        /// What is there instead.
        found: String,
    },
    /// A directory above the root could be changed by another user.
    #[error(
        "iceoryx2's directory {} is inside {}, which belongs to uid {owner}, mode {mode:04o}: \
         another user could replace it under a live run; name a directory with {ROOT_ENV} whose \
         parents only this user or root can change",
        dir.display(),
        parent.display()
    )]
    UnsafeParent {
        /// The root directory.
        dir: PathBuf,
        /// The directory above it that others could change.
        parent: PathBuf,
        /// Its owner.
        owner: u32,
        /// Its permission bits.
        mode: u32,
    },
    /// iceoryx2's node counter segment of this root was made by another user.
    #[error(
        "iceoryx2's node counter segment {} belongs to {}, mode {mode:04o}, not to this user \
         (uid {uid}): another user made it, and could change it; have it removed (by its owner \
         or root: `rm {}`)",
        segment.display(),
        owner_name(*owner, *uid),
        segment.display()
    )]
    ForeignSegment {
        /// The segment.
        segment: PathBuf,
        /// Its owner.
        owner: u32,
        /// Its permission bits.
        mode: u32,
        /// This process's user.
        uid: u32,
    },
    /// iceoryx2 could not open its node counter segment: its header is not this iceoryx2
    /// version's.
    #[error(
        "iceoryx2's node counter segment {} is damaged: it does not hold the header this \
         iceoryx2 version writes (another program, or another iceoryx2 version, wrote into it), \
         so no node can be created ({reason}); once no run of this user is live (none has a \
         node in {}/nodes), clear it with `rm {}`: the next run makes it anew",
        segment.display(),
        root.display(),
        segment.display()
    )]
    DamagedSegment {
        /// The segment.
        segment: PathBuf,
        /// The root directory.
        root: PathBuf,
        /// iceoryx2's error.
        reason: String,
    },
    /// The node counter segment's mode could not be narrowed.
    #[error("narrowing iceoryx2's node counter segment {} to mode 0600: {reason}", segment.display())]
    Segment {
        /// The segment.
        segment: PathBuf,
        /// The OS error.
        reason: String,
    },
}

fn not_private(dir: &Path, owner: u32, mode: u32, uid: u32) -> String {
    let d = dir.display();
    let (whose, fix) = if owner == uid {
        (
            format!("belongs to this user (uid {uid}) but has mode {mode:04o}"),
            format!("`chmod 700 {d}`"),
        )
    } else {
        (
            format!("belongs to uid {owner}, mode {mode:04o}"),
            format!(
                "have it removed (by its owner or root), or name a directory of this user's with \
                 {ROOT_ENV}"
            ),
        )
    };
    format!(
        "iceoryx2's directory {d} {whose}: it must be this user's (uid {uid}) alone, mode 0700, \
         or another user could change the files of a live run; {fix}"
    )
}

fn owner_name(owner: u32, uid: u32) -> String {
    if owner == uid {
        format!("this user (uid {owner})")
    } else {
        format!("uid {owner}")
    }
}

/// This user's iceoryx2 files: the root directory and the name prefix of the segments.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct IpcRoot {
    dir: PathBuf,
    shm_prefix: String,
    uid: u32,
}

impl IpcRoot {
    /// The root of this process's runs: the directory [`ROOT_ENV`] names, or else
    /// `/tmp/pendulum-hil-<uid>`. Checks the name only; [`prepare`](Self::prepare) checks the
    /// directory.
    pub fn from_env() -> Result<Self, RootError> {
        match std::env::var_os(ROOT_ENV) {
            Some(v) if !v.is_empty() => Self::at(&PathBuf::from(v)),
            _ => Self::at(&Self::default_dir()),
        }
    }

    /// The default root of this user: `/tmp/pendulum-hil-<uid>`.
    pub fn default_dir() -> PathBuf {
        PathBuf::from(format!("/tmp/pendulum-hil-{}", runtime::effective_uid()))
    }

    /// The root at `dir`: an absolute path, at most [`MAX_ROOT_LEN`] bytes, without `.` or
    /// `..`, of ASCII letters, digits and `/-_.+@`.
    pub fn at(dir: &Path) -> Result<Self, RootError> {
        let invalid = |reason: &str| RootError::InvalidPath {
            value: dir.display().to_string(),
            reason: reason.to_owned(),
        };
        let text = dir
            .to_str()
            .ok_or_else(|| invalid("it is not UTF-8"))?
            .trim_end_matches('/');
        if !dir.is_absolute() || text.is_empty() {
            return Err(invalid("it must be an absolute directory other than /"));
        }
        if dir
            .components()
            .any(|c| matches!(c, Component::CurDir | Component::ParentDir))
        {
            return Err(invalid("it must not contain . or .."));
        }
        if let Some(c) = text.chars().find(|&c| {
            !(c.is_ascii_alphanumeric() || matches!(c, '/' | '-' | '_' | '.' | '+' | '@'))
        }) {
            return Err(invalid(&format!(
                "character {c:?} is not allowed (use ASCII letters, digits and /-_.+@)"
            )));
        }
        if text.len() > MAX_ROOT_LEN {
            return Err(invalid(&format!(
                "it is {} bytes long, at most {MAX_ROOT_LEN} are allowed (iceoryx2 puts Unix \
                 sockets in it)",
                text.len()
            )));
        }
        let uid = runtime::effective_uid();
        Ok(Self {
            dir: PathBuf::from(text),
            shm_prefix: format!("iox2_hil_{uid}_{:08x}_", fnv1a32(text.as_bytes())),
            uid,
        })
    }

    /// The root directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The start of the names of this root's segments in [`SHM_DIR`].
    pub fn shm_prefix(&self) -> &str {
        &self.shm_prefix
    }

    /// Creates the root directory (mode 0700, and its missing parents) if it is missing, then
    /// checks it ([`check`](Self::check)).
    pub fn prepare(&self) -> Result<(), RootError> {
        let inaccessible = |e: std::io::Error| RootError::Inaccessible {
            dir: self.dir.clone(),
            reason: e.to_string(),
        };
        match std::fs::symlink_metadata(&self.dir) {
            Ok(_) => {}
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                std::fs::DirBuilder::new()
                    .recursive(true)
                    .mode(0o700)
                    .create(&self.dir)
                    .map_err(inaccessible)?;
                // Whatever the umask took away.
                std::fs::set_permissions(&self.dir, std::fs::Permissions::from_mode(0o700))
                    .map_err(inaccessible)?;
            }
            Err(e) => return Err(inaccessible(e)),
        }
        self.check()
    }

    /// Fails unless the root is a directory of this user's, mode 0700, whose parents only
    /// this user or root can change (a directory writable by others must be sticky, as
    /// `/tmp` is). In a user namespace of its own (`unshare -r`, a rootless container) a
    /// parent whose owner is not mapped into it (shown as the kernel's overflow uid, 65534)
    /// counts as root's: no process in the namespace can act as that owner, and which user it
    /// is outside cannot be told from inside.
    pub fn check(&self) -> Result<(), RootError> {
        let unmapped = unmapped_owner();
        for parent in self.dir.ancestors().skip(1) {
            let meta = std::fs::metadata(parent).map_err(|e| RootError::Inaccessible {
                dir: self.dir.clone(),
                reason: format!("{}: {e}", parent.display()),
            })?;
            let mode = meta.mode() & 0o7777;
            let owner_ok =
                meta.uid() == self.uid || meta.uid() == 0 || Some(meta.uid()) == unmapped;
            let others_write = mode & 0o022 != 0 && mode & 0o1000 == 0;
            if !owner_ok || others_write {
                return Err(RootError::UnsafeParent {
                    dir: self.dir.clone(),
                    parent: parent.to_owned(),
                    owner: meta.uid(),
                    mode,
                });
            }
        }
        let meta = std::fs::symlink_metadata(&self.dir).map_err(|e| RootError::Inaccessible {
            dir: self.dir.clone(),
            reason: e.to_string(),
        })?;
        if meta.file_type().is_symlink() {
            let to = std::fs::read_link(&self.dir)
                .map_or_else(|_| "?".to_owned(), |t| t.display().to_string());
            return Err(RootError::NotADirectory {
                dir: self.dir.clone(),
                found: format!("a symbolic link (to {to}, owned by uid {})", meta.uid()),
            });
        }
        if !meta.is_dir() {
            return Err(RootError::NotADirectory {
                dir: self.dir.clone(),
                found: "not a directory".to_owned(),
            });
        }
        let mode = meta.mode() & 0o7777;
        if meta.uid() != self.uid || mode & 0o777 != 0o700 {
            return Err(RootError::NotPrivate {
                dir: self.dir.clone(),
                owner: meta.uid(),
                mode,
                uid: self.uid,
            });
        }
        Ok(())
    }

    /// iceoryx2's node counter segments of this root in [`SHM_DIR`] (one per iceoryx2 version
    /// that ran on it).
    pub fn global_segments(&self) -> Vec<PathBuf> {
        let mut out: Vec<PathBuf> = std::fs::read_dir(SHM_DIR)
            .into_iter()
            .flatten()
            .flatten()
            .filter(|e| {
                let name = e.file_name();
                let name = name.to_string_lossy();
                name.starts_with(&self.shm_prefix) && name.ends_with(GLOBAL_SEGMENT_SUFFIX)
            })
            .map(|e| e.path())
            .collect();
        out.sort();
        out
    }

    /// Fails if a node counter segment of this root belongs to another user (who made it
    /// before this user's first run, and can write it).
    pub fn check_segments(&self) -> Result<(), RootError> {
        for segment in self.global_segments() {
            let Ok(meta) = std::fs::symlink_metadata(&segment) else {
                continue; // removed meanwhile
            };
            if meta.uid() != self.uid {
                return Err(RootError::ForeignSegment {
                    segment,
                    owner: meta.uid(),
                    mode: meta.mode() & 0o7777,
                    uid: self.uid,
                });
            }
        }
        Ok(())
    }

    /// Narrows this user's node counter segments to mode 0600 (iceoryx2 makes them 0666, so
    /// that any user could change the counter, or its header, which stops every node's
    /// creation until the segment is removed).
    pub fn narrow_segments(&self) -> Result<(), RootError> {
        for segment in self.global_segments() {
            let Ok(meta) = std::fs::symlink_metadata(&segment) else {
                continue;
            };
            if meta.uid() == self.uid && meta.mode() & 0o077 != 0 {
                std::fs::set_permissions(&segment, std::fs::Permissions::from_mode(0o600))
                    .map_err(|e| RootError::Segment {
                        segment: segment.clone(),
                        reason: e.to_string(),
                    })?;
            }
        }
        Ok(())
    }

    /// The error for a node that could not be created although the directory is fine: a
    /// damaged node counter segment, when there is one (iceoryx2 says only
    /// `UnableToGenerateUniqueNodeId`).
    pub fn damaged_segment(&self, reason: &str) -> Option<RootError> {
        self.global_segments()
            .into_iter()
            .next()
            .map(|segment| RootError::DamagedSegment {
                segment,
                root: self.dir.clone(),
                reason: reason.to_owned(),
            })
    }
}

/// The uid the kernel shows for an owner that is not mapped into this process's user
/// namespace (`/proc/sys/kernel/overflowuid`), when the process is in one other than the
/// machine's own; `None` in the machine's own (whose map is the identity of every uid).
fn unmapped_owner() -> Option<u32> {
    let map = std::fs::read_to_string("/proc/self/uid_map").ok()?;
    if map.split_whitespace().eq(["0", "0", "4294967295"]) {
        return None;
    }
    std::fs::read_to_string("/proc/sys/kernel/overflowuid")
        .ok()?
        .trim()
        .parse()
        .ok()
}

/// FNV-1a, 32 bits: a short name for a root that every build computes alike.
fn fnv1a32(bytes: &[u8]) -> u32 {
    bytes.iter().fold(0x811c_9dc5, |h: u32, &b| {
        (h ^ u32::from(b)).wrapping_mul(0x0100_0193)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A fresh directory under /tmp (short: the root's length is bounded), removed on drop.
    struct Tmp(PathBuf);
    impl Tmp {
        fn new(name: &str) -> Self {
            static N: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
            let n = N.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            let d = PathBuf::from(format!("/tmp/hil-{name}-{}-{n}", std::process::id()));
            std::fs::create_dir_all(&d).unwrap();
            Self(d)
        }
    }
    impl Drop for Tmp {
        fn drop(&mut self) {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }

    fn mode(p: &Path) -> u32 {
        std::fs::symlink_metadata(p).unwrap().mode() & 0o7777
    }

    #[test]
    fn a_missing_root_is_created_for_this_user_alone() {
        let t = Tmp::new("mk");
        let dir = t.0.join("a/b");
        let root = IpcRoot::at(&dir).unwrap();
        root.prepare().unwrap();
        assert_eq!(mode(&dir), 0o700);
        assert_eq!(mode(&t.0.join("a")), 0o700);
        // Prepared again: fine as it is.
        root.prepare().unwrap();
    }

    #[test]
    fn a_root_others_may_use_is_refused_naming_its_owner_and_mode() {
        let t = Tmp::new("loose");
        let dir = t.0.join("iox");
        std::fs::create_dir(&dir).unwrap();
        std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o777)).unwrap();
        let uid = runtime::effective_uid();
        let e = IpcRoot::at(&dir).unwrap().prepare().unwrap_err();
        assert_eq!(
            e,
            RootError::NotPrivate {
                dir: dir.clone(),
                owner: uid,
                mode: 0o777,
                uid
            }
        );
        let msg = e.to_string();
        assert!(
            msg.starts_with(&format!(
                "iceoryx2's directory {} belongs to this user (uid {uid}) but has mode 0777: it \
                 must be this user's (uid {uid}) alone, mode 0700",
                dir.display()
            )),
            "{msg}"
        );
        assert!(
            msg.ends_with(&format!("`chmod 700 {}`", dir.display())),
            "{msg}"
        );
        // Group access alone is too much as well; a mode without write for the owner too little.
        for m in [0o750, 0o500] {
            std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(m)).unwrap();
            assert!(matches!(
                IpcRoot::at(&dir).unwrap().check(),
                Err(RootError::NotPrivate { mode, .. }) if mode == m
            ));
        }
    }

    #[test]
    fn a_root_of_another_user_is_refused_when_this_user_can_make_one() {
        // Only root can give a directory away; elsewhere this is left to the end-to-end test.
        if runtime::effective_uid() != 0 {
            return;
        }
        let t = Tmp::new("theirs");
        let dir = t.0.join("iox");
        std::fs::create_dir(&dir).unwrap();
        std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o700)).unwrap();
        std::os::unix::fs::chown(&dir, Some(65534), Some(65534)).unwrap();
        let e = IpcRoot::at(&dir).unwrap().prepare().unwrap_err();
        let msg = e.to_string();
        assert!(
            msg.starts_with(&format!(
                "iceoryx2's directory {} belongs to uid 65534, mode 0700: it must be this \
                 user's (uid 0) alone",
                dir.display()
            )),
            "{msg}"
        );
        assert!(
            msg.contains("have it removed (by its owner or root)"),
            "{msg}"
        );
    }

    #[test]
    fn a_node_counter_segment_another_user_made_is_refused_and_this_users_is_narrowed() {
        let t = Tmp::new("seg");
        let root = IpcRoot::at(&t.0.join("iox")).unwrap();
        let segment = PathBuf::from(format!(
            "{SHM_DIR}/{}x_node.0_10_0{GLOBAL_SEGMENT_SUFFIX}",
            root.shm_prefix()
        ));
        std::fs::write(&segment, [0u8; 16]).unwrap();
        std::fs::set_permissions(&segment, std::fs::Permissions::from_mode(0o666)).unwrap();
        assert_eq!(root.global_segments(), std::slice::from_ref(&segment));
        root.check_segments().unwrap();
        root.narrow_segments().unwrap();
        assert_eq!(mode(&segment), 0o600);
        // Only root can give a file away.
        if runtime::effective_uid() == 0 {
            std::os::unix::fs::chown(&segment, Some(65534), Some(65534)).unwrap();
            let e = root.check_segments().unwrap_err();
            assert_eq!(
                e.to_string(),
                format!(
                    "iceoryx2's node counter segment {s} belongs to uid 65534, mode 0600, not to \
                     this user (uid 0): another user made it, and could change it; have it \
                     removed (by its owner or root: `rm {s}`)",
                    s = segment.display()
                )
            );
        }
        std::fs::remove_file(&segment).unwrap();
    }

    #[test]
    fn a_symbolic_link_or_a_parent_others_can_change_is_refused() {
        let t = Tmp::new("link");
        let real = t.0.join("real");
        std::fs::create_dir(&real).unwrap();
        std::fs::set_permissions(&real, std::fs::Permissions::from_mode(0o700)).unwrap();
        let link = t.0.join("link");
        std::os::unix::fs::symlink(&real, &link).unwrap();
        let e = IpcRoot::at(&link).unwrap().prepare().unwrap_err();
        assert!(matches!(e, RootError::NotADirectory { .. }), "{e}");
        assert!(e.to_string().contains("is a symbolic link (to "), "{e}");

        let open = t.0.join("open");
        std::fs::create_dir(&open).unwrap();
        std::fs::set_permissions(&open, std::fs::Permissions::from_mode(0o777)).unwrap();
        let e = IpcRoot::at(&open.join("iox"))
            .unwrap()
            .prepare()
            .unwrap_err();
        assert!(
            matches!(&e, RootError::UnsafeParent { parent, mode: 0o777, .. } if *parent == open),
            "{e}"
        );
        // Sticky, as /tmp is: only a file's owner may rename or remove it.
        std::fs::set_permissions(&open, std::fs::Permissions::from_mode(0o1777)).unwrap();
        IpcRoot::at(&open.join("iox")).unwrap().prepare().unwrap();
    }

    #[test]
    fn root_names_are_checked_and_each_root_has_its_own_segment_prefix() {
        let e = |p: &str| IpcRoot::at(Path::new(p)).unwrap_err().to_string();
        assert!(
            e("relative/dir").contains("absolute"),
            "{}",
            e("relative/dir")
        );
        assert!(e("/").contains("absolute"), "{}", e("/"));
        assert!(e("/tmp/../etc").contains(". or .."), "{}", e("/tmp/../etc"));
        assert!(e("/tmp/a b").contains("' '"), "{}", e("/tmp/a b"));
        assert!(e(&format!("/tmp/{}", "x".repeat(60))).contains("at most 32"));
        let a = IpcRoot::at(Path::new("/tmp/a/")).unwrap();
        assert_eq!(a.dir(), Path::new("/tmp/a"));
        assert_eq!(a, IpcRoot::at(Path::new("/tmp/a")).unwrap());
        let b = IpcRoot::at(Path::new("/tmp/b")).unwrap();
        assert_ne!(a.shm_prefix(), b.shm_prefix());
        let uid = runtime::effective_uid();
        assert!(a.shm_prefix().starts_with(&format!("iox2_hil_{uid}_")));
        // FNV-1a of "a": 0xe40c292c (the published test vector).
        assert_eq!(fnv1a32(b"a"), 0xe40c_292c);
    }
}
