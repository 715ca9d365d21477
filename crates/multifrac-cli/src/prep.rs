//! `multifrac mesh PREP.toml [--out FILE.inp]`: the preprocessor front end. A PREP file says
//! where the geometry comes from, how to mesh it, where cohesive elements go and what to
//! write; the tables map 1:1 onto `multifrac-pre` configs (`pipeline::PrepConfig`,
//! `TemplateConfig`), and every error names the file, the line and the key (exit code 2).
//! `[geometry]` takes only the keys of its `kind` (for specimens, of its `specimen`) listed
//! below; any other key is an error at its line that lists the keys that apply.
//! Relative paths are relative to the PREP file; the mesh goes to `--out` or next to it.
//!
//! ```toml
//! [geometry]
//! kind = "single"    # "single" | "generate" | "image" | "homogeneous" | "import" | "specimen"
//! # single (chapter-5 cells): shape = "circle" | "horizontal_ellipse" | "vertical_ellipse",
//! #   width, fraction, aspect (ellipses only)
//! # generate: width, height (= width), count, target_fraction, radius_spread (0),
//! #   shape = "circle" | "ellipse", aspect, orientation_deg (0) or random_orientation = true,
//! #   min_gap (0), border_gap (= min_gap; kept by particles that do not cross the RVE border —
//! #   the packing is periodic, crossing particles are clipped), seed (0),
//! #   image = "micro.png" (write the microstructure), image_pixel_size (= width / 512)
//! # image (Case I): file, width, height (= width), threshold = "otsu" (default) | "adaptive"
//! #   | a gray level in [0, 1], background_radius_px (unset: chosen automatically with the
//! #   adaptive threshold as the alternative; 0 = plain Otsu; about the largest particle
//! #   diameter in px), adaptive_window_px (101), adaptive_offset (0.05), invert (false), fill_holes
//! #   (true), close_radius_px (1), open_radius_px (0), min_area_px (20) or min_area (physical
//! #   units), min_area_rel (0.1 of the median region), convexing (0.2), simplify_tol_px (0.5),
//! #   touching = "separate" (split at necks) | "merge", min_gap (¼ of the shortest boundary
//! #   segment); writes FILE_particles.csv and FILE_size_distribution.csv
//! # homogeneous: width, height (= width)  (matrix only)
//! # import (Case II): file (.inp/.msh/.vtu triangle mesh with sets Phase1, Phase2, CZ)
//! # specimen: specimen = "tension" | "shear" (width, height) | "three_point_bending" (span,
//! #   height, overhang (0), notch_width + notch_depth) | "four_point_bending" (w, h, a, b),
//! #   band_width, band_set ("Midline")
//!
//! [mesh]                     # not for import; specimens take only max_size (grid spacing)
//! max_size = 0.05
//! growth_rate = 1.3          # in (1, 2)
//! min_angle_deg = 25.0       # in [20, 33]
//! min_boundary_segments = 24
//! periodic = false           # true: opposite edges get nodes at the same positions, for
//!                            # bc = "periodic" (particle crossings are paired with their image)
//!
//! [band]                     # specimens with band_width only: fill the band with the actual
//!                            # microstructure (a DNS of what FE² links to RVEs)
//! cell_size = 2.5            # square cell side; divides band_width and the specimen height
//! shape = "circle"           # one centred particle per cell, as kind = "single"
//! fraction = 0.2             # particle area fraction per cell
//! aspect = 2.0               # ellipses only
//! max_size = 0.625           # band mesher settings, as [mesh] of the RVE (copy them)
//! growth_rate = 1.3
//! min_angle_deg = 25.0
//! min_boundary_segments = 24
//!
//! [cohesive]
//! enabled = true             # default: true, false for specimens (true with [band])
//! zone_sets = ["Phase1"]     # default ["Phase1"], ["CZ"] for import; required for specimens
//!                            # without [band]; with [band] the band/grid interfaces go to BandEdge
//! particle_particle = false  # also crack the particles (set ParticleCohesive)
//! core = [x0, y0, x1, y1]    # only zone elements with the centroid in this box
//!
//! [output]
//! plane = "strain"           # CPE3 triangles | "stress": CPS3
//! rcm = true                 # Reverse Cuthill–McKee renumbering
//! png = true                 # FILE_mesh.png, and FILE_segmentation.png for kind = "image"
//! vtu = false                # also FILE.vtu
//! msh = false                # also FILE.msh
//! ```
use crate::api::Result;
use crate::choices::PlaneChoice;
use crate::config::base_dir;
use crate::input::{BadInput, Source};
use multifrac::mesh::{Cell, Mesh};
use multifrac::voigt::Plane;
use multifrac_pre::band::{build_band_specimen, BandConfig, BandReport};
use multifrac_pre::cohesive::{insert_cohesive, CohesiveConfig, PARTICLE_COHESIVE_SET};
use multifrac_pre::error::{Param, Scope};
use multifrac_pre::generate::{GeneratorConfig, Microstructure, Orientation, Shape, SingleCell};
use multifrac_pre::geometry::Rect;
use multifrac_pre::mesher::{mesh_stats, MeshConfig, PARTICLE_SET};
use multifrac_pre::pipeline::{self, PrepConfig, PrepOutput, Source as PrepSource};
use multifrac_pre::renumber::renumber_rcm;
use multifrac_pre::segment::{AutoChoice, MinArea, SegmentConfig, Segmentation, Threshold, Touching, ADAPTIVE_OFFSET, ADAPTIVE_WINDOW_PX};
use multifrac_pre::templates::{build_specimen, Notch, Specimen, TemplateConfig};
use multifrac_pre::PreError;
use rayon::prelude::*;
use serde::Deserialize;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use toml::de::{DeTable, DeValue};
use toml::Spanned;

/// The whole PREP file.
struct Prep {
    geometry: Geometry,
    mesh: Option<RawMesh>,
    band: Option<RawBand>,
    cohesive: RawCohesive,
    output: RawOutput,
}

/// The tables besides `[geometry]`, which [`read_prep`] reads on its own; it is listed here
/// so that a misspelt table name is reported with `geometry` among the expected ones.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTables {
    #[serde(rename = "geometry")]
    _geometry: serde::de::IgnoredAny,
    mesh: Option<RawMesh>,
    band: Option<RawBand>,
    #[serde(default)]
    cohesive: RawCohesive,
    #[serde(default)]
    output: RawOutput,
}

/// `[band]`: the microstructure band of a specimen.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawBand {
    cell_size: f64,
    #[serde(default)]
    shape: CellShape,
    fraction: f64,
    aspect: Option<f64>,
    max_size: f64,
    growth_rate: Option<f64>,
    min_angle_deg: Option<f64>,
    min_boundary_segments: Option<usize>,
}

/// `[geometry]`: one type per `kind`, each refusing the keys it does not use. In the file the
/// kind is a key of the table (internally tagged); [`retag`] moves the table under its kind's
/// name before serde reads it as this (externally tagged) enum, because serde's internally
/// tagged enums buffer the table and lose toml's key positions, which the errors name.
#[derive(Debug, Deserialize)]
#[serde(rename_all = "snake_case")]
enum Geometry {
    /// A chapter-5 cell: one centred particle.
    Single(SingleGeometry),
    /// Random particles at a target fraction.
    Generate(GenerateGeometry),
    /// Case I: a micrograph.
    Image(ImageGeometry),
    /// Matrix only.
    Homogeneous(HomogeneousGeometry),
    /// Case II: a triangle mesh with sets Phase1, Phase2, CZ.
    Import(ImportGeometry),
    /// A specimen template of the global scale.
    Specimen(SpecimenGeometry),
}

/// The `kind` names of [`Geometry`] (for the message when `kind` is missing).
const KINDS: [&str; 6] = ["single", "generate", "image", "homogeneous", "import", "specimen"];

