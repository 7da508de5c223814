//! Writing results without destroying anything: files written whole or not at all, output folders that appear
//! complete or not at all, and number formatting that reads back exactly.
//!
//! - [`write_file`]: a regular file (or a new path) is replaced atomically (a temporary file beside it,
//!   flushed, then renamed, with the old file's permissions); a symlink is followed and its target written the
//!   same way, the link left in place; a FIFO or a character device (`/dev/null`, a terminal) is written
//!   through, never replaced; a directory is an error.
//! - [`OutputDir`]: a results folder is built in a hidden sibling and renamed into place by
//!   [`OutputDir::commit`], so a failed or killed run leaves no half-written folder. An existing folder is
//!   replaced only if an earlier run of the same command wrote it (it carries the marker file
//!   [`OutputDir::MARKER`]) or it is empty; anything else is refused before any work starts.
//!
//! This module is a leaf: it imports nothing of tremorplan but its errors.

use std::fs::OpenOptions;
use std::io::Write;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

fn parent_of(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// Writes `bytes` to `path` without ever leaving a half-written regular file and without replacing anything
/// that is not a regular file (see the module docs). Creates missing parent directories of a new file.
///
/// ```
/// let dir = std::env::temp_dir().join("tremorplan-doc-write-file");
/// let path = dir.join("x.txt");
/// tremorplan::output::write_file(&path, b"hello").unwrap();
/// assert_eq!(std::fs::read(&path).unwrap(), b"hello");
/// tremorplan::output::write_file(std::path::Path::new("/dev/null"), b"gone").unwrap(); // written through
/// ```
pub fn write_file(path: &Path, bytes: &[u8]) -> Result<()> {
    match std::fs::symlink_metadata(path) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => replace_atomically(path, bytes, None),
        Err(e) => Err(Error::io(path, e)),
        Ok(meta) if meta.file_type().is_symlink() => match std::fs::metadata(path) {
            // Write the link's target, so the link survives.
            Ok(target) if target.is_file() => {
                let resolved = std::fs::canonicalize(path).map_err(|e| Error::io(path, e))?;
                replace_atomically(&resolved, bytes, Some(target.permissions()))
            }
            Ok(target) if target.is_dir() => Err(is_directory(path)),
            Ok(_) => write_through(path, bytes, false),
            // A dangling link: create its target through it.
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => write_through(path, bytes, true),
            Err(e) => Err(Error::io(path, e)),
        },
        Ok(meta) if meta.is_file() => replace_atomically(path, bytes, Some(meta.permissions())),
        Ok(meta) if meta.is_dir() => Err(is_directory(path)),
        // FIFO, character or block device, socket: never replace it with a regular file.
        Ok(_) => write_through(path, bytes, false),
    }
}

fn is_directory(path: &Path) -> Error {
    Error::Invalid {
        location: crate::error::Location::file(path.display().to_string()),
        message: "is a directory; give a file name".into(),
    }
}

fn write_through(path: &Path, bytes: &[u8], create: bool) -> Result<()> {
    let mut f = OpenOptions::new()
        .write(true)
        .create(create)
        .truncate(create)
        .open(path)
        .map_err(|e| Error::io(path, e))?;
    f.write_all(bytes)
        .and_then(|_| f.flush())
        .map_err(|e| Error::io(path, e))
}

fn replace_atomically(path: &Path, bytes: &[u8], permissions: Option<std::fs::Permissions>) -> Result<()> {
    let parent = parent_of(path);
    std::fs::create_dir_all(&parent).map_err(|e| Error::io(&parent, e))?;
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = parent.join(format!(".{name}.tmp-{}", std::process::id()));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        if let Some(p) = permissions {
            f.set_permissions(p)?;
        }
        std::fs::rename(&tmp, path)
    })();
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(Error::io(path, e));
    }
    Ok(())
}

