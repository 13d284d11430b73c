//! Small filesystem helpers shared by everything that writes results.

use std::io::Write;
use std::path::{Path, PathBuf};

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
    let tmp = dir.join(format!(".{name}.tmp-{}", std::process::id()));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        drop(f);
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// Writes a whole folder atomically: `fill` writes the files into a fresh
/// temporary folder beside `out` (`.NAME.tmp-PID` in `out`'s parent), which
/// is then renamed to `out` (missing parent folders are created first).
/// `out` must not exist or be an empty folder;
/// with `replace`, an existing `out` is moved aside first and removed only
/// once the new folder is in place (restored if the rename fails). On any
/// error the temporary folder is removed and `out` is as it was.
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
    let tmp = parent.join(format!(".{name}.tmp-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&tmp);
    let staged = std::fs::create_dir(&tmp).and_then(|()| fill(&tmp));
    if let Err(e) = staged {
        let _ = std::fs::remove_dir_all(&tmp);
        return Err(e);
    }
    let result = swap_in(&tmp, out, &parent, &name, existing.is_some());
    if result.is_err() {
        let _ = std::fs::remove_dir_all(&tmp);
    }
    result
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