impl Geometry {
    fn kind(&self) -> &'static str {
        match self {
            Geometry::Single(_) => "single",
            Geometry::Generate(_) => "generate",
            Geometry::Image(_) => "image",
            Geometry::Homogeneous(_) => "homogeneous",
            Geometry::Import(_) => "import",
            Geometry::Specimen(_) => "specimen",
        }
    }

    /// Width and height of the meshed RVE (for the element budget); `None` for the kinds the
    /// RVE mesher does not mesh.
    fn rve_size(&self) -> Option<(f64, f64)> {
        match self {
            Geometry::Single(g) => Some((g.width, g.width)),
            Geometry::Generate(g) => Some((g.width, g.height.unwrap_or(g.width))),
            Geometry::Image(g) => Some((g.width, g.height.unwrap_or(g.width))),
            Geometry::Homogeneous(g) => Some((g.width, g.height.unwrap_or(g.width))),
            Geometry::Import(_) | Geometry::Specimen(_) => None,
        }
    }
}

/// `kind = "single"`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SingleGeometry {
    #[serde(default)]
    shape: CellShape,
    width: f64,
    fraction: f64,
    aspect: Option<f64>,
}

/// `shape` of a single-particle cell (`kind = "single"`, `[band]`).
#[derive(Debug, Clone, Copy, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
enum CellShape {
    #[default]
    Circle,
    HorizontalEllipse,
    VerticalEllipse,
}

impl CellShape {
    /// The cell; `aspect` (of `table`) is required by the ellipses and refused by the circle.
    fn cell(self, src: &Source, table: &str, aspect: Option<f64>) -> Result<SingleCell, BadInput> {
        match (self, aspect) {
            (CellShape::Circle, None) => Ok(SingleCell::Circle),
            (CellShape::Circle, Some(_)) => Err(src.error(table, "aspect", "not used by shape = \"circle\"")),
            (_, None) => Err(src.error(table, "", "`aspect` is required for elliptical shapes")),
            (CellShape::HorizontalEllipse, Some(aspect)) => Ok(SingleCell::HorizontalEllipse { aspect }),
            (CellShape::VerticalEllipse, Some(aspect)) => Ok(SingleCell::VerticalEllipse { aspect }),
        }
    }
}

/// `kind = "generate"`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct GenerateGeometry {
    width: f64,
    height: Option<f64>,
    count: usize,
    target_fraction: f64,
    radius_spread: Option<f64>,
    #[serde(default)]
    shape: ParticleShape,
    aspect: Option<f64>,
    orientation_deg: Option<f64>,
    random_orientation: Option<bool>,
    min_gap: Option<f64>,
    border_gap: Option<f64>,
    seed: Option<u64>,
    image: Option<String>,
    image_pixel_size: Option<f64>,
}

/// `shape` of generated particles.
#[derive(Debug, Clone, Copy, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
enum ParticleShape {
    #[default]
    Circle,
    Ellipse,
}

/// `kind = "image"`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ImageGeometry {
    file: String,
    width: f64,
    height: Option<f64>,
    threshold: Option<ThresholdChoice>,
    background_radius_px: Option<f64>,
    adaptive_window_px: Option<f64>,
    adaptive_offset: Option<f64>,
    invert: Option<bool>,
    fill_holes: Option<bool>,
    open_radius_px: Option<u32>,
    close_radius_px: Option<u32>,
    min_area_px: Option<f64>,
    min_area: Option<f64>,
    min_area_rel: Option<f64>,
    convexing: Option<f64>,
    simplify_tol_px: Option<f64>,
    #[serde(default)]
    touching: TouchingChoice,
    min_gap: Option<f64>,
}

/// `threshold = "otsu" | "adaptive" | gray level`.
#[derive(Debug, Clone, Copy)]
enum ThresholdChoice {
    Otsu,
    Adaptive,
    Level(f64),
}

impl<'de> Deserialize<'de> for ThresholdChoice {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl serde::de::Visitor<'_> for V {
            type Value = ThresholdChoice;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("\"otsu\", \"adaptive\" or a gray level in [0, 1]")
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<ThresholdChoice, E> {
                match v {
                    "otsu" => Ok(ThresholdChoice::Otsu),
                    "adaptive" => Ok(ThresholdChoice::Adaptive),
                    _ => Err(E::invalid_value(serde::de::Unexpected::Str(v), &self)),
                }
            }
            fn visit_f64<E: serde::de::Error>(self, v: f64) -> Result<ThresholdChoice, E> {
                Ok(ThresholdChoice::Level(v))
            }
            fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<ThresholdChoice, E> {
                Ok(ThresholdChoice::Level(v as f64))
            }
        }
        d.deserialize_any(V)
    }
}

/// `touching`: how touching particles are segmented.
#[derive(Debug, Clone, Copy, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
enum TouchingChoice {
    /// Split at necks.
    #[default]
    Separate,
    Merge,
}

/// `kind = "homogeneous"`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct HomogeneousGeometry {
    width: f64,
    height: Option<f64>,
}

/// `kind = "import"`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ImportGeometry {
    file: String,
}

/// `kind = "specimen"`: one type per `specimen`, tagged like [`Geometry`].
#[derive(Debug, Deserialize)]
#[serde(rename_all = "snake_case")]
enum SpecimenGeometry {
    Tension(BlockSpecimen),
    Shear(BlockSpecimen),
    ThreePointBending(ThreePointSpecimen),
    FourPointBending(FourPointSpecimen),
}

/// The `specimen` names of [`SpecimenGeometry`].
const SPECIMENS: [&str; 4] = ["tension", "shear", "three_point_bending", "four_point_bending"];

/// `specimen = "tension" | "shear"`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct BlockSpecimen {
    width: f64,
    height: f64,
    band_width: Option<f64>,
    band_set: Option<String>,
}

/// `specimen = "three_point_bending"`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ThreePointSpecimen {
    span: f64,
    height: f64,
    overhang: Option<f64>,
    notch_width: Option<f64>,
    notch_depth: Option<f64>,
    band_width: Option<f64>,
    band_set: Option<String>,
}

/// `specimen = "four_point_bending"`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct FourPointSpecimen {
    w: f64,
    h: f64,
    a: f64,
    b: f64,
    band_width: Option<f64>,
    band_set: Option<String>,
}

/// `[mesh]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawMesh {
    max_size: f64,
    growth_rate: Option<f64>,
    min_angle_deg: Option<f64>,
    min_boundary_segments: Option<usize>,
    periodic: Option<bool>,
}

/// `[cohesive]`.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawCohesive {
    enabled: Option<bool>,
    zone_sets: Option<Vec<String>>,
    #[serde(default)]
    particle_particle: bool,
    core: Option<[f64; 4]>,
}

/// `[output]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawOutput {
    #[serde(default)]
    plane: PlaneChoice,
    #[serde(default = "yes")]
    rcm: bool,
    #[serde(default = "yes")]
    png: bool,
    #[serde(default)]
    vtu: bool,
    #[serde(default)]
    msh: bool,
}

impl Default for RawOutput {
    fn default() -> Self {
        RawOutput { plane: PlaneChoice::default(), rcm: true, png: true, vtu: false, msh: false }
    }
}

fn yes() -> bool {
    true
}

/// Reads a PREP file (one toml parse): `[geometry]` as its kind's type, the other tables as
/// written. Every error names the file, the line and the key.
fn read_prep(config: &Path) -> Result<(Source, Prep), BadInput> {
    let src = Source::read(config)?;
    let doc = DeTable::parse(&src.text).map_err(|e| src.toml_error(e))?;
    // [geometry] before the other tables, so its errors come first; without it, RawTables
    // reports the missing table.
    let geometry = doc.get_ref().get("geometry").cloned().map(|g| read_geometry(&src, g)).transpose()?;
    let tables = RawTables::deserialize(toml::de::Deserializer::from(doc)).map_err(|mut e| {
        e.set_input(Some(&src.text));
        src.toml_error(e)
    })?;
    let geometry = geometry.expect("RawTables requires [geometry]");
    let prep = Prep { geometry, mesh: tables.mesh, band: tables.band, cohesive: tables.cohesive, output: tables.output };
    Ok((src, prep))
}

