//! Checkpoint files: the whole state of a run (global model, every RVE, eliminated set, BCs,
//! summary so far, output cursor) in a versioned little-endian binary file, written to a
//! temporary file and renamed so that a crash never leaves a half-written checkpoint.
use crate::codec::{ByteReader, ByteWriter};
use crate::model::ModelState;
use crate::multiscale::PointState;
use std::path::Path;

const MAGIC: &[u8; 8] = b"MFRACCKP";
/// Format version; bump when the layout changes (old files are then refused, not misread).
pub const VERSION: u32 = 4;

/// Why a checkpoint could not be used.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    #[error("{path}: {source}")]
    Io { path: String, source: std::io::Error },
    #[error("{path}: not a multifrac checkpoint, or written by an incompatible version (expected format {VERSION})")]
    Format { path: String },
    #[error("{path}: the checkpoint was written for a different configuration (its inputs changed); start the run again without --resume")]
    OtherConfig { path: String },
    #[error("{path}: the checkpoint does not fit this model ({what})")]
    Mismatch { path: String, what: String },
}

/// Everything needed to continue a run after its last checkpointed step.
#[derive(Debug, Clone, PartialEq)]
pub struct Checkpoint {
    /// Hash of the run's inputs (config text and meshes), to refuse foreign checkpoints.
    pub config_hash: u64,
    pub step: usize,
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

impl Checkpoint {
    fn encode(&self) -> Vec<u8> {
        let mut w = ByteWriter(MAGIC.to_vec());
        w.0.extend_from_slice(&VERSION.to_le_bytes());
        w.u64(self.config_hash);
        w.u64(self.step as u64);
        let m = &self.model;
        w.f64s(&m.u);
        w.f64s(&m.history);
        w.bools(&m.active);
        w.bools(&m.fixed);
        w.f64s(&m.target);
        w.f64s(&m.f_ext);
        w.f64(m.time);
        w.u64(self.dirichlet_nodes.len() as u64);
        for nodes in &self.dirichlet_nodes {
            w.u64s(nodes.iter().map(|n| *n as u64));
        }
        match &self.points {
            None => w.u64(0),
            Some(points) => {
                w.u64(1);
                w.u64(points.len() as u64);
                points.iter().for_each(|p| w.point_state(p));
            }
        }
        w.f64(self.peak_load);
        w.u64s(self.eliminated.iter().copied());
        w.u64(self.first_localization_step.map_or(u64::MAX, |s| s as u64));
        w.u64s(self.iterations.iter().map(|i| *i as u64));
        w.u64(self.cutbacks as u64);
        w.u64(self.messages.len() as u64);
        for m in &self.messages {
            w.string(m);
        }
        w.u64s(self.csv_lengths.iter().copied());
        w.u64s(self.rve_series.iter().copied());
        w.0
    }

    fn decode(data: &[u8]) -> Option<Checkpoint> {
        if data.get(..8)? != MAGIC || u32::from_le_bytes(data.get(8..12)?.try_into().ok()?) != VERSION {
            return None;
        }
        let mut r = ByteReader::new(data, 12);
        let config_hash = r.u64()?;
        let step = r.u64()? as usize;
        let model = ModelState { u: r.f64s()?, history: r.f64s()?, active: r.bools()?, fixed: r.bools()?, target: r.f64s()?, f_ext: r.f64s()?, time: r.f64()? };
        let nbc = r.count()?;
        let dirichlet_nodes = (0..nbc).map(|_| r.u64s().map(|v| v.into_iter().map(|n| n as usize).collect())).collect::<Option<Vec<_>>>()?;
        let points = match r.u64()? {
            0 => None,
            _ => {
                let n = r.count()?;
                Some((0..n).map(|_| r.point_state()).collect::<Option<Vec<_>>>()?)
            }
        };
        let peak_load = r.f64()?;
        let eliminated = r.u64s()?;
        let first = r.u64()?;
        let iterations = r.u64s()?.into_iter().map(|i| i as usize).collect();
        let cutbacks = r.u64()? as usize;
        let nm = r.count()?;
        let messages = (0..nm).map(|_| r.string()).collect::<Option<Vec<_>>>()?;
        let csv_lengths = r.u64s()?;
        let rve_series = r.u64s()?;
        r.at_end().then_some(Checkpoint {
            config_hash,
            step,
            model,
            dirichlet_nodes,
            points,
            peak_load,
            eliminated,
            first_localization_step: (first != u64::MAX).then_some(first as usize),
            iterations,
            cutbacks,
            messages,
            csv_lengths,
            rve_series,
        })
    }

    /// Writes the checkpoint atomically (temporary file, then rename).
    pub fn write(&self, path: &Path) -> Result<(), CheckpointError> {
        let tmp = path.with_extension("tmp");
        let io = |source| CheckpointError::Io { path: tmp.display().to_string(), source };
        std::fs::write(&tmp, self.encode()).map_err(io)?;
        std::fs::rename(&tmp, path).map_err(|source| CheckpointError::Io { path: path.display().to_string(), source })
    }

    /// Reads a checkpoint and checks that it belongs to inputs with hash `config_hash`.
    pub fn read(path: &Path, config_hash: u64) -> Result<Checkpoint, CheckpointError> {
        let data = std::fs::read(path).map_err(|source| CheckpointError::Io { path: path.display().to_string(), source })?;
        let c = Checkpoint::decode(&data).ok_or_else(|| CheckpointError::Format { path: path.display().to_string() })?;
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
