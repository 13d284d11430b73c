//! Small filesystem helpers shared by everything that writes results.
//!
//! Every temporary file and folder of an atomic write is registered while
//! it exists ([`Unfinished`]); the binary calls [`remove_unfinished_on_signal`]
//! so that SIGINT and SIGTERM remove them before the process exits, and a
//! later write of the same output removes those a killed process left
//! ([`remove_stale`]).

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::{Mutex, MutexGuard, PoisonError};

/// The temporary files and folders this process is building.
static UNFINISHED: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

/// The registry, locked; a panic elsewhere does not stop the clean-up.
fn unfinished() -> MutexGuard<'static, Vec<PathBuf>> {
    UNFINISHED.lock().unwrap_or_else(PoisonError::into_inner)
}

/// Removes `path` (a file or a whole folder), trying again while another
/// thread still writes into it; whether it is gone.
fn remove_all(path: &Path) -> bool {
    for _ in 0..20 {
        let removed = match path.symlink_metadata() {
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return true,
            Err(_) => return false,
            Ok(m) if m.is_dir() => std::fs::remove_dir_all(path),
            Ok(_) => std::fs::remove_file(path),
        };
        if removed.is_ok() {
            return true;
        }
    }
    false
}

/// A temporary file or folder being built: registered for removal on
/// SIGINT / SIGTERM, and removed when dropped unless [`Unfinished::commit`]
/// moved it into place.
#[derive(Debug)]
pub struct Unfinished {
    path: PathBuf,
    done: bool,
}

impl Unfinished {
    /// Registers `path` and creates it as an empty folder (a leftover of
    /// this process at the same path is removed first).
    pub fn create_dir(path: PathBuf) -> std::io::Result<Self> {
        let u = Self::register(path);
        remove_all(&u.path);
        std::fs::create_dir(&u.path)?;
        Ok(u)
    }

    /// Registers `path` for a file about to be created there.
    fn register(path: PathBuf) -> Self {
        unfinished().push(path.clone());
        Self { path, done: false }
    }

    /// The temporary path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Runs `finish` (the rename into place) with the signal clean-up held
    /// off, so an interrupt either removes the temporary whole before it or
    /// leaves the finished output; on success the temporary is no longer
    /// ours to remove, on error it is removed. `finish` must not write
    /// atomically itself (the registry is locked).
    pub fn commit<T>(
        mut self,
        finish: impl FnOnce(&Path) -> std::io::Result<T>,
    ) -> std::io::Result<T> {
        let mut list = unfinished();
        let result = finish(&self.path);
        if result.is_ok() {
            list.retain(|p| p != &self.path);
            self.done = true;
        }
        // Unlocked before `self` is dropped (which locks to remove it).
        drop(list);
        result
    }
}

impl Drop for Unfinished {
    fn drop(&mut self) {
        let mut list = unfinished();
        if !self.done {
            remove_all(&self.path);
        }
        list.retain(|p| p != &self.path);
    }
}

/// Installs the SIGINT / SIGTERM handler of the binary: a thread that, on
/// the first of them, removes every [`Unfinished`] file and folder, says so
/// on stderr and exits with 128 + the signal's number. A signal the parent
/// left ignored (a shell's background job and SIGINT) stays ignored. Call
/// it once, early.
#[cfg(unix)]
pub fn remove_unfinished_on_signal() -> std::io::Result<()> {
    use signal_hook::consts::{SIGINT, SIGTERM};
    let wanted = [SIGINT, SIGTERM].into_iter().filter(|s| !ignored(*s));
    let mut signals = signal_hook::iterator::Signals::new(wanted)?;
    std::thread::Builder::new()
        .name("tagan-signals".into())
        .spawn(move || {
            if let Some(signal) = signals.forever().next() {
                clean_up_and_exit(signal);
            }
        })?;
    Ok(())
}

/// Whether `signal` is ignored (as the parent process left it).
#[cfg(unix)]
fn ignored(signal: i32) -> bool {
    // SAFETY: a zeroed `sigaction` is a valid out-parameter, and a null new
    // action only reads the current one.
    unsafe {
        let mut current: libc::sigaction = std::mem::zeroed();
        libc::sigaction(signal, std::ptr::null(), &mut current) == 0
            && current.sa_sigaction == libc::SIG_IGN
    }
}