/// Reads `[geometry]` (`table` is its span and value in the document). Errors name the key at
/// fault, or the table for a missing key, and the kind (and specimen) whose keys apply.
fn read_geometry(src: &Source, table: Spanned<DeValue<'_>>) -> Result<Geometry, BadInput> {
    let DeValue::Table(entries) = table.get_ref() else {
        return Err(src.at_offset(table.span().start, "geometry", format!("expected a table, found {}", table.get_ref().type_str())));
    };
    // Each key with the span from its name to the end of its value.
    let keys: Vec<(String, std::ops::Range<usize>)> = entries.iter().map(|(k, v)| (k.get_ref().to_string(), k.span().start..v.span().end)).collect();
    let key_at = |offset: usize| keys.iter().find(|(_, span)| span.contains(&offset)).map(|(k, _)| format!("geometry.{k}"));
    let (kind, mut value) = retag(src, table, "kind", &KINDS)?;
    let mut context = format!("kind = \"{kind}\"");
    if kind == "specimen" {
        let DeValue::Table(wrapper) = value.get_mut() else { unreachable!("retag returns a table") };
        let (key, inner) = wrapper.remove_entry("specimen").expect("retag puts the table under its kind");
        let (specimen, inner) = retag(src, inner, "specimen", &SPECIMENS)?;
        wrapper.insert(key, inner);
        context += &format!(", specimen = \"{specimen}\"");
    }
    Geometry::deserialize(toml::de::ValueDeserializer::from(value)).map_err(|e| {
        let offset = e.span().map_or(0, |s| s.start);
        match key_at(offset) {
            // An unknown name of the kind (or specimen) is at that key; no context then.
            Some(key) if key == "geometry.kind" || (key == "geometry.specimen" && kind == "specimen") => src.at_offset(offset, &key, e.message()),
            Some(key) => src.at_offset(offset, &key, format_args!("{} ({context})", e.message())),
            None => src.at_offset(offset, "geometry", format_args!("{} ({context})", e.message())),
        }
    })
}

/// `{tag = "name", k = v, …}` → `{name = {k = v, …}}`: the form serde's externally tagged
/// enums read with every key's span intact. `name` keeps the span of the tag's value, so an
/// unknown name is reported there. Returns the name and the new value.
fn retag<'i>(src: &Source, table: Spanned<DeValue<'i>>, tag: &str, names: &[&str]) -> Result<(String, Spanned<DeValue<'i>>), BadInput> {
    let span = table.span();
    let expected = names.iter().map(|n| format!("\"{n}\"")).collect::<Vec<_>>().join(", ");
    let DeValue::Table(mut entries) = table.into_inner() else { unreachable!("read_geometry checked the table") };
    let Some((key, value)) = entries.remove_entry(tag) else {
        return Err(src.at_offset(span.start, "geometry", format!("`{tag}` is required: one of {expected}")));
    };
    let value_span = value.span();
    let DeValue::String(name) = value.into_inner() else {
        return Err(src.at_offset(key.span().start, &format!("geometry.{tag}"), format!("expected a string, one of {expected}")));
    };
    let mut wrapper = DeTable::new();
    wrapper.insert(Spanned::new(value_span, name.clone()), Spanned::new(span.clone(), DeValue::Table(entries)));
    Ok((name.into_owned(), Spanned::new(span, DeValue::Table(wrapper))))
}

/// The `[geometry]`, `[mesh]`, `[band]` or `[cohesive]` key of a library parameter.
fn toml_key(p: Param) -> (&'static str, &'static str) {
    match (p.scope, p.name) {
        (Scope::Mesh, k) => ("mesh", k),
        (Scope::Template, "element_size") => ("mesh", "max_size"),
        (Scope::Band, k) => ("band", k),
        (Scope::Cohesive, k) => ("cohesive", k),
        (Scope::Rect | Scope::Generate | Scope::Single | Scope::Image | Scope::Homogeneous | Scope::Template, k) => ("geometry", k),
    }
}

/// Maps a library error to the PREP line of the key it names.
fn pre_error(src: &Source, e: PreError) -> BadInput {
    match &e {
        PreError::InvalidValue { param, problem } => {
            let (table, key) = toml_key(*param);
            src.error(table, key, problem)
        }
        PreError::PackingFailed { .. } => src.error("geometry", "target_fraction", e.to_string()),
        PreError::NoParticles { .. } | PreError::InvalidMesh(_) | PreError::Image { .. } | PreError::MeshFile(_) => src.error("geometry", "file", e.to_string()),
        PreError::MissingSet(_) => src.error("cohesive", "zone_sets", e.to_string()),
        PreError::ParticlesTooClose { .. } => src.error("geometry", "min_gap", e.to_string()),
        PreError::Mesh(_) => src.error("mesh", "", e.to_string()),
    }
}

/// What to run: the `multifrac-pre` pipeline (RVE kinds) or a specimen template.
#[derive(Debug)]
enum Job {
    Pipeline(PrepConfig),
    Specimen(TemplateConfig, Option<CohesiveConfig>),
    /// A specimen whose band holds the microstructure.
    Band(Box<BandConfig>),
}

/// Mesher settings from `[mesh]` (required for the kinds that mesh).
fn mesh_config(src: &Source, raw: Option<&RawMesh>) -> Result<MeshConfig, BadInput> {
    let m = raw.ok_or_else(|| src.error("mesh", "", "a [mesh] table with max_size is required for this geometry kind"))?;
    let mut cfg = MeshConfig::new(m.max_size);
    if let Some(g) = m.growth_rate {
        cfg.growth_rate = g;
    }
    if let Some(a) = m.min_angle_deg {
        cfg.min_angle_deg = a;
    }
    if let Some(n) = m.min_boundary_segments {
        cfg.min_boundary_segments = n;
    }
    cfg.periodic = m.periodic.unwrap_or(false);
    cfg.validate().map_err(|e| pre_error(src, e))?;
    Ok(cfg)
}

/// An input file named by `geometry.file`, which must exist.
fn input_file(src: &Source, base: &Path, file: &str) -> Result<PathBuf, BadInput> {
    let path = base.join(file);
    if !path.is_file() {
        return Err(src.error("geometry", "file", format!("{} does not exist", path.display())));
    }
    Ok(path)
}

/// Validates `[geometry]` (and `[mesh]`, `[cohesive]`) into a job.
fn build_job(src: &Source, base: &Path, raw: &Prep, cohesive: Option<CohesiveConfig>, budget: Budget) -> Result<Job, BadInput> {
    let source = match &raw.geometry {
        Geometry::Single(g) => PrepSource::Single { width: g.width, fraction: g.fraction, kind: g.shape.cell(src, "geometry", g.aspect)? },
        Geometry::Generate(g) => PrepSource::Generate(generator_config(src, g, budget)?),
        Geometry::Image(g) => {
            let path = input_file(src, base, &g.file)?;
            PrepSource::Image { path, segment: segment_config(src, g)? }
        }
        Geometry::Homogeneous(g) => PrepSource::Homogeneous { width: g.width, height: g.height.unwrap_or(g.width) },
        Geometry::Import(g) => {
            if raw.mesh.is_some() {
                return Err(src.error("mesh", "", "not used by kind = \"import\" (the imported mesh is used as it is)"));
            }
            let path = input_file(src, base, &g.file)?;
            return Ok(Job::Pipeline(PrepConfig { source: PrepSource::Import { path }, mesh: MeshConfig::new(1.0), cohesive, renumber: raw.output.rcm }));
        }
        Geometry::Specimen(g) => {
            let template = specimen_job(src, g, raw.mesh.as_ref(), budget)?;
            return Ok(match &raw.band {
                Some(b) => Job::Band(Box::new(band_job(src, template, b, cohesive, budget)?)),
                None => Job::Specimen(template, cohesive),
            });
        }
    };
    let mesh = mesh_config(src, raw.mesh.as_ref())?;
    if let Some((width, height)) = raw.geometry.rve_size() {
        check_element_budget(src, "mesh", width * height, mesh.max_size, budget)?;
    }
    Ok(Job::Pipeline(PrepConfig { source, mesh, cohesive, renumber: raw.output.rcm }))
}

