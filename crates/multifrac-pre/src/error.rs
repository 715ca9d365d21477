//! Errors of the preprocessor. Every variant names the key, file or entity at fault.
use std::fmt;
use thiserror::Error;

/// Everything that can go wrong between a configuration and a mesh.
#[derive(Debug, Error)]
pub enum PreError {
    /// A configuration value is not admissible; `problem` says what it is and what was expected.
    #[error("invalid value for `{param}`: {problem}")]
    InvalidValue { param: Param, problem: BadValue },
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
    Mesh(MeshingFailure),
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
    InvalidMesh(InputMeshProblem),
}

/// Why the mesher could not mesh a geometry. Particles are numbered from 1 in input order.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum MeshingFailure {
    /// A particle outline with fewer than three vertices.
    #[error("particle {particle} has {vertices} vertices (need ≥ 3)")]
    TooFewVertices { particle: usize, vertices: usize },
    /// A particle vertex outside the RVE rectangle.
    #[error("particle {particle} has a vertex outside the RVE at ({}, {})", at[0], at[1])]
    VertexOutside { particle: usize, at: [f64; 2] },
    /// A particle's boundary crosses the RVE border (no other particle is involved).
    #[error("boundary of particle {particle} crosses the RVE border near ({:.6}, {:.6})", at[0], at[1])]
    CrossesBorder { particle: usize, at: [f64; 2] },
    /// The triangulator rejected a vertex (a coordinate too small or too large for it).
    #[error("inserting ({}, {}): {reason}", at[0], at[1])]
    Insertion { at: [f64; 2], reason: spade::InsertionError },
    /// The Delaunay refinement stopped before meeting the angle and area limits.
    #[error("Delaunay refinement did not complete (input angles too small?)")]
    RefinementIncomplete,
    /// The graded size field was still violated after `passes` refinement passes.
    #[error("size field not met after {passes} refinement passes")]
    SizeFieldNotMet { passes: usize },
    /// A triangle below the angle limit that no pair of close particles explains.
    #[error("a triangle near ({:.6}, {:.6}) has a {angle_deg:.2}° angle, below mesh.min_angle_deg = {min_angle_deg}", at[0], at[1])]
    SmallAngle { at: [f64; 2], angle_deg: f64, min_angle_deg: f64 },
    /// Meshing with mirrored border nodes did not make opposite edges match.
    #[error("periodic border: opposite edges still differ after {passes} meshing passes")]
    PeriodicBorderUnmatched { passes: usize },
    /// `mesh.periodic = true`, but the solver's own pairing of border nodes fails on the mesh.
    #[error("mesh.periodic = true, but the mesh cannot carry them: {0}")]
    PeriodicTies(multifrac::periodic::PeriodicError),
}

/// Why an input mesh (imported, or a specimen template) cannot be used. Labels are the mesh's.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum InputMeshProblem {
    /// Cohesive insertion needs a mesh of triangles only.
    #[error("element {label} is already cohesive; insertion needs a triangle mesh")]
    AlreadyCohesive { label: u64 },
    /// An element set that names an element index the mesh does not have.
    #[error("element set `{set}` refers to element index {index} ≥ {cells}")]
    SetIndexOutOfRange { set: String, index: usize, cells: usize },
    /// An edge shared by more than two triangles (a non-manifold mesh).
    #[error("edge between node labels {a} and {b} is shared by {triangles} triangles")]
    NonManifoldEdge { a: u64, b: u64, triangles: usize },
    /// A template element that is not a triangle.
    #[error("template element {label} is not a triangle")]
    NotATriangle { label: u64 },
    /// A node set with a node where the band replaces the grid.
    #[error("node set `{set}` has a node at ({}, {}) inside the band, where the grid is replaced", at[0], at[1])]
    NodeSetInBand { set: String, at: [f64; 2] },
}

impl PreError {
    /// The same error with a parameter of `from` reported under `to` (a config reused inside
    /// another, e.g. the single-particle cell of a band).
    pub fn rescoped(self, from: Scope, to: Scope) -> PreError {
        match self {
            PreError::InvalidValue { param, problem } if param.scope == from => PreError::InvalidValue { param: Param { scope: to, ..param }, problem },
            e => e,
        }
    }
}

/// The configuration a parameter belongs to (the prefix of its key).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scope {
    /// [`crate::mesher::MeshConfig`].
    Mesh,
    /// The rectangle of a [`crate::mesher::Geometry`].
    Rect,
    /// [`crate::generate::GeneratorConfig`].
    Generate,
    /// [`crate::generate::single_particle`].
    Single,
    /// [`crate::segment::SegmentConfig`].
    Image,
    /// A particle-free RVE.
    Homogeneous,
    /// [`crate::templates::TemplateConfig`].
    Template,
    /// [`crate::band::BandConfig`].
    Band,
    /// [`crate::cohesive::CohesiveConfig`].
    Cohesive,
}

impl fmt::Display for Scope {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Scope::Mesh => "mesh",
            Scope::Rect => "rect",
            Scope::Generate => "generate",
            Scope::Single => "single",
            Scope::Image => "image",
            Scope::Homogeneous => "homogeneous",
            Scope::Template => "template",
            Scope::Band => "band",
            Scope::Cohesive => "cohesive",
        })
    }
}

/// A configuration parameter: its config and field name, shown as `scope.name`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Param {
    pub scope: Scope,
    pub name: &'static str,
}

