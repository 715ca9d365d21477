//! Checkpoint files: the whole state of a run (global model, every RVE, eliminated set, BCs,
//! summary so far, output cursor) as an 8-byte magic, a little-endian u32 format version, the
//! state in postcard's wire format (f64 as its 8 little-endian bytes, so a restart is
//! bit-identical) and a CRC-32 (IEEE, little-endian u32) of everything before it, written to a
//! temporary file and renamed so that a crash never leaves a half-written checkpoint. The
//! checksum catches bytes changed in place (a bad disk, a stray write), which the decoder alone
//! may accept as other numbers.
use crate::model::ModelState;
use crate::multiscale::PointState;
use serde::{Deserialize, Serialize};
use std::path::Path;

const MAGIC: &[u8; 8] = b"MFRACCKP";
/// Format version; bump when the layout changes (old files are then refused, not misread).
/// 8: the CRC-32 trailer.
pub const VERSION: u32 = 8;
/// Magic and version.
const HEADER: usize = MAGIC.len() + 4;
/// The CRC-32 after the state.
const TRAILER: usize = 4;

/// Why a checkpoint could not be used.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    #[error("{path}: {source}")]
    Io { path: String, source: std::io::Error },
    #[error("{path}: not a multifrac checkpoint (it does not start with MFRACCKP)")]
    NotACheckpoint { path: String },
    #[error("{path}: checkpoint format {found}, this multifrac reads format {VERSION}: start the run again without --resume")]
    Version { path: String, found: u32 },
    /// The CRC-32 of the file does not match its contents: bytes were changed or cut off.
    #[error("{path}: damaged checkpoint ({len} bytes): its CRC-32 is {stored:08x}, its contents give {computed:08x}; start the run again without --resume, or restore the file")]
    Checksum { path: String, len: usize, stored: u32, computed: u32 },
    /// Truncated or damaged after the header (the decoder reads only what the file holds).
    #[error("{path}: damaged or truncated checkpoint ({len} bytes): {source}")]
    Corrupt { path: String, len: usize, source: postcard::Error },
    /// The state was decoded but bytes follow it.
    #[error("{path}: damaged checkpoint: {extra} bytes after the end of the state ({len} bytes)")]
    Trailing { path: String, len: usize, extra: usize },
    /// The state could not be encoded (serde error of a payload type).
    #[error("{path}: could not encode the checkpoint: {source}")]
    Encode { path: String, source: postcard::Error },
    #[error("{path}: the checkpoint was written for a different configuration (its inputs changed); start the run again without --resume")]
    OtherConfig { path: String },
    #[error("{path}: the checkpoint does not fit this model ({part})")]
    Mismatch { path: String, part: CheckpointPart },
    /// The saved RVE states do not fit the pool's points.
    #[error("{path}: the checkpoint does not fit this model ({source})")]
    Points { path: String, source: Box<crate::solver::PoolError> },
}

/// The part of a checkpoint that does not fit the model it is restored into.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CheckpointPart {
    /// Degrees of freedom, cells or history of the global model.
    GlobalModel,
    /// The number of Dirichlet boundary conditions.
    BoundaryConditions,
    /// Linked RVE points saved for a run without any, or none saved for a run with them.
    LinkedPoints,
}

impl std::fmt::Display for CheckpointPart {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            CheckpointPart::GlobalModel => "global model size",
            CheckpointPart::BoundaryConditions => "number of boundary conditions",
            CheckpointPart::LinkedPoints => "linked RVE points",
        })
    }
}

/// Everything needed to continue a run after its last checkpointed step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Checkpoint {
    /// Hash of the run's inputs (config text and meshes), to refuse foreign checkpoints.
    pub config_hash: u64,
    pub step: usize,
    #[serde(with = "ModelStateDef")]
    pub model: ModelState,
    /// Nodes of every Dirichlet BC (some are dropped when elements are eliminated).
    pub dirichlet_nodes: Vec<Vec<usize>>,
    pub points: Option<Vec<PointState>>,
    /// Signed peak load so far.
    pub peak_load: f64,
    pub eliminated: Vec<u64>,
    pub first_localization_step: Option<usize>,
    pub iterations: Vec<usize>,
    pub cutbacks: usize,
    pub messages: Vec<String>,
    /// Byte lengths of the CSV outputs at the checkpoint (in `Outputs` order).
    pub csv_lengths: Vec<u64>,
    /// Labels of RVEs with a `.pvd` series.
    pub rve_series: Vec<u64>,
}