/// The segmentation settings of `[geometry] kind = "image"`.
fn segment_config(src: &Source, g: &ImageGeometry) -> Result<SegmentConfig, BadInput> {
    let mut seg = SegmentConfig::new(g.width, g.height.unwrap_or(g.width));
    seg.threshold = match g.threshold.unwrap_or(ThresholdChoice::Otsu) {
        ThresholdChoice::Otsu => Threshold::Otsu,
        ThresholdChoice::Adaptive => Threshold::Adaptive { window_px: g.adaptive_window_px.unwrap_or(ADAPTIVE_WINDOW_PX), offset: g.adaptive_offset.unwrap_or(ADAPTIVE_OFFSET) },
        ThresholdChoice::Level(t) => Threshold::Fixed(t),
    };
    if !matches!(seg.threshold, Threshold::Adaptive { .. }) {
        for (key, set) in [("adaptive_window_px", g.adaptive_window_px.is_some()), ("adaptive_offset", g.adaptive_offset.is_some())] {
            if set {
                return Err(src.error("geometry", key, "only used with threshold = \"adaptive\""));
            }
        }
    }
    // background_radius_px = 0 turns the correction off, automatic one included.
    seg.background_radius_px = g.background_radius_px.filter(|&r| r != 0.0);
    seg.auto_background = g.background_radius_px.is_none();
    seg.invert = g.invert.unwrap_or(false);
    seg.fill_holes = g.fill_holes.unwrap_or(seg.fill_holes);
    seg.open_radius_px = g.open_radius_px.unwrap_or(seg.open_radius_px);
    seg.close_radius_px = g.close_radius_px.unwrap_or(seg.close_radius_px);
    seg.min_area = match (g.min_area_px, g.min_area) {
        (Some(_), Some(_)) => return Err(src.error("geometry", "min_area", "conflicts with min_area_px (give one of them)")),
        (Some(px), None) => MinArea::Pixels(px),
        (None, Some(a)) => MinArea::Physical(a),
        (None, None) => seg.min_area,
    };
    seg.min_area_rel = g.min_area_rel.unwrap_or(seg.min_area_rel);
    if let Some(c) = g.convexing {
        seg.convexing = c;
    }
    if let Some(t) = g.simplify_tol_px {
        seg.simplify_tol_px = t;
    }
    seg.min_gap = g.min_gap;
    seg.touching = match g.touching {
        TouchingChoice::Separate => Touching::Separate,
        TouchingChoice::Merge => Touching::Merge,
    };
    seg.validate().map_err(|e| pre_error(src, e))?;
    Ok(seg)
}

/// The particle generator settings of `[geometry] kind = "generate"`.
fn generator_config(src: &Source, g: &GenerateGeometry, budget: Budget) -> Result<GeneratorConfig, BadInput> {
    let shape = match g.shape {
        ParticleShape::Circle => {
            for (key, set) in [("aspect", g.aspect.is_some()), ("orientation_deg", g.orientation_deg.is_some()), ("random_orientation", g.random_orientation.is_some())] {
                if set {
                    return Err(src.error("geometry", key, "not used by shape = \"circle\""));
                }
            }
            Shape::Circle
        }
        ParticleShape::Ellipse => {
            let orientation = match (g.orientation_deg, g.random_orientation.unwrap_or(false)) {
                (Some(_), true) => return Err(src.error("geometry", "random_orientation", "conflicts with orientation_deg (give one of them)")),
                (Some(d), false) => Orientation::FixedDeg(d),
                (None, true) => Orientation::Random,
                (None, false) => Orientation::FixedDeg(0.0),
            };
            let aspect = g.aspect.ok_or_else(|| src.error("geometry", "", "`aspect` is required for shape = \"ellipse\""))?;
            Shape::Ellipse { aspect, orientation }
        }
    };
    if g.image.is_none() && g.image_pixel_size.is_some() {
        return Err(src.error("geometry", "image_pixel_size", "only used together with `image`"));
    }
    let max_particles = budget.particles();
    if g.count > max_particles {
        return Err(src.error(
            "geometry",
            "count",
            format!(
                "{}: expected at most {max_particles} particles (each is meshed with at least {TRIANGLES_PER_PARTICLE} triangles: more exceed the {:.0e}-triangle budget{})",
                g.count,
                budget.elements,
                budget.hint()
            ),
        ));
    }
    let min_gap = g.min_gap.unwrap_or(0.0);
    let cfg = GeneratorConfig {
        width: g.width,
        height: g.height.unwrap_or(g.width),
        count: g.count,
        target_fraction: g.target_fraction,
        radius_spread: g.radius_spread.unwrap_or(0.0),
        shape,
        min_gap,
        border_gap: g.border_gap.unwrap_or(min_gap),
        seed: g.seed.unwrap_or(0),
    };
    cfg.validate().map_err(|e| pre_error(src, e))?;
    Ok(cfg)
}

/// Triangles a generated particle takes at least (its polygon and the triangles around it):
/// `[geometry] count` may be at most the budget / this, 100 000 by default (before this cap,
/// `count = 1000000000` ran on without end).
const TRIANGLES_PER_PARTICLE: f64 = 50.0;

/// The size limit of a PREP file's mesh: [`MAX_ELEMENTS`] triangles, or twice the nodes of
/// `multifrac mesh --max-nodes N` (a triangle mesh has about two triangles per node).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Budget {
    elements: f64,
    /// Set by `--max-nodes`.
    given: bool,
}

impl Budget {
    /// The limit of `--max-nodes` (`None`: the default).
    pub(crate) fn from_max_nodes(max_nodes: Option<u64>) -> Budget {
        match max_nodes {
            Some(n) => Budget { elements: 2.0 * n as f64, given: true },
            None => Budget::default(),
        }
    }

    fn particles(self) -> usize {
        (self.elements / TRIANGLES_PER_PARTICLE) as usize
    }

    fn hint(self) -> &'static str {
        if self.given {
            " of --max-nodes"
        } else {
            "; multifrac mesh --max-nodes N allows more"
        }
    }
}

impl Default for Budget {
    fn default() -> Budget {
        Budget { elements: MAX_ELEMENTS, given: false }
    }
}

/// Most triangles a PREP file may ask for: the mesher allocates per element, so a tiny
/// `max_size` would otherwise exhaust the memory instead of being reported.
const MAX_ELEMENTS: f64 = 5e6;

/// Rejects a `max_size` whose estimated triangle count (2 · area / max_size², the structured
/// grid's count) exceeds [`MAX_ELEMENTS`]. Non-positive or non-finite inputs are left to the
/// range checks that follow.
fn check_element_budget(src: &Source, table: &str, area: f64, max_size: f64, budget: Budget) -> Result<(), BadInput> {
    let estimate = 2.0 * area / (max_size * max_size);
    if area > 0.0 && area.is_finite() && max_size > 0.0 && estimate > budget.elements {
        return Err(src.error(
            table,
            "max_size",
            format!("{max_size} gives about {estimate:.1e} triangles on a domain of area {area}: expected at most {:.0e} (a larger max_size{})", budget.elements, budget.hint()),
        ));
    }
    Ok(())
}