impl Param {
    pub const fn new(scope: Scope, name: &'static str) -> Param {
        Param { scope, name }
    }
}

impl fmt::Display for Param {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}.{}", self.scope, self.name)
    }
}

/// What is wrong with a value, with the value and what was expected.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum BadValue {
    /// A real number outside its interval (NaN and ±∞ are outside every interval).
    #[error("{value} is out of range: expected {range}")]
    OutOfRange { value: f64, range: Range },
    /// An integer outside `min..=max` (`max` = `None`: no upper limit).
    #[error("{value} is out of range: expected {}", match max { Some(max) => format!("an integer from {min} to {max}"), None => format!("an integer ≥ {min}") })]
    IntegerOutOfRange { value: u64, min: u64, max: Option<u64> },
    /// The centred particle of a single-particle cell reaches the cell border.
    #[error("{fraction}: the particle's semi-axis {semi_axis:.6} (with the polygon margin) reaches the border of the cell of width {width}: expected a lower fraction or aspect")]
    ParticleDoesNotFit { fraction: f64, semi_axis: f64, width: f64 },
    /// No element centroid of the specimen grid lies inside the band.
    #[error("{band_width}: no element centroid of the grid (spacing ≤ {spacing}) lies in the band: expected a band about the grid spacing wide or more")]
    BandHoldsNoElement { band_width: f64, spacing: f64 },
    /// A cell size that does not tile the band.
    #[error("{cell_size}: expected a divisor of the band width {width} and height {height} (the band holds whole cells)")]
    NotADivisor { cell_size: f64, width: f64, height: f64 },
    /// An empty list of element set names.
    #[error("[] (empty): expected at least one element set name")]
    NoSets,
    /// A band specimen without a band width.
    #[error("not set: a band specimen needs a band width (the band holds the microstructure)")]
    NoBandWidth,
    /// A notch in a band specimen (the band would contain it).
    #[error("a notch of width {width} and depth {depth}: expected no notch with a microstructure band (the band would contain it)")]
    NotchInBand { width: f64, depth: f64 },
    /// A Delaunay-meshed template under a band (the band replaces the grid elements of its set).
    #[error("delaunay: expected the structured grid with a microstructure band (the band replaces the elements of its set)")]
    UnstructuredBandTemplate,
}

/// An interval of admissible real values; infinite bounds are open.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Range {
    pub lo: f64,
    pub hi: f64,
    pub lo_closed: bool,
    pub hi_closed: bool,
    /// What `hi` is when it follows from other parameters (`"span"` for a notch width).
    pub hi_is: Option<&'static str>,
}

impl Range {
    /// `[lo, hi]`.
    pub const fn closed(lo: f64, hi: f64) -> Range {
        Range { lo, hi, lo_closed: true, hi_closed: true, hi_is: None }
    }

    /// `(lo, hi)`.
    pub const fn open(lo: f64, hi: f64) -> Range {
        Range { lo, hi, lo_closed: false, hi_closed: false, hi_is: None }
    }

    /// `(0, ∞)`.
    pub const fn positive() -> Range {
        Range::open(0.0, f64::INFINITY)
    }

    /// `[lo, ∞)`.
    pub const fn at_least(lo: f64) -> Range {
        Range { lo, hi: f64::INFINITY, lo_closed: true, hi_closed: false, hi_is: None }
    }

    /// The same interval with the upper bound named (it depends on other parameters).
    pub const fn hi_is(self, name: &'static str) -> Range {
        Range { hi_is: Some(name), ..self }
    }

    /// Whether `v` is finite and inside.
    pub fn contains(&self, v: f64) -> bool {
        let above = if self.lo_closed { v >= self.lo } else { v > self.lo };
        let below = if self.hi_closed { v <= self.hi } else { v < self.hi };
        v.is_finite() && above && below
    }
}

impl fmt::Display for Range {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.hi == f64::INFINITY {
            return write!(f, "a finite number {} {}", if self.lo_closed { "≥" } else { ">" }, self.lo);
        }
        let (l, r) = (if self.lo_closed { '[' } else { '(' }, if self.hi_closed { ']' } else { ')' });
        match self.hi_is {
            Some(name) => write!(f, "a number in {l}{}, {name} = {}{r}", self.lo, self.hi),
            None => write!(f, "a number in {l}{}, {}{r}", self.lo, self.hi),
        }
    }
}

/// Checks `v ∈ range` and names `param` on failure.
pub(crate) fn check(param: Param, v: f64, range: Range) -> Result<(), PreError> {
    if range.contains(v) {
        Ok(())
    } else {
        Err(PreError::InvalidValue { param, problem: BadValue::OutOfRange { value: v, range } })
    }
}

/// Checks `v > 0` and finite.
pub(crate) fn check_positive(param: Param, v: f64) -> Result<(), PreError> {
    check(param, v, Range::positive())
}

/// Checks `min <= v <= max` for an integer (`max` = `None`: no upper limit).
pub(crate) fn check_integer(param: Param, v: u64, min: u64, max: Option<u64>) -> Result<(), PreError> {
    if v >= min && max.is_none_or(|max| v <= max) {
        Ok(())
    } else {
        Err(PreError::InvalidValue { param, problem: BadValue::IntegerOutOfRange { value: v, min, max } })
    }
}

/// The error for `param` with `problem`.
pub(crate) fn invalid(param: Param, problem: BadValue) -> PreError {
    PreError::InvalidValue { param, problem }
}
