//! The whole preprocessor run as plain validated structs (the CLI parses TOML into these):
//! source (generator, single particle, image, homogeneous block, or an imported mesh for
//! Case II) → mesh → optional cohesive insertion → boundary sets → RCM → export.
use crate::cohesive::{insert_cohesive, CohesiveConfig, CohesiveReport};
use crate::error::{BadValue, MeshingFailure, Param, PreError, Scope};
use crate::figure::{boundaries_marked, render_mesh, render_microstructure};
use crate::generate::{generate, single_particle, GeneratorConfig, Microstructure, SingleCell};
use crate::geometry::Rect;
use crate::mesher::{mesh_geometry, mesh_stats, Geometry, MeshConfig, MeshStats, MATRIX_SET};
use crate::renumber::{renumber_rcm, RcmReport};
use crate::segment::{segment_file_for_mesh, SegmentConfig, Segmentation};
use crate::sets::{add_boundary_sets, add_missing_boundary_sets, bounding_rect};
use multifrac::mesh::Mesh;
use multifrac::voigt::Plane;
use std::path::{Path, PathBuf};

/// Where the microstructure comes from.
#[derive(Debug, Clone, PartialEq)]
pub enum Source {
    /// Case I from an image file.
    Image { path: PathBuf, segment: SegmentConfig },
    /// Random particles.
    Generate(GeneratorConfig),
    /// One centred particle (chapter 5 cells).
    Single { width: f64, fraction: f64, kind: SingleCell },
    /// Matrix only.
    Homogeneous { width: f64, height: f64 },
    /// Case II: a triangle mesh (`.inp`/`.msh`/`.vtu`) with sets `Phase1`, `Phase2`, `CZ`.
    Import { path: PathBuf },
}

/// One preprocessor run.
#[derive(Debug, Clone, PartialEq)]
pub struct PrepConfig {
    pub source: Source,
    /// Ignored for [`Source::Import`] (`periodic` included: an imported mesh is taken as it is).
    pub mesh: MeshConfig,
    /// `None` = no interface elements. A default [`CohesiveConfig`] means zone `Phase1`,
    /// except for imports, where it means zone `CZ` (appendix A.3.2).
    pub cohesive: Option<CohesiveConfig>,
    /// Reverse Cuthill–McKee renumbering (default on).
    pub renumber: bool,
}

impl PrepConfig {
    /// Checks every parameter without running anything (for `multifrac check`).
    pub fn validate(&self) -> Result<(), PreError> {
        match &self.source {
            Source::Image { segment, .. } => segment.validate()?,
            Source::Generate(g) => g.validate()?,
            Source::Single { width, fraction, kind } => {
                single_particle(*width, *fraction, *kind)?;
            }
            Source::Homogeneous { width, height } => {
                crate::error::check_positive(Param::new(Scope::Homogeneous, "width"), *width)?;
                crate::error::check_positive(Param::new(Scope::Homogeneous, "height"), *height)?;
            }
            Source::Import { .. } => {}
        }
        if !matches!(self.source, Source::Import { .. }) {
            self.mesh.validate()?;
        }
        if let Some(c) = &self.cohesive {
            if c.zone_sets.is_empty() {
                return Err(crate::error::invalid(Param::new(Scope::Cohesive, "zone_sets"), BadValue::NoSets));
            }
        }
        Ok(())
    }
}

/// What a run produced.
#[derive(Debug, Clone, PartialEq)]
pub struct PrepOutput {
    pub mesh: Mesh,
    pub stats: MeshStats,
    pub cohesive: Option<CohesiveReport>,
    pub rcm: Option<RcmReport>,
    /// Generated microstructure (generator and single sources).
    pub microstructure: Option<Microstructure>,
    /// Segmentation result (image source).
    pub segmentation: Option<Segmentation>,
}

/// What a source yields before meshing.
enum Built {
    Geometry(Geometry),
    /// Case II: the triangle mesh read from file.
    Imported(Mesh),
}

/// Zone set name used by Case II imports.
pub const IMPORT_ZONE_SET: &str = "CZ";