/// The specimen template of `[geometry]`; `[mesh] max_size` is the grid spacing.
fn specimen_job(src: &Source, g: &SpecimenGeometry, mesh: Option<&RawMesh>, budget: Budget) -> Result<TemplateConfig, BadInput> {
    let m = mesh.ok_or_else(|| src.error("mesh", "", "a [mesh] table with max_size (the grid spacing) is required for specimens"))?;
    for (key, set) in [
        ("growth_rate", m.growth_rate.is_some()),
        ("min_angle_deg", m.min_angle_deg.is_some()),
        ("min_boundary_segments", m.min_boundary_segments.is_some()),
        ("periodic", m.periodic.is_some()),
    ] {
        if set {
            return Err(src.error("mesh", key, "not used by kind = \"specimen\" (a structured grid; only max_size)"));
        }
    }
    let (specimen, band_width, band_set) = match g {
        SpecimenGeometry::Tension(s) => (Specimen::Tension { width: s.width, height: s.height }, s.band_width, &s.band_set),
        SpecimenGeometry::Shear(s) => (Specimen::Shear { width: s.width, height: s.height }, s.band_width, &s.band_set),
        SpecimenGeometry::ThreePointBending(s) => {
            let notch = match (s.notch_width, s.notch_depth) {
                (Some(width), Some(depth)) => Some(Notch { width, depth }),
                (None, None) => None,
                (Some(_), None) => return Err(src.error("geometry", "notch_width", "needs notch_depth too")),
                (None, Some(_)) => return Err(src.error("geometry", "notch_depth", "needs notch_width too")),
            };
            (Specimen::ThreePointBending { span: s.span, height: s.height, overhang: s.overhang.unwrap_or(0.0), notch }, s.band_width, &s.band_set)
        }
        SpecimenGeometry::FourPointBending(s) => (Specimen::FourPointBending { w: s.w, h: s.h, a: s.a, b: s.b }, s.band_width, &s.band_set),
    };
    let area = match specimen {
        Specimen::Tension { width, height } | Specimen::Shear { width, height } => width * height,
        Specimen::ThreePointBending { span, height, overhang, .. } => (span + 2.0 * overhang) * height,
        Specimen::FourPointBending { w, h, .. } => w * h,
    };
    check_element_budget(src, "mesh", area, m.max_size, budget)?;
    let mut cfg = TemplateConfig::new(specimen, m.max_size);
    cfg.band_width = band_width;
    if let Some(s) = band_set {
        cfg.band_set = s.clone();
    }
    Ok(cfg)
}

/// The `[band]` table of a specimen: cell, particle and band mesher settings (errors name
/// `band.<key>`).
fn band_job(src: &Source, template: TemplateConfig, b: &RawBand, cohesive: Option<CohesiveConfig>, budget: Budget) -> Result<BandConfig, BadInput> {
    let Some(bw) = template.band_width else {
        return Err(src.error("band", "", "needs `band_width` in [geometry] (the band to fill with the microstructure)"));
    };
    let shape = b.shape.cell(src, "band", b.aspect)?;
    let mut mesh = MeshConfig::new(b.max_size);
    if let Some(g) = b.growth_rate {
        mesh.growth_rate = g;
    }
    if let Some(a) = b.min_angle_deg {
        mesh.min_angle_deg = a;
    }
    if let Some(n) = b.min_boundary_segments {
        mesh.min_boundary_segments = n;
    }
    let height = match template.specimen {
        Specimen::Tension { height, .. } | Specimen::Shear { height, .. } | Specimen::ThreePointBending { height, .. } => height,
        Specimen::FourPointBending { h, .. } => h,
    };
    check_element_budget(src, "band", bw * height, b.max_size, budget)?;
    let cfg = BandConfig { template, cell_size: b.cell_size, fraction: b.fraction, shape, mesh, cohesive };
    // The band mesher's settings live in [band]: report them there, not under [mesh].
    cfg.mesh.validate().map_err(|e| pre_error(src, e.rescoped(Scope::Mesh, Scope::Band)))?;
    Ok(cfg)
}

/// Builds a band specimen, then RCM.
fn run_band(cfg: &BandConfig, renumber: bool) -> Result<(PrepOutput, BandReport), PreError> {
    let (mut mesh, band) = build_band_specimen(cfg)?;
    let rcm = renumber.then(|| renumber_rcm(&mut mesh));
    let stats = mesh_stats(&mesh);
    Ok((PrepOutput { mesh, stats, cohesive: band.cohesive, rcm, microstructure: None, segmentation: None }, band))
}

/// Builds a specimen: template mesh, optional interfaces (node sets follow every copy), RCM.
fn run_specimen(cfg: &TemplateConfig, cohesive: Option<&CohesiveConfig>, renumber: bool) -> Result<PrepOutput, PreError> {
    let mut mesh = build_specimen(cfg)?;
    let report = match cohesive {
        Some(c) => {
            let (m, r) = insert_cohesive(&mesh, c)?;
            mesh = m;
            Some(r)
        }
        None => None,
    };
    let rcm = renumber.then(|| renumber_rcm(&mut mesh));
    let stats = mesh_stats(&mesh);
    Ok(PrepOutput { mesh, stats, cohesive: report, rcm, microstructure: None, segmentation: None })
}

/// Particle count and area fraction from the mesh itself: Phase2 area over triangle area, and
/// groups of Phase2 triangles connected through shared nodes or ParticleCohesive elements
/// (which join the copies of split particle nodes).
fn particle_stats(mesh: &Mesh) -> ParticleStats {
    let mut parent: Vec<usize> = (0..mesh.num_nodes()).collect();
    fn find(p: &mut [usize], mut i: usize) -> usize {
        while p[i] != i {
            p[i] = p[p[i]];
            i = p[i];
        }
        i
    }
    let particle = mesh.element_set(PARTICLE_SET).unwrap_or(&[]);
    let (mut total, mut part) = (0.0, 0.0);
    for c in &mesh.cells {
        if let Cell::Tri3(t) = c {
            total += mesh.signed_area(*t);
        }
    }
    for &e in particle {
        if let Cell::Tri3(t) = mesh.cells[e] {
            part += mesh.signed_area(t);
            for k in 1..3 {
                let (a, b) = (find(&mut parent, t[0]), find(&mut parent, t[k]));
                parent[a] = b;
            }
        }
    }
    for &e in mesh.element_set(PARTICLE_COHESIVE_SET).unwrap_or(&[]) {
        if let Cell::Cohesive4(q) = mesh.cells[e] {
            for k in 1..4 {
                let (a, b) = (find(&mut parent, q[0]), find(&mut parent, q[k]));
                parent[a] = b;
            }
        }
    }
    let mut roots: Vec<usize> = particle.iter().filter_map(|&e| if let Cell::Tri3(t) = mesh.cells[e] { Some(t[0]) } else { None }).map(|v| find(&mut parent, v)).collect();
    roots.sort_unstable();
    roots.dedup();
    // A piece with a node on the bounding box is clipped there (a particle cut by the border).
    let (lo, hi) = mesh.nodes.iter().fold(([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]), |(lo, hi), p| ([lo[0].min(p[0]), lo[1].min(p[1])], [hi[0].max(p[0]), hi[1].max(p[1])]));
    let tol = 1e-9 * (hi[0] - lo[0]).max(hi[1] - lo[1]);
    let on_border = |p: [f64; 2]| (0..2).any(|k| (p[k] - lo[k]).abs() <= tol || (p[k] - hi[k]).abs() <= tol);
    let mut clipped: Vec<usize> = particle
        .iter()
        .filter_map(|&e| if let Cell::Tri3(t) = mesh.cells[e] { Some(t) } else { None })
        .flat_map(|t| t.into_iter())
        .filter(|&v| on_border(mesh.nodes[v]))
        .map(|v| find(&mut parent, v))
        .collect();
    clipped.sort_unstable();
    clipped.dedup();
    ParticleStats { pieces: roots.len(), clipped: clipped.len(), fraction: if total > 0.0 { part / total } else { 0.0 } }
}

/// Particles as the mesh has them: connected pieces of `Phase2`, of which `clipped` touch the
/// mesh's bounding box (particles cut by the border, each a separate piece).
struct ParticleStats {
    pieces: usize,
    clipped: usize,
    fraction: f64,
}

impl ParticleStats {
    /// `24` without clipped pieces, else `4 whole + 4 clipped at the border (8 pieces)`.
    fn describe(&self) -> String {
        if self.clipped == 0 {
            self.pieces.to_string()
        } else {
            format!("{} whole + {} clipped at the border ({} pieces)", self.pieces - self.clipped, self.clipped, self.pieces)
        }
    }
}

/// Generated particles that cross the RVE border (their extent along x or y passes a side):
/// each is meshed as several clipped pieces, its periodic images included.
fn crossing_border(m: &Microstructure) -> usize {
    let r = &m.rect;
    m.particles
        .iter()
        .filter(|p| {
            let (c, s) = (p.angle.cos(), p.angle.sin());
            let ex = (p.a * c).hypot(p.b * s);
            let ey = (p.a * s).hypot(p.b * c);
            p.center[0] - ex < r.x0 || p.center[0] + ex > r.x1 || p.center[1] - ey < r.y0 || p.center[1] + ey > r.y1
        })
        .count()
}