/// Serde's view of [`ModelState`], kept here so that `model.rs` needs no serde; the derive
/// names every field, so a field added there fails to compile until it is added here.
#[derive(Serialize, Deserialize)]
#[serde(remote = "ModelState")]
struct ModelStateDef {
    u: Vec<f64>,
    history: Vec<f64>,
    active: Vec<bool>,
    fixed: Vec<bool>,
    target: Vec<f64>,
    f_ext: Vec<f64>,
    time: f64,
    previous_du: Vec<f64>,
    previous_dt: f64,
}

impl Checkpoint {
    /// The file's bytes: header, the state, the CRC-32 of both.
    fn encode(&self) -> Result<Vec<u8>, postcard::Error> {
        let mut out = MAGIC.to_vec();
        out.extend_from_slice(&VERSION.to_le_bytes());
        let mut out = postcard::to_extend(self, out)?;
        let crc = crc32fast::hash(&out);
        out.extend_from_slice(&crc.to_le_bytes());
        Ok(out)
    }

    /// Reads what [`Checkpoint::encode`] wrote; `path` names the file in the errors.
    fn decode(data: &[u8], path: &Path) -> Result<Checkpoint, CheckpointError> {
        let path = || path.display().to_string();
        if data.get(..MAGIC.len()) != Some(MAGIC) {
            return Err(CheckpointError::NotACheckpoint { path: path() });
        }
        let Some(version) = data.get(MAGIC.len()..HEADER).and_then(|v| <[u8; 4]>::try_from(v).ok()) else {
            return Err(CheckpointError::Corrupt { path: path(), len: data.len(), source: postcard::Error::DeserializeUnexpectedEnd });
        };
        let found = u32::from_le_bytes(version);
        if found != VERSION {
            return Err(CheckpointError::Version { path: path(), found });
        }
        if data.len() < HEADER + TRAILER {
            return Err(CheckpointError::Corrupt { path: path(), len: data.len(), source: postcard::Error::DeserializeUnexpectedEnd });
        }
        let (body, trailer) = data.split_at(data.len() - TRAILER);
        let stored = u32::from_le_bytes(trailer.try_into().expect("4 bytes"));
        let computed = crc32fast::hash(body);
        if stored != computed {
            return Err(CheckpointError::Checksum { path: path(), len: data.len(), stored, computed });
        }
        let (c, rest) = postcard::take_from_bytes(&body[HEADER..]).map_err(|source| CheckpointError::Corrupt { path: path(), len: data.len(), source })?;
        match rest.len() {
            0 => Ok(c),
            extra => Err(CheckpointError::Trailing { path: path(), len: data.len(), extra }),
        }
    }

    /// Writes the checkpoint atomically (temporary file, then rename).
    pub fn write(&self, path: &Path) -> Result<(), CheckpointError> {
        let tmp = path.with_extension("tmp");
        let bytes = self.encode().map_err(|source| CheckpointError::Encode { path: path.display().to_string(), source })?;
        std::fs::write(&tmp, bytes).map_err(|source| CheckpointError::Io { path: tmp.display().to_string(), source })?;
        std::fs::rename(&tmp, path).map_err(|source| CheckpointError::Io { path: path.display().to_string(), source })
    }

    /// Reads a checkpoint and checks that it belongs to inputs with hash `config_hash`.
    pub fn read(path: &Path, config_hash: u64) -> Result<Checkpoint, CheckpointError> {
        let data = std::fs::read(path).map_err(|source| CheckpointError::Io { path: path.display().to_string(), source })?;
        let c = Checkpoint::decode(&data, path)?;
        if c.config_hash != config_hash {
            return Err(CheckpointError::OtherConfig { path: path.display().to_string() });
        }
        Ok(c)
    }
}

/// FNV-1a hash of byte strings (stable across platforms and runs, unlike `DefaultHasher`).
pub fn inputs_hash<'a>(parts: impl IntoIterator<Item = &'a [u8]>) -> u64 {
    let mut h: u64 = 0xcbf29ce484222325;
    for part in parts {
        for b in part.iter().chain(&[0xff]) {
            h ^= *b as u64;
            h = h.wrapping_mul(0x100000001b3);
        }
    }
    h
}
