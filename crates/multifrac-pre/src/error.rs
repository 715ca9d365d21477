//! Errors of the preprocessor. Every variant names the key, file or entity at fault.
use thiserror::Error;

/// Everything that can go wrong between a configuration and a mesh.
#[derive(Debug, Error)]
pub enum PreError {
    /// A configuration value is outside its admissible range.
    #[error("invalid value {value} for `{key}`: expected {expected}")]
    InvalidParameter { key: String, value: String, expected: String },
    /// The generator could not place the particles (target too dense for the gap).
    #[error("could not pack {count} particles at area fraction {fraction} with gap {gap}: {reason}")]
    PackingFailed { count: usize, fraction: f64, gap: f64, reason: String },
    /// The image contained no particle after thresholding and speck removal.
    #[error("image `{source_name}`: no particle found (threshold {threshold}, min area {min_area_px} px)")]
    NoParticles { source_name: String, threshold: f64, min_area_px: f64 },
    /// The image file could not be read or written.
    #[error("image `{path}`: {message}")]
    Image { path: String, message: String },
    /// The mesher failed (invalid constraint geometry, e.g. crossing boundaries).
    #[error("meshing failed: {0}")]
    Mesh(String),
    /// Two particles touch, overlap or are too close to mesh (particles numbered from 1 in input
    /// order, as in the segmentation's particle table). `gap` is empty or says the gap in use
    /// (", now 0.003").
    #[error("particles {a} and {b} {what} near ({x:.6}, {y:.6}); increase the gap between particles (`min_gap`{gap}) or remove one of them", x = at[0], y = at[1])]
    ParticlesTooClose { a: usize, b: usize, at: [f64; 2], what: String, gap: String },
    /// A named set is missing from the mesh.
    #[error("element set `{0}` not found in the mesh")]
    MissingSet(String),
    /// Reading or writing a mesh file failed.
    #[error(transparent)]
    MeshFile(#[from] multifrac::mesh::MeshError),
    /// The input mesh is unusable for the requested operation.
    #[error("input mesh: {0}")]
    InvalidMesh(String),
}

/// Builds an [`PreError::InvalidParameter`].
pub(crate) fn invalid(key: &str, value: impl std::fmt::Display, expected: &str) -> PreError {
    PreError::InvalidParameter { key: key.to_string(), value: value.to_string(), expected: expected.to_string() }
}

/// Checks `lo < v < hi` (open) or `lo <= v <= hi` (closed) and names `key` on failure.
pub(crate) fn check_range(key: &str, v: f64, lo: f64, hi: f64, closed: bool) -> Result<(), PreError> {
    let ok = v.is_finite() && if closed { v >= lo && v <= hi } else { v > lo && v < hi };
    if ok {
        Ok(())
    } else {
        let (l, r) = if closed { ('[', ']') } else { ('(', ')') };
        Err(invalid(key, v, &format!("a number in {l}{lo}, {hi}{r}")))
    }
}

/// Checks `v > 0` and finite.
pub(crate) fn check_positive(key: &str, v: f64) -> Result<(), PreError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(invalid(key, v, "a finite number > 0"))
    }
}