/// The cracking zone from `[cohesive]`; `None` when insertion is off.
fn cohesive_config(src: &Source, raw: &RawCohesive, kind: &str) -> Result<Option<CohesiveConfig>, BadInput> {
    if !raw.enabled.unwrap_or(kind != "specimen") {
        for (key, set) in [("zone_sets", raw.zone_sets.is_some()), ("particle_particle", raw.particle_particle), ("core", raw.core.is_some())] {
            if set {
                return Err(src.error("cohesive", key, "has no effect while cohesive insertion is off (enabled = false)"));
            }
        }
        return Ok(None);
    }
    if kind == "specimen" && raw.zone_sets.is_none() {
        return Err(src.error("cohesive", "", "specimens need `zone_sets` (e.g. [\"Midline\"]) when cohesive insertion is on"));
    }
    let default_zone = if kind == "import" { pipeline::IMPORT_ZONE_SET } else { multifrac_pre::mesher::MATRIX_SET };
    let mut zone_sets = raw.zone_sets.clone().unwrap_or_else(|| vec![default_zone.to_string()]);
    if zone_sets.is_empty() {
        return Err(src.error("cohesive", "zone_sets", "is empty: name at least one element set (or set enabled = false)"));
    }
    if raw.particle_particle && !zone_sets.iter().any(|s| s.eq_ignore_ascii_case(PARTICLE_SET)) {
        zone_sets.push(PARTICLE_SET.to_string());
    }
    let core = match raw.core {
        Some([x0, y0, x1, y1]) => {
            if !(x0 < x1 && y0 < y1 && [x0, y0, x1, y1].iter().all(|v| v.is_finite())) {
                return Err(src.error("cohesive", "core", format!("[{x0}, {y0}, {x1}, {y1}]: expected [x0, y0, x1, y1] with x0 < x1 and y0 < y1")));
            }
            Some(Rect { x0, y0, x1, y1 })
        }
        None => None,
    };
    Ok(Some(CohesiveConfig { zone_sets, core }))
}

/// Default output: the PREP file with extension `.inp`.
fn default_out(config: &Path) -> PathBuf {
    config.with_extension("inp")
}

/// Width in pixels of mesh figures.
const FIGURE_PX: u32 = 1200;

/// A PREP file validated into the job it asks for, before anything is meshed or written.
pub(crate) struct Prepared {
    src: Source,
    raw: Prep,
    job: Job,
    micro_png: Option<(PathBuf, u32)>,
    out: PathBuf,
    plane: Plane,
}

/// Validates a PREP file and its output path (`multifrac check`, the fuzz target): every bad
/// input that [`mesh`] can find without meshing.
pub(crate) fn prepare(config: &Path, out: Option<PathBuf>, budget: Budget) -> Result<Prepared, BadInput> {
    let (src, raw) = read_prep(config)?;
    let plane = Plane::from(raw.output.plane);
    if raw.band.is_some() && !matches!(raw.geometry, Geometry::Specimen(_)) {
        return Err(src.error("band", "", format!("only used by kind = \"specimen\" (with band_width), not kind = \"{}\"", raw.geometry.kind())));
    }
    // A band specimen cracks its band matrix by default, like an RVE.
    let cohesive_kind = if raw.band.is_some() { "band" } else { raw.geometry.kind() };
    let cohesive = cohesive_config(&src, &raw.cohesive, cohesive_kind)?;
    let base = base_dir(config);
    let out = out.unwrap_or_else(|| default_out(config));
    if !out.extension().is_some_and(|e| e.eq_ignore_ascii_case("inp")) {
        return Err(BadInput::flag(format!("--out {}", out.display()), "expected a .inp path (set vtu/msh under [output] for other formats)"));
    }
    let job = build_job(&src, &base, &raw, cohesive, budget)?;
    let micro_png = microstructure_png(&src, &base, &raw.geometry)?;
    Ok(Prepared { src, raw, job, micro_png, out, plane })
}

/// Runs the preprocessor for one PREP file.
pub fn mesh(config: &Path, out: Option<PathBuf>, budget: Budget) -> Result<ExitCode> {
    let Prepared { src, raw, job, micro_png, out, plane } = prepare(config, out, budget)?;
    let mut band_report = None;
    let (result, target) = match &job {
        Job::Pipeline(cfg) => {
            let target = match &cfg.source {
                PrepSource::Single { fraction, .. } => Some(*fraction),
                PrepSource::Generate(g) => Some(g.target_fraction),
                _ => None,
            };
            (pipeline::run(cfg), target)
        }
        Job::Specimen(cfg, cohesive) => (run_specimen(cfg, cohesive.as_ref(), raw.output.rcm), None),
        Job::Band(cfg) => {
            let r = run_band(cfg, raw.output.rcm).map(|(out, band)| {
                band_report = Some(band);
                out
            });
            (r, Some(cfg.fraction))
        }
    };
    let res = match result {
        Ok(r) => r,
        Err(e) => return Err(pre_error(&src, explain_mesh_failure(e, &job, &out)).into()),
    };
    let mut written: Vec<String> = Vec::new();
    let mut save = |p: PathBuf, r: Result<(), PreError>| -> Result<()> {
        r?;
        written.push(p.display().to_string());
        Ok(())
    };
    if let (Some((path, px)), Some(m)) = (micro_png, &res.microstructure) {
        let r = pipeline::write_microstructure_png(&path, m, px);
        save(path, r)?;
    }
    let r = multifrac::io::write_inp_file(&out, &res.mesh, plane).map_err(PreError::from);
    save(out.clone(), r)?;
    for (on, ext) in [(raw.output.vtu, "vtu"), (raw.output.msh, "msh")] {
        if on {
            let p = out.with_extension(ext);
            let r = pipeline::export_mesh(&p, &res.mesh, plane);
            save(p, r)?;
        }
    }
    if let Some(seg) = &res.segmentation {
        let p = with_suffix(&out, "_particles.csv");
        let r = std::fs::write(&p, particles_csv(seg)).map_err(|e| PreError::Image { path: p.display().to_string(), message: e.to_string() });
        save(p, r)?;
        let p = with_suffix(&out, "_size_distribution.csv");
        let r = std::fs::write(&p, distribution_csv(&size_distribution(seg))).map_err(|e| PreError::Image { path: p.display().to_string(), message: e.to_string() });
        save(p, r)?;
    }
    if raw.output.png {
        let p = with_suffix(&out, "_mesh.png");
        let r = pipeline::write_mesh_png(&p, &res.mesh, FIGURE_PX);
        save(p, r)?;
        if let (Some(seg), Job::Pipeline(PrepConfig { source: PrepSource::Image { path, .. }, .. })) = (&res.segmentation, &job) {
            let p = with_suffix(&out, "_segmentation.png");
            let r = pipeline::write_segmentation_png(&p, path, seg);
            save(p, r)?;
        }
    }
    let stats = particle_stats(&res.mesh);
    let fraction = stats.fraction;
    let generated = res.microstructure.as_ref().map(|m| (m.particles.len(), crossing_border(m)));
    let particles = match generated {
        Some((n, k)) if k > 0 => format!("{}; generated {n}, {k} of them crossing the border", stats.describe()),
        _ => stats.describe(),
    };
    eprintln!("multifrac mesh: {} (kind = \"{}\")", src.path, raw.geometry.kind());
    if let (Some(seg), Job::Pipeline(PrepConfig { source: PrepSource::Image { segment, .. }, .. })) = (&res.segmentation, &job) {
        segmentation_report(seg, segment, raw.output.png.then(|| with_suffix(&out, "_segmentation.png")));
    }
    if let Some(b) = &band_report {
        let band_fraction = b.particles.iter().map(|p| p.area()).sum::<f64>() / b.band.area();
        eprintln!(
            "  band: {}×{} cells in [{}, {}]×[{}, {}], {particles} particles, area fraction {band_fraction:.4} (target {}); {} band triangles; {} grid triangles split into fans; {} BandEdge interfaces",
            b.cells[0], b.cells[1], b.band.x0, b.band.x1, b.band.y0, b.band.y1, target.unwrap_or(0.0), b.band_triangles, b.split_outside, b.band_edge
        );
    } else if !matches!(raw.geometry, Geometry::Specimen(_)) {
        let t = target.map(|t| format!(" (target {t})")).unwrap_or_default();
        eprintln!("  particles: {particles}, area fraction {fraction:.4}{t}");
    }
    report(&res, &written, raw.mesh.as_ref().and_then(|m| m.periodic).unwrap_or(false));
    Ok(ExitCode::SUCCESS)
}