/// A results folder under construction: files go into a hidden sibling (`.NAME.tmp-PID`), which
/// [`OutputDir::commit`] renames into place. Dropped without a commit, the sibling is removed.
#[derive(Debug)]
pub struct OutputDir {
    target: PathBuf,
    staging: PathBuf,
    command: String,
    written: Vec<String>,
    committed: bool,
}

impl OutputDir {
    /// The marker file every output folder carries: the command that wrote it.
    pub const MARKER: &'static str = ".tremorplan-output";

    /// Prepares to write the folder `target` for `command` (e.g. `design`). Refused, before any work, if
    /// `target` exists and is not a directory, or is a non-empty directory that this command did not write.
    ///
    /// ```
    /// use tremorplan::output::OutputDir;
    /// let dir = std::env::temp_dir().join("tremorplan-doc-outdir");
    /// let _ = std::fs::remove_dir_all(&dir);
    /// let mut out = OutputDir::create(&dir, "doc").unwrap();
    /// out.write("a.txt", b"1").unwrap();
    /// assert!(!dir.exists()); // nothing visible until the commit
    /// out.commit().unwrap();
    /// assert_eq!(std::fs::read(dir.join("a.txt")).unwrap(), b"1");
    /// ```
    pub fn create(target: &Path, command: &str) -> Result<OutputDir> {
        check_replaceable(target, command)?;
        let parent = parent_of(target);
        std::fs::create_dir_all(&parent).map_err(|e| Error::io(&parent, e))?;
        let name = target
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .ok_or_else(|| Error::Invalid {
                location: crate::error::Location::file(target.display().to_string()),
                message: "an output folder needs a name (not `.` or `..`)".into(),
            })?;
        remove_stale_staging(&parent, &name);
        let staging = parent.join(format!(".{name}.tmp-{}", std::process::id()));
        if staging.exists() {
            std::fs::remove_dir_all(&staging).map_err(|e| Error::io(&staging, e))?;
        }
        std::fs::create_dir(&staging).map_err(|e| Error::io(&staging, e))?;
        Ok(OutputDir {
            target: target.to_path_buf(),
            staging,
            command: command.to_string(),
            written: Vec::new(),
            committed: false,
        })
    }

    /// The folder the results will be in after the commit.
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// Writes one file (a relative path; sub-folders are created).
    pub fn write(&mut self, name: &str, bytes: &[u8]) -> Result<()> {
        let path = self.staging.join(name);
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent).map_err(|e| Error::io(parent, e))?;
        }
        std::fs::write(&path, bytes).map_err(|e| Error::io(self.target.join(name), e))?;
        self.written.push(name.to_string());
        Ok(())
    }

    /// Files written so far, in order.
    pub fn files(&self) -> &[String] {
        &self.written
    }

    /// [`OutputDir::commit`], then the line a command prints: `wrote a, b to DIR`.
    pub fn commit_and_describe(self) -> Result<String> {
        let dir = self.target().display().to_string();
        let files = self.commit()?;
        Ok(format!("wrote {} to {dir}\n", files.join(", ")))
    }

    /// Moves the finished folder into place (replacing an earlier output of the same command) and returns the
    /// files written.
    pub fn commit(mut self) -> Result<Vec<String>> {
        let marker = format!(
            "written by `tremorplan {}`; the next run of that command replaces this folder whole\n",
            self.command
        );
        std::fs::write(self.staging.join(Self::MARKER), marker).map_err(|e| Error::io(&self.staging, e))?;
        // Checked again: the folder may have appeared while the command ran.
        check_replaceable(&self.target, &self.command)?;
        let old = self.staging.with_file_name(format!(
            "{}.old",
            self.staging.file_name().unwrap_or_default().to_string_lossy()
        ));
        let had_old = self.target.exists();
        if had_old {
            std::fs::rename(&self.target, &old).map_err(|e| Error::io(&self.target, e))?;
        }
        if let Err(e) = std::fs::rename(&self.staging, &self.target) {
            if had_old {
                let _ = std::fs::rename(&old, &self.target);
            }
            return Err(Error::io(&self.target, e));
        }
        self.committed = true;
        if had_old {
            let _ = std::fs::remove_dir_all(&old);
        }
        Ok(std::mem::take(&mut self.written))
    }
}