/// Removes what is unfinished and ends the process: the registry stays
/// locked, so no temporary is renamed into place or registered meanwhile.
#[cfg(unix)]
fn clean_up_and_exit(signal: i32) -> ! {
    let list = unfinished();
    let name = if signal == signal_hook::consts::SIGINT {
        "SIGINT"
    } else {
        "SIGTERM"
    };
    let removed: Vec<String> = list
        .iter()
        .filter(|p| p.symlink_metadata().is_ok() && remove_all(p))
        .map(|p| p.display().to_string())
        .collect();
    if removed.is_empty() {
        eprintln!("interrupted ({name})");
    } else {
        eprintln!(
            "interrupted ({name}): removed the unfinished {}",
            removed.join(", ")
        );
    }
    // SAFETY: `_exit` has no preconditions; it skips the exit handlers,
    // which another thread blocked on stdout could otherwise hang.
    unsafe { libc::_exit(128 + signal) }
}

/// Removes the `.NAME.KIND-PID` entries of `parent` (`KIND`: `tmp`,
/// `import`) left by a process that is no longer running (killed before it
/// could clean up); returns the paths removed. Another live process's are
/// left alone.
pub fn remove_stale(parent: &Path, name: &str, kind: &str) -> Vec<PathBuf> {
    let prefix = format!(".{name}.{kind}-");
    let Ok(entries) = std::fs::read_dir(parent) else {
        return Vec::new();
    };
    entries
        .filter_map(|e| e.ok())
        .filter(|e| {
            let file = e.file_name();
            let pid = file.to_str().and_then(|f| f.strip_prefix(&prefix));
            pid.and_then(|p| p.parse::<u32>().ok())
                .is_some_and(|pid| pid != std::process::id() && !process_alive(pid))
        })
        .map(|e| e.path())
        .filter(|p| remove_all(p))
        .collect()
}

/// Whether process `pid` exists (any owner); outside Unix, assumed so.
fn process_alive(pid: u32) -> bool {
    #[cfg(unix)]
    {
        let Ok(pid) = libc::pid_t::try_from(pid) else {
            return true;
        };
        // SAFETY: signal 0 only checks that the process exists.
        let found = unsafe { libc::kill(pid, 0) } == 0;
        found || std::io::Error::last_os_error().raw_os_error() != Some(libc::ESRCH)
    }
    #[cfg(not(unix))]
    {
        let _ = pid;
        true
    }
}

/// Writes `bytes` to `path` atomically: the data goes to a temporary file in
/// the same directory, is flushed to disk, and is then renamed over `path`.
/// A reader never sees a half-written file; on error the target is untouched.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".to_string());
    let tmp = Unfinished::register(dir.join(format!(".{name}.tmp-{}", std::process::id())));
    let mut f = std::fs::File::create(tmp.path())?;
    f.write_all(bytes)?;
    f.sync_all()?;
    drop(f);
    tmp.commit(|t| std::fs::rename(t, path))
}

/// Writes a whole folder atomically: `fill` writes the files into a fresh
/// temporary folder beside `out` (`.NAME.tmp-PID` in `out`'s parent), which
/// is then renamed to `out` (missing parent folders are created first).
/// `out` must not exist or be an empty folder;
/// with `replace`, an existing `out` is moved aside first and removed only
/// once the new folder is in place (restored if the rename fails). On any
/// error the temporary folder is removed and `out` is as it was; so it is
/// on SIGINT / SIGTERM (see [`remove_unfinished_on_signal`]), and a
/// `.NAME.tmp-PID` folder a killed process left is removed first.
pub fn write_dir_atomic(
    out: &Path,
    replace: bool,
    fill: impl FnOnce(&Path) -> std::io::Result<()>,
) -> std::io::Result<()> {
    use std::io::{Error, ErrorKind};
    let parent = match out.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let name = out
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .ok_or_else(|| Error::new(ErrorKind::InvalidInput, "the folder has no name"))?;
    let existing = out.symlink_metadata().ok();
    if let Some(m) = &existing {
        if !m.is_dir() {
            return Err(Error::new(
                ErrorKind::AlreadyExists,
                "exists and is not a folder",
            ));
        }
        let empty = std::fs::read_dir(out)?.next().is_none();
        if !empty && !replace {
            return Err(Error::new(
                ErrorKind::AlreadyExists,
                "exists and is not empty (replace it with --force)",
            ));
        }
    }
    std::fs::create_dir_all(&parent)?;
    remove_stale(&parent, &name, "tmp");
    let tmp = Unfinished::create_dir(parent.join(format!(".{name}.tmp-{}", std::process::id())))?;
    fill(tmp.path())?;
    tmp.commit(|t| swap_in(t, out, &parent, &name, existing.is_some()))
}