/// The microstructures of per-point RVE realizations (`[rve.NAME] generate = …, seed = …` in a
/// run config): the PREP file of kind "generate" meshed once per seed, in parallel. Its own
/// `seed` and `image` are not used (the run gives the seeds; no figure is written per point).
pub fn generate_realizations(config: &Path, seeds: &[u64]) -> Result<Vec<Mesh>, BadInput> {
    let (src, raw) = read_prep(config)?;
    let Geometry::Generate(g) = &raw.geometry else {
        return Err(src.error("geometry", "kind", format!("\"{}\": per-point realizations need a PREP file of kind = \"generate\"", raw.geometry.kind())));
    };
    for (key, set) in [("seed", g.seed.is_some()), ("image", g.image.is_some())] {
        if set {
            eprintln!("warning: {}: [geometry] {key} is not used for per-point realizations (point k of the run uses the run's seed + k)", src.path);
        }
    }
    if raw.band.is_some() {
        return Err(src.error("band", "", "only used by kind = \"specimen\""));
    }
    let cohesive = cohesive_config(&src, &raw.cohesive, "generate")?;
    let generator = generator_config(&src, g, Budget::default())?;
    let mesh = mesh_config(&src, raw.mesh.as_ref())?;
    check_element_budget(&src, "mesh", generator.width * generator.height, mesh.max_size, Budget::default())?;
    seeds
        .par_iter()
        .map(|&seed| {
            let cfg = PrepConfig {
                source: PrepSource::Generate(GeneratorConfig { seed, ..generator.clone() }),
                mesh: mesh.clone(),
                cohesive: cohesive.clone(),
                renumber: raw.output.rcm,
            };
            pipeline::run(&cfg).map(|out| out.mesh).map_err(|e| {
                let e = pre_error(&src, e);
                BadInput { problem: format!("{} (realization with seed {seed})", e.problem), ..e }
            })
        })
        .collect()
}

/// A mesh failure between two segmented particles: the segmentation is redone (cheap) and its
/// particle table and figure written with the two particles marked, so the numbers in the
/// message can be found; the error says where they are.
fn explain_mesh_failure(e: PreError, job: &Job, out: &Path) -> PreError {
    let (PreError::ParticlesTooClose { a, b, at, what, gap }, Job::Pipeline(PrepConfig { source: PrepSource::Image { path, segment }, mesh, .. })) = (&e, job) else {
        return e;
    };
    let Ok(seg) = multifrac_pre::segment::segment_file_for_mesh(path, segment, mesh.min_boundary_segments, mesh.max_size) else {
        return e;
    };
    let (csv, png) = (with_suffix(out, "_particles.csv"), with_suffix(out, "_segmentation.png"));
    let wrote_csv = std::fs::write(&csv, particles_csv(&seg)).is_ok();
    let wrote_png = pipeline::write_segmentation_png_marked(&png, path, &seg, &[a - 1, b - 1]).is_ok();
    let files = match (wrote_csv, wrote_png) {
        (true, true) => format!("; the particles are listed in {} and marked yellow in {}", csv.display(), png.display()),
        (true, false) => format!("; the particles are listed in {}", csv.display()),
        _ => String::new(),
    };
    PreError::ParticlesTooClose { a: *a, b: *b, at: *at, what: what.clone(), gap: format!("{gap}{files}") }
}

/// Bins of the equivalent-diameter distribution.
const SIZE_BINS: usize = 8;

/// One bin of the size distribution: `[from, to)` in D_eq (the last bin includes `to`),
/// particle count and summed particle area.
struct SizeBin {
    from: f64,
    to: f64,
    count: usize,
    area: f64,
}

/// Equal-width bins of the equivalent diameter between its smallest and largest value.
fn size_distribution(seg: &Segmentation) -> Vec<SizeBin> {
    let d: Vec<f64> = seg.particles.iter().map(|p| p.d_eq).collect();
    let (lo, hi) = d.iter().fold((f64::INFINITY, 0.0f64), |(a, b), &x| (a.min(x), b.max(x)));
    let n = if hi > lo { SIZE_BINS } else { 1 };
    let width = (hi - lo) / n as f64;
    let mut bins: Vec<SizeBin> =
        (0..n).map(|k| SizeBin { from: lo + k as f64 * width, to: if k + 1 == n { hi } else { lo + (k + 1) as f64 * width }, count: 0, area: 0.0 }).collect();
    for p in &seg.particles {
        let k = if width > 0.0 { (((p.d_eq - lo) / width) as usize).min(n - 1) } else { 0 };
        bins[k].count += 1;
        bins[k].area += p.area;
    }
    bins
}

fn distribution_csv(bins: &[SizeBin]) -> String {
    let total: f64 = bins.iter().map(|b| b.area).sum();
    let mut s = String::from("d_eq_from,d_eq_to,count,area,area_share\n");
    for b in bins {
        s += &format!("{:.6e},{:.6e},{},{:.6e},{:.4}\n", b.from, b.to, b.count, b.area, if total > 0.0 { b.area / total } else { 0.0 });
    }
    s
}

/// One row per particle, `id` = its number in warnings and errors (input order, from 1).
fn particles_csv(seg: &Segmentation) -> String {
    let mut s = String::from("id,x,y,area,region_area,area_px,d_eq,solidity,touches_border,flags\n");
    for (k, p) in seg.particles.iter().enumerate() {
        let flags: Vec<&str> = p.flags.iter().map(|f| f.name()).collect();
        s += &format!(
            "{},{:.6e},{:.6e},{:.6e},{:.6e},{},{:.6e},{:.4},{},{}\n",
            k + 1,
            p.centroid[0],
            p.centroid[1],
            p.area,
            p.region_area,
            p.area_px,
            p.d_eq,
            p.solidity,
            p.touches_border,
            flags.join(";")
        );
    }
    s
}

/// A length or area with 4 significant digits, plain when that reads well.
fn num(x: f64) -> String {
    let a = x.abs();
    if a == 0.0 || (1e-3..1e5).contains(&a) {
        let digits = if a == 0.0 { 3 } else { (3 - a.log10().floor() as i32).max(0) as usize };
        format!("{x:.digits$}")
    } else {
        format!("{x:.3e}")
    }
}