/// Runs the preprocessor.
pub fn run(cfg: &PrepConfig) -> Result<PrepOutput, PreError> {
    cfg.validate()?;
    let (mut microstructure, mut segmentation) = (None, None);
    let geometry = match &cfg.source {
        Source::Import { path } => Built::Imported(multifrac::io::read_mesh(path)?.mesh),
        Source::Image { path, segment } => {
            let s = segment_file_for_mesh(path, segment, cfg.mesh.min_boundary_segments, cfg.mesh.max_size)?;
            let g = s.geometry.clone();
            segmentation = Some(s);
            Built::Geometry(g)
        }
        Source::Generate(g) => {
            let m = generate(g)?;
            let geo = Geometry::from_microstructure(&m, &cfg.mesh);
            microstructure = Some(m);
            Built::Geometry(geo)
        }
        Source::Single { width, fraction, kind } => {
            let m = single_particle(*width, *fraction, *kind)?;
            let geo = Geometry::from_microstructure(&m, &cfg.mesh);
            microstructure = Some(m);
            Built::Geometry(geo)
        }
        Source::Homogeneous { width, height } => Built::Geometry(Geometry { rect: Rect::new(*width, *height), particles: Vec::new() }),
    };
    let (mesh, rect, default_zone, conditioning) = match geometry {
        Built::Geometry(geo) => {
            let (mesh, stats) = mesh_geometry(&geo, &cfg.mesh).map_err(|e| match (e, &segmentation) {
                (PreError::ParticlesTooClose { a, b, at, what, .. }, Some(s)) => {
                    let how = if segment_gap_given(&cfg.source) { "given" } else { "the default, a quarter of the shortest boundary segment" };
                    PreError::ParticlesTooClose { a, b, at, what, gap: format!(", now {}: {how}", if s.gap == 0.0 { "0".to_string() } else { format!("{:.3e}", s.gap) }) }
                }
                (e, _) => e,
            })?;
            (mesh, geo.rect, MATRIX_SET, stats.conditioning)
        }
        Built::Imported(mesh) => {
            let rect = bounding_rect(&mesh);
            (mesh, rect, IMPORT_ZONE_SET, Default::default())
        }
    };
    let (mut mesh, report) = match &cfg.cohesive {
        Some(c) => {
            let mut c = c.clone();
            if matches!(cfg.source, Source::Import { .. }) && c == CohesiveConfig::default() {
                c.zone_sets = vec![default_zone.to_string()];
            }
            let (m, r) = insert_cohesive(&mesh, &c)?;
            (m, Some(r))
        }
        None => (mesh, None),
    };
    let tol = 1e-9 * rect.width().max(rect.height());
    if matches!(cfg.source, Source::Import { .. }) {
        add_missing_boundary_sets(&mut mesh, &rect, tol);
    } else {
        add_boundary_sets(&mut mesh, &rect, tol);
    }
    if cfg.mesh.periodic && !matches!(cfg.source, Source::Import { .. }) {
        // The guarantee, checked by the pairing the solver itself will use.
        let (lo, hi) = ([rect.x0, rect.y0], [rect.x1, rect.y1]);
        let centre = [0.5 * (rect.x0 + rect.x1), 0.5 * (rect.y0 + rect.y1)];
        multifrac::periodic::periodic_ties(&mesh, lo, hi, centre).map_err(|e| PreError::Mesh(MeshingFailure::PeriodicTies(e)))?;
    }
    let rcm = cfg.renumber.then(|| renumber_rcm(&mut mesh));
    // Statistics of the final mesh; the outline conditioning happened before meshing.
    let stats = MeshStats { conditioning, ..mesh_stats(&mesh) };
    Ok(PrepOutput { mesh, stats, cohesive: report, rcm, microstructure, segmentation })
}

fn segment_gap_given(source: &Source) -> bool {
    matches!(source, Source::Image { segment, .. } if segment.min_gap.is_some())
}

/// Writes the mesh by extension (`.inp` with CPE3/CPS3 after `plane`, `.msh`, `.vtu`).
pub fn export_mesh(path: &Path, mesh: &Mesh, plane: Plane) -> Result<(), PreError> {
    Ok(multifrac::io::write_mesh(path, mesh, plane)?)
}

fn save(img: impl FnOnce() -> Result<(), image::ImageError>, path: &Path) -> Result<(), PreError> {
    img().map_err(|e| PreError::Image { path: path.display().to_string(), message: e.to_string() })
}

/// PNG of the mesh coloured by set, interfaces drawn as lines.
pub fn write_mesh_png(path: &Path, mesh: &Mesh, px_width: u32) -> Result<(), PreError> {
    save(|| render_mesh(mesh, px_width).save(path), path)
}

/// PNG of a generated microstructure (light particles on a dark matrix), so the image
/// pipeline can be run on it.
pub fn write_microstructure_png(path: &Path, m: &Microstructure, px_width: u32) -> Result<(), PreError> {
    save(|| render_microstructure(m, px_width).save(path), path)
}

/// PNG of the source image with the found boundaries drawn over it (Figure A.5): red, and
/// the flagged (doubtful) particles in yellow inside a yellow box.
pub fn write_segmentation_png(path: &Path, image_path: &Path, s: &Segmentation) -> Result<(), PreError> {
    write_segmentation_png_marked(path, image_path, s, &s.flagged())
}

/// [`write_segmentation_png`] with the particles `marked` (0-based) in yellow instead of the
/// flagged ones (e.g. the two that failed to mesh).
pub fn write_segmentation_png_marked(path: &Path, image_path: &Path, s: &Segmentation, marked: &[usize]) -> Result<(), PreError> {
    let img = image::open(image_path).map_err(|e| PreError::Image { path: image_path.display().to_string(), message: e.to_string() })?;
    let polys: Vec<Vec<_>> = s.geometry.particles.iter().map(|p| p.iter().map(|&q| s.to_pixels(q)).collect()).collect();
    save(|| boundaries_marked(&img.to_luma8(), &polys, marked).save(path), path)
}
