//! Checkpoints of a run: the whole state of an [`Experiment`] (the engine's, and the
//! driver's: where it stands, the servo, the integrated strains, the energy
//! bookkeeping, the rows, warnings and reports so far), written atomically so that a run
//! killed at any instant (SIGKILL included) continues from the last one bit for bit.
//!
//! The file: a magic line, then the driver's part in MessagePack with named fields
//! (the reports skip empty fields, which only a self-describing format reads back),
//! then the engine's bytes ([`grainlaw_rve::Rve::checkpoint`]) to the end. Every `f64`
//! is its 8 bytes in both parts: the values come back with their bits.
//!
//! [`Experiment`]: super::experiment::Experiment

use super::experiment::{DriverState, PrepProgress, StageProgress};
use crate::outputs::atomically;
use crate::scene::Scene;
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// The checkpoint's name in a run's `--out` folder.
pub const FILE: &str = "checkpoint.bin";

/// The first bytes of a checkpoint, with the format's version: a file of another
/// format is refused, not misread.
const MAGIC: &[u8] = b"grainlaw checkpoint 1\n";

/// Where a run stands: between two steps of the preparation or of a stage (with that
/// loop's own state), or before a stage (the preparation and the stages before done).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub enum Position {
    Preparation(PrepProgress),
    Stage {
        index: usize,
        progress: Box<StageProgress>,
    },
    Before(usize),
}

impl Position {
    /// Where, in words, for the user (`stage` numbers from 1).
    pub fn describe(&self) -> String {
        match self {
            Position::Preparation(p) => format!("in the preparation, after {} steps", p.steps()),
            Position::Stage { index, progress } => format!(
                "in stage {}, after {} of its steps",
                index + 1,
                progress.steps()
            ),
            Position::Before(k) => format!("before stage {}", k + 1),
        }
    }
}

/// A checkpoint's driver part.
#[derive(Serialize, Deserialize)]
pub struct Saved {
    pub grainlaw_version: String,
    /// [`scene_hash`] of the scene the run was started with.
    pub scene_hash: u64,
    pub at: Position,
    pub driver: DriverState,
}

/// When and where an experiment writes its checkpoints.
#[derive(Clone, Debug)]
pub struct Checkpointing {
    pub path: PathBuf,
    /// Wall time between two checkpoints inside a stage.
    pub every: Duration,
    pub last: Instant,
    pub scene_hash: u64,
    /// Why the last write failed (the run then stops: a run that cannot be resumed
    /// should not pretend it can).
    pub failed: Option<String>,
}

impl Checkpointing {
    pub fn new(path: PathBuf, every: Duration, scene: &Scene) -> Self {
        Checkpointing {
            path,
            every,
            last: Instant::now(),
            scene_hash: scene_hash(scene),
            failed: None,
        }
    }
}

/// FNV-1a (64 bit) of the scene as parsed (Rust's `{:?}`, which writes every `f64`
/// exactly), with `threads` left out: the results do not depend on it. A scene
/// whose meaning changed (any value, the seed, a stage) gets another hash; a comment
/// or a reformatting does not.
pub fn scene_hash(scene: &Scene) -> u64 {
    let mut s = scene.clone();
    s.threads = 0;
    fnv1a(&format!("{s:?}"))
}

/// FNV-1a, 64 bit: a hash that is the same in every build and on every machine
/// (the standard library's is not promised to be).
pub fn fnv1a(text: &str) -> u64 {
    text.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// The bytes of a checkpoint.
pub fn encode(saved: &Saved, engine: &[u8]) -> Result<Vec<u8>, String> {
    let head = rmp_serde::to_vec_named(saved).map_err(|e| format!("checkpoint: {e}"))?;
    let mut bytes = Vec::with_capacity(MAGIC.len() + head.len() + engine.len());
    bytes.extend_from_slice(MAGIC);
    bytes.extend_from_slice(&head);
    bytes.extend_from_slice(engine);
    Ok(bytes)
}

/// Writes `bytes` to `path` atomically and flushed to the disk before the rename:
/// a kill or a power cut leaves the previous checkpoint or this one, whole.
pub fn write(path: &Path, bytes: &[u8]) -> Result<(), String> {
    atomically(path, |tmp| {
        let mut f = std::fs::File::create(tmp).map_err(|e| format!("{}: {e}", path.display()))?;
        f.write_all(bytes)
            .and_then(|()| f.sync_all())
            .map_err(|e| format!("{}: {e}", path.display()))
    })
}

/// Reads the checkpoint at `path` for a scene of hash `scene_hash`: its driver part
/// and the engine's bytes. Refused, saying why and what to do, when there is none,
/// when it is not a checkpoint of this format or version, or of another scene.
pub fn read(path: &Path, scene_hash: u64) -> Result<(Saved, Vec<u8>), String> {
    let bytes = match std::fs::read(path) {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            return Err(format!(
                "--resume: there is no checkpoint {} to resume from (a run writes it at the \
                 end of each stage and every --checkpoint-minutes, and removes it when it \
                 finishes); run without --resume to start afresh",
                path.display()
            ))
        }
        Err(e) => return Err(format!("--resume: {}: {e}", path.display())),
    };
    let Some(rest) = bytes.strip_prefix(MAGIC) else {
        return Err(format!(
            "--resume: {} is not a grainlaw checkpoint of this format (it must start with \
             {:?}); run without --resume to start afresh",
            path.display(),
            String::from_utf8_lossy(MAGIC)
        ));
    };
    let mut cursor = std::io::Cursor::new(rest);
    let saved: Saved = rmp_serde::from_read(&mut cursor)
        .map_err(|e| format!("--resume: {} is damaged: {e}", path.display()))?;
    let version = env!("CARGO_PKG_VERSION");
    if saved.grainlaw_version != version {
        return Err(format!(
            "--resume: {} was written by grainlaw {}, this is {version}: resume with that \
             version, or run without --resume to start afresh",
            path.display(),
            saved.grainlaw_version
        ));
    }
    if saved.scene_hash != scene_hash {
        return Err(format!(
            "--resume: {} belongs to another scene (or this scene was changed since: scene \
             hash {:016x}, the checkpoint's {:016x}); resume with the scene it was written \
             for, or run without --resume to start afresh (that removes it)",
            path.display(),
            scene_hash,
            saved.scene_hash
        ));
    }
    let engine = rest[cursor.position() as usize..].to_vec();
    Ok((saved, engine))
}