/// Segmentation summary, size distribution table and one warning per flagged particle.
fn segmentation_report(seg: &Segmentation, cfg: &SegmentConfig, png: Option<PathBuf>) {
    let how = match cfg.threshold {
        Threshold::Otsu => format!("Otsu threshold {:.3}", seg.threshold),
        Threshold::Fixed(t) => format!("threshold {t:.3}"),
        Threshold::Adaptive { window_px, offset } => format!("adaptive threshold (window {window_px} px, offset {offset})"),
    };
    let how = match seg.auto_choice {
        Some(AutoChoice::Adaptive { window_px }) => format!("adaptive threshold (window {window_px:.0} px, offset {ADAPTIVE_OFFSET})"),
        _ => how,
    };
    let bg = match (seg.auto_choice, seg.background_radius_px) {
        (Some(AutoChoice::Background { radius_px }), _) => format!(", background corrected (radius {radius_px} px)"),
        (None, Some(r)) => format!(", background corrected (radius {r} px)"),
        _ => String::new(),
    };
    let bg = if seg.auto_choice.is_some() {
        format!("{bg}, chosen automatically because Otsu alone flagged more particles or found fewer (background_radius_px or threshold to choose, background_radius_px = 0 for Otsu alone)")
    } else {
        bg
    };
    eprintln!(
        "  image: {}×{} px, {how}{bg}; {} particles kept, {} specks removed (< min_area), {} small regions removed (< {} × the median area); {} hole pixels filled, {} pixels cut between touching particles; gap {}{}",
        seg.image_size[0],
        seg.image_size[1],
        seg.particles_found,
        seg.specks_removed,
        seg.small_removed,
        cfg.min_area_rel,
        seg.holes_filled_px,
        seg.split_line_px,
        num(seg.gap),
        if cfg.min_gap.is_some() { "" } else { " (default)" }
    );
    let d: Vec<f64> = seg.particles.iter().map(|p| p.d_eq).collect();
    let mut sorted = d.clone();
    sorted.sort_by(f64::total_cmp);
    let med = sorted[sorted.len() / 2];
    eprintln!(
        "  particle size: area median {}; equivalent diameter D_eq min {}, median {}, mean {}, max {}",
        num(seg.median_area()),
        num(sorted[0]),
        num(med),
        num(d.iter().sum::<f64>() / d.len() as f64),
        num(sorted[sorted.len() - 1])
    );
    let bins = size_distribution(seg);
    let total: f64 = bins.iter().map(|b| b.area).sum();
    eprintln!("    {:>10} {:>10} {:>6} {:>11}", "D_eq from", "to", "count", "area share");
    for b in &bins {
        eprintln!("    {:>10} {:>10} {:>6} {:>11.3}", num(b.from), num(b.to), b.count, if total > 0.0 { b.area / total } else { 0.0 });
    }
    let flagged = seg.flagged();
    let median_area = seg.median_region_area();
    for &k in &flagged {
        let p = &seg.particles[k];
        let why: Vec<String> = p
            .flags
            .iter()
            .map(|f| match f {
                multifrac_pre::segment::Flag::Large => format!("large ({:.1} × the median area)", p.region_area / median_area),
                multifrac_pre::segment::Flag::Small => format!("small ({:.2} × the median area)", p.region_area / median_area),
                multifrac_pre::segment::Flag::LowSolidity => format!("low solidity {:.2} (touching particles or ragged matrix?)", p.solidity),
                multifrac_pre::segment::Flag::BorderRegion => "a large region at the image border (brighter background?)".to_string(),
                multifrac_pre::segment::Flag::Shrunk => {
                    format!("shrunk to {:.0} % of its region's area (to keep the gap to a neighbour it overlapped, or by convexing)", 100.0 * p.area / p.region_area)
                }
            })
            .collect();
        eprintln!("  warning: particle {} at ({:.4}, {:.4}): {}", k + 1, p.centroid[0], p.centroid[1], why.join("; "));
    }
    if !flagged.is_empty() {
        let marked = png.map(|p| format!(" (marked yellow in {})", p.display())).unwrap_or_default();
        eprintln!("  warning: {} of {} particles are doubtful{marked}: check the segmentation before using this mesh", flagged.len(), seg.particles.len());
        let uneven = seg.particles.iter().any(|p| p.flags.iter().any(|f| matches!(f, multifrac_pre::segment::Flag::BorderRegion | multifrac_pre::segment::Flag::Large)));
        if uneven && seg.background_radius_px.is_none() {
            // About 1.5 × the diameter of a typical (unflagged) particle, in pixels.
            let px = (seg.pixel_size[0] * seg.pixel_size[1]).sqrt();
            let typical: Vec<f64> = seg.particles.iter().filter(|p| p.flags.is_empty()).map(|p| p.d_eq).collect();
            let dmax = typical.iter().copied().fold(0.0, f64::max);
            if dmax > 0.0 {
                eprintln!(
                    "  hint: uneven lighting makes background look like particles; try background_radius_px = {:.0} (about the largest particle diameter in pixels) or threshold = \"adaptive\"",
                    1.2 * dmax / px
                );
            }
        }
    }
}

/// Path and pixel width of the generated microstructure's PNG (`image`, `image_pixel_size`).
fn microstructure_png(src: &Source, base: &Path, g: &Geometry) -> Result<Option<(PathBuf, u32)>, BadInput> {
    let Geometry::Generate(g) = g else { return Ok(None) };
    let Some(img) = &g.image else { return Ok(None) };
    // Checked here: the image writer picks the format by extension and would fail only after
    // meshing, with a message that names no config line.
    if !Path::new(img).extension().is_some_and(|e| e.eq_ignore_ascii_case("png")) {
        return Err(src.error("geometry", "image", format!("\"{img}\": expected a .png file name")));
    }
    let width = g.width;
    let px = g.image_pixel_size.unwrap_or(width / 512.0);
    let n = (width / px).round();
    if !(px.is_finite() && px > 0.0 && (2.0..=16384.0).contains(&n)) {
        return Err(src.error("geometry", "image_pixel_size", format!("{px}: expected a number > 0 giving 2 to 16384 pixels across the width {width}")));
    }
    let path = base.join(img);
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty() && !d.is_dir()) {
        return Err(src.error("geometry", "image", format!("\"{img}\": the directory {} does not exist (the microstructure image is written there)", dir.display())));
    }
    Ok(Some((path, n as u32)))
}

/// `dir/stem.inp` → `dir/stem<suffix>`.
fn with_suffix(path: &Path, suffix: &str) -> PathBuf {
    let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    path.with_file_name(format!("{stem}{suffix}"))
}

/// Mesh, interface and renumbering summary on stderr.
fn report(res: &PrepOutput, written: &[String], periodic: bool) {
    let s = &res.stats;
    eprintln!(
        "  mesh: {} triangles; angle min {:.1}°, smallest angle per triangle mean {:.1}°; size min {:.4} mean {:.4} max {:.4}; neighbour size ratio max {:.2} mean {:.2}",
        s.num_triangles, s.min_angle_deg, s.mean_min_angle_deg, s.min_size, s.mean_size, s.max_size, s.max_neighbour_ratio, s.mean_neighbour_ratio
    );
    let c = &s.conditioning;
    if c.vertices_moved > 0 || c.particles_dropped > 0 {
        eprintln!(
            "  outline conditioning (angles ≥ min_angle_deg at the border): {} vertices moved, {} particles dropped, particle area change {:+.3e}",
            c.vertices_moved, c.particles_dropped, c.area_change
        );
    }
    if periodic {
        eprintln!("  periodic: opposite edges carry matching nodes; {} particle border vertices moved onto their image's", c.border_vertices_paired);
        if c.border_vertices_unpaired > 0 {
            eprintln!(
                "  periodic: warning: {} particle border vertices have no partner on the opposite edge (the microstructure is not periodic there)",
                c.border_vertices_unpaired
            );
        }
    }
    match &res.cohesive {
        Some(c) => eprintln!(
            "  cohesive: {} Cohesive, {} Adhesive, {} ParticleCohesive ({} zone elements; nodes {} → {})",
            c.cohesive, c.adhesive, c.particle_cohesive, c.zone_elements, c.nodes_before, c.nodes_after
        ),
        None => eprintln!("  cohesive: none"),
    }
    let n = res.mesh.num_nodes();
    match &res.rcm {
        Some(r) => eprintln!("  nodes: {n} ({} DOFs); RCM bandwidth {} → {}", 2 * n, r.bandwidth_before, r.bandwidth_after),
        None => eprintln!("  nodes: {n} ({} DOFs); not renumbered", 2 * n),
    }
    eprintln!("  wrote: {}", written.join(", "));
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `name` → serde's "expected one of `a`, `b`, …" for an unknown variant of `T`.
    fn serde_variants<T: serde::de::DeserializeOwned + std::fmt::Debug>() -> String {
        let e = toml::from_str::<T>("not_a_variant = {}").unwrap_err();
        let m = e.message();
        m[m.find("expected").unwrap_or_else(|| panic!("{m}"))..].to_string()
    }

    /// Source: serde's own variant list of the two enums. Expected: [`KINDS`] and
    /// [`SPECIMENS`] (used for the messages when a tag is missing) name the same variants in the
    /// same order, so a new variant cannot be left out of them.
    #[test]
    fn tag_lists_match_the_enums() {
        let listed = |names: &[&str]| format!("expected one of {}", names.iter().map(|n| format!("`{n}`")).collect::<Vec<_>>().join(", "));
        assert_eq!(serde_variants::<Geometry>(), listed(&KINDS));
        assert_eq!(serde_variants::<SpecimenGeometry>(), listed(&SPECIMENS));
    }
}