impl Drop for OutputDir {
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_dir_all(&self.staging);
        }
    }
}

/// Removes staging folders (`.NAME.tmp-PID`) left by runs that were killed: those whose process is gone.
fn remove_stale_staging(parent: &Path, name: &str) {
    let prefix = format!(".{name}.tmp-");
    let Ok(entries) = std::fs::read_dir(parent) else {
        return;
    };
    for entry in entries.flatten() {
        let file_name = entry.file_name().to_string_lossy().into_owned();
        let Some(pid) = file_name
            .strip_prefix(&prefix)
            .and_then(|rest| rest.trim_end_matches(".old").parse::<u32>().ok())
        else {
            continue;
        };
        if pid != std::process::id() && !process_alive(pid) {
            let _ = std::fs::remove_dir_all(entry.path());
        }
    }
}

/// Whether a process exists (Linux: `/proc/PID`; elsewhere assumed alive, so nothing is removed).
fn process_alive(pid: u32) -> bool {
    if cfg!(target_os = "linux") {
        Path::new(&format!("/proc/{pid}")).exists()
    } else {
        true
    }
}

fn check_replaceable(target: &Path, command: &str) -> Result<()> {
    let refuse = |message: String| Error::Invalid {
        location: crate::error::Location::file(target.display().to_string()),
        message,
    };
    match std::fs::symlink_metadata(target) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
        Err(e) => Err(Error::io(target, e)),
        Ok(meta) if !meta.is_dir() => Err(refuse(
            "exists and is not a directory; choose a new output folder".into(),
        )),
        Ok(_) => {
            let mut entries = std::fs::read_dir(target).map_err(|e| Error::io(target, e))?;
            if entries.next().is_none() {
                return Ok(());
            }
            let marker = target.join(OutputDir::MARKER);
            match std::fs::read_to_string(&marker) {
                Ok(text) if text.contains(&format!("`tremorplan {command}`")) => Ok(()),
                Ok(text) => Err(refuse(format!(
                    "holds the output of another command ({}); choose a new output folder",
                    text.lines().next().unwrap_or("").trim()
                ))),
                Err(_) => Err(refuse(format!(
                    "exists, is not empty and was not written by `tremorplan {command}`; choose a new output folder or remove it"
                ))),
            }
        }
    }
}

/// `v` with `digits` significant digits (plain decimals from 1e-6 to 1e6, else scientific).
///
/// ```
/// use tremorplan::output::significant;
/// assert_eq!(significant(12.345, 3), "12.3");
/// assert_eq!(significant(0.012345, 3), "0.0123");
/// assert_eq!(significant(0.0, 3), "0");
/// ```
pub fn significant(v: f64, digits: usize) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let magnitude = v.abs().log10().floor() as i32;
    if !(-6..6).contains(&magnitude) {
        return format!("{:.*e}", digits.saturating_sub(1), v);
    }
    let decimals = (digits as i32 - 1 - magnitude).max(0) as usize;
    format!("{v:.decimals$}")
}

/// Formats a number so that it reads back exactly: shortest round-trip decimal, in exponent form when very
/// small or large.
///
/// ```
/// use tremorplan::output::fmt_num;
/// assert_eq!(fmt_num(0.1), "0.1");
/// assert_eq!(fmt_num(1.5e-17), "1.5e-17");
/// assert_eq!(fmt_num(0.0), "0");
/// ```
pub fn fmt_num(v: f64) -> String {
    let a = v.abs();
    if v == 0.0 {
        "0".to_string()
    } else if (1e-4..1e15).contains(&a) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}
