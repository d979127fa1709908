//! The `--out` folder of a run or a sweep, claimed before anything is simulated: made
//! and proven writable (a read-only folder fails in a second, not after the run), locked
//! against a second run into it, and cleared of what an earlier run left that this run
//! would not rewrite (stale `.NAME.partial` temporaries of a killed run, an old `vtk/`),
//! so the folder never mixes two runs.

use super::failure::Failure;
use std::path::{Path, PathBuf};

/// The lock file's name inside the folder.
pub const LOCK: &str = ".grainlaw.lock";

/// A claimed output folder; the lock goes when it is dropped.
#[derive(Debug)]
pub struct OutDir {
    dir: PathBuf,
    lock: PathBuf,
}

impl OutDir {
    /// Creates `dir`, takes its lock, removes stale temporaries and the earlier run's
    /// `outputs` (names of files or folders in `dir`); returns the folder and what was
    /// removed, for a note to the user.
    pub fn claim(dir: &Path, outputs: &[&str]) -> Result<(OutDir, Vec<PathBuf>), Failure> {
        std::fs::create_dir_all(dir).map_err(|e| {
            Failure::io(format!(
                "--out {}: cannot create the folder: {e}",
                dir.display()
            ))
        })?;
        let lock = dir.join(LOCK);
        take_lock(dir, &lock)?;
        let out = OutDir {
            dir: dir.to_path_buf(),
            lock,
        };
        let mut removed = Vec::new();
        for name in outputs {
            let path = out.dir.join(name);
            let gone = if path.is_dir() {
                std::fs::remove_dir_all(&path)
            } else if path.exists() {
                std::fs::remove_file(&path)
            } else {
                continue;
            };
            gone.map_err(|e| {
                Failure::io(format!(
                    "--out {}: cannot remove {} of an earlier run: {e}",
                    dir.display(),
                    path.display()
                ))
            })?;
            removed.push(path);
        }
        removed.extend(remove_partials(&out.dir));
        Ok((out, removed))
    }

    pub fn path(&self) -> &Path {
        &self.dir
    }
}

impl Drop for OutDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.lock);
    }
}

/// This process, as the lock records it: `pid host start`, `start` the process's start
/// time in clock ticks since boot (`/proc/PID/stat`, field 22), so that a pid reused by
/// another process after the run died is not taken for the run.
pub(crate) fn owner() -> String {
    let pid = std::process::id();
    let start = process(pid).map_or(String::new(), |(_, t)| t);
    format!("{pid} {} {start}", host())
}

fn host() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .map(|h| h.trim().to_string())
        .unwrap_or_default()
}

/// A process of this host: its state letter and start time (fields 3 and 22 of
/// `/proc/PID/stat`, read after the command name, which may hold spaces); None when
/// there is no such process.
fn process(pid: u32) -> Option<(char, String)> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    let rest = &stat[stat.rfind(')')? + 1..];
    let fields: Vec<&str> = rest.split_whitespace().collect();
    let state = fields.first()?.chars().next()?;
    Some((state, fields.get(19)?.to_string()))
}

/// Whether the run that wrote `record` (`pid host [start]`) still runs: a process of
/// this pid exists, is not a zombie (killed, not yet reaped) and started when the
/// record says (a record without a start time, of an older grainlaw, is taken on the
/// pid alone). Only a process on this host can be checked; one elsewhere (a shared
/// file system) counts as running.
pub(crate) fn holder_alive(record: &str) -> bool {
    let mut parts = record.split_whitespace();
    let (Some(pid), host_of, start) = (parts.next(), parts.next().unwrap_or(""), parts.next())
    else {
        return false;
    };
    if host_of != host() {
        return true;
    }
    let Some((state, started)) = pid.parse::<u32>().ok().and_then(process) else {
        return false;
    };
    !matches!(state, 'Z' | 'X') && start.is_none_or(|s| s == started)
}

/// Creates the lock file exclusively; a lock of a dead run (killed with SIGKILL, or
/// whose pid now belongs to another process) is taken over, a live one refused.
fn take_lock(dir: &Path, lock: &Path) -> Result<(), Failure> {
    use std::io::Write;
    for _ in 0..2 {
        match std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(lock)
        {
            Ok(mut f) => {
                return f.write_all(owner().as_bytes()).map_err(|e| {
                    Failure::io(format!("--out {}: not writable: {e}", dir.display()))
                });
            }
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                let record = std::fs::read_to_string(lock).unwrap_or_default();
                if holder_alive(&record) {
                    return Err(Failure::io(format!(
                        "--out {} is in use by another grainlaw run (process {}; lock file {}); \
                         wait for it to end or choose another --out{}",
                        dir.display(),
                        record.trim(),
                        lock.display(),
                        if record.split_whitespace().nth(1) == Some(host().as_str()) {
                            String::new()
                        } else {
                            format!(
                                " (it ran on another host, where this one cannot see whether \
                                 it still runs: if it does not, remove {})",
                                lock.display()
                            )
                        }
                    )));
                }
                // A dead run's lock: remove it and try once more (another run may win).
                let _ = std::fs::remove_file(lock);
            }
            Err(e) => {
                return Err(Failure::io(format!(
                    "--out {}: not writable: {e}",
                    dir.display()
                )))
            }
        }
    }
    Err(Failure::io(format!(
        "--out {}: another grainlaw run took the lock {} at the same time",
        dir.display(),
        lock.display()
    )))
}

/// Removes `.NAME.partial` temporaries (see `outputs::atomically`) in `dir` and its
/// sub-folders one level down: left by a run killed while writing, never read.
fn remove_partials(dir: &Path) -> Vec<PathBuf> {
    let mut removed = Vec::new();
    let mut folders = vec![dir.to_path_buf()];
    if let Ok(entries) = std::fs::read_dir(dir) {
        folders.extend(entries.flatten().map(|e| e.path()).filter(|p| p.is_dir()));
    }
    for folder in folders {
        let Ok(entries) = std::fs::read_dir(&folder) else {
            continue;
        };
        for path in entries.flatten().map(|e| e.path()) {
            let name = path.file_name().map(|n| n.to_string_lossy().into_owned());
            let stale = name.is_some_and(|n| n.starts_with('.') && n.ends_with(".partial"));
            if stale && path.is_file() && std::fs::remove_file(&path).is_ok() {
                removed.push(path);
            }
        }
    }
    removed
}