/// Renames the staged folder `tmp` to `out`, moving an existing `out`
/// aside first (and back if the rename fails).
fn swap_in(tmp: &Path, out: &Path, parent: &Path, name: &str, exists: bool) -> std::io::Result<()> {
    if !exists {
        return std::fs::rename(tmp, out);
    }
    let old = parent.join(format!(".{name}.old-{}", std::process::id()));
    std::fs::rename(out, &old)?;
    if let Err(e) = std::fs::rename(tmp, out) {
        let _ = std::fs::rename(&old, out);
        return Err(e);
    }
    let _ = std::fs::remove_dir_all(&old);
    Ok(())
}

/// The current time as an ISO-8601 UTC timestamp (`2026-12-13T08:33:14Z`),
/// without a date-time dependency.
pub fn utc_timestamp() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs() as i64)
        .unwrap_or(0);
    let days = secs.div_euclid(86_400);
    let rem = secs.rem_euclid(86_400);
    let (y, m, d) = civil_from_days(days);
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}Z",
        rem / 3600,
        (rem % 3600) / 60,
        rem % 60
    )
}

/// Howard Hinnant's days-to-civil algorithm (proleptic Gregorian calendar).
fn civil_from_days(z: i64) -> (i64, u32, u32) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let y = yoe + era * 400;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    (if m <= 2 { y + 1 } else { y }, m, d)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn civil_dates() {
        assert_eq!(civil_from_days(0), (1970, 1, 1));
        assert_eq!(civil_from_days(20_800), (2026, 12, 13));
        assert_eq!(civil_from_days(11_016), (2000, 2, 29));
    }

    #[test]
    fn atomic_write_replaces_whole_file() {
        let dir = std::env::temp_dir().join(format!("tagan-fsutil-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("a.yaml");
        write_atomic(&p, b"first").unwrap();
        write_atomic(&p, b"second").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"second");
        let leftovers: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .filter_map(|e| e.ok())
            .filter(|e| e.file_name().to_string_lossy().contains(".tmp-"))
            .collect();
        assert!(leftovers.is_empty());
        // A write into a missing directory fails and leaves nothing behind.
        assert!(write_atomic(&dir.join("missing/b.yaml"), b"x").is_err());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn atomic_folder_is_whole_or_absent() {
        let dir = std::env::temp_dir().join(format!("tagan-fsutil-dir-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let out = dir.join("out");
        write_dir_atomic(&out, false, |d| std::fs::write(d.join("a"), b"1")).unwrap();
        assert_eq!(std::fs::read(out.join("a")).unwrap(), b"1");
        // Not empty: refused without replace, nothing changed.
        assert!(write_dir_atomic(&out, false, |d| std::fs::write(d.join("b"), b"2")).is_err());
        assert!(!out.join("b").exists());
        // A failing fill leaves the old folder and no temporary one.
        let fail = write_dir_atomic(&out, true, |d| {
            std::fs::write(d.join("b"), b"2")?;
            Err(std::io::Error::other("boom"))
        });
        assert!(fail.is_err());
        assert!(out.join("a").exists() && !out.join("b").exists());
        write_dir_atomic(&out, true, |d| std::fs::write(d.join("b"), b"2")).unwrap();
        assert!(!out.join("a").exists() && out.join("b").exists());
        let names: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        assert_eq!(names, vec!["out".to_string()]);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
