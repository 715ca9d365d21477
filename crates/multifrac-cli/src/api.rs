//! The library API of multifrac: config files → validated runs → results. The `multifrac`
//! binary is a thin layer over it (flags, printing, exit codes) and so will be a Python binding.
//!
//! - [`Run::from_path`] / [`Run::from_str`] read a run config and validate it into the model,
//!   its loads and settings, solving no linked RVE (`multifrac check` stops here and prints
//!   [`Run::spec`]); [`Run::execute`] builds the RVE pool and runs into a results directory.
//! - [`homogenize`]: the virgin C* of an RVE file; [`check_rve`] validates the file without a solve.
//! - [`drive`]: one material point through a history, as CSV.
//! - [`mesh`]: the preprocessor; [`check_prep`] validates a PREP file without meshing.
//!
//! Every failure is an [`Error`]; [`exit_code`] is the binary's exit-code policy over its
//! variants: 2 for input the user must fix (the message names the file, the line or key and what
//! was expected), 1 for a run or command that could not finish.
//!
//! ```
//! use multifrac_cli::api::{exit_code, homogenize, HomogenizeOptions, Run};
//! use std::path::Path;
//!
//! let examples = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/fe2_vs_dns");
//! // Validate an FE² config: meshes, materials, RVEs and model; nothing is solved.
//! let run = Run::from_path(&examples.join("fe2_small.toml")).unwrap();
//! let spec = run.spec();
//! assert_eq!(spec.kind, "fe2");
//! assert_eq!(spec.dofs, 2 * spec.nodes);
//!
//! // The same config as a value, with a misspelt key: bad input (exit code 2) naming the key.
//! let text = std::fs::read_to_string(examples.join("fe2_small.toml")).unwrap().replace("steps = 9", "stepz = 9");
//! let err = Run::from_str(&text, &examples).err().unwrap();
//! assert_eq!(exit_code(&err), 2);
//! assert!(err.to_string().contains("stepz"), "{err}");
//!
//! // The RVE's virgin tangent.
//! let h = homogenize(&examples.join("rve_small.toml"), &HomogenizeOptions::default()).unwrap();
//! assert!(h.c[0][0] > 0.0);
//! ```
use crate::config::{base_dir, read_rve_file};
use crate::input::{BadInput, Source};
use crate::run_config::{self, Validated};
use multifrac::homogenize::{isotropic_projection, BoundaryCondition, RveDefinition, TangentMethod};
use multifrac::io::layout;
use multifrac::multiscale::TangentForm;
use multifrac::simulation::{Progress, RunError, Summary};
use multifrac::solver::{PoolError, SolverError};
use multifrac::voigt::{isotropic_moduli, Plane, Strain, Tangent};
use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};

/// Why a command failed. [`exit_code`] maps each variant to the binary's exit code.
#[derive(Debug)]
pub enum Error {
    /// Input the user must fix; the message names the file, the line or key and what was expected.
    BadInput(BadInput),
    /// A step did not converge after every cut-back; the results up to the last converged step
    /// are kept in `dir`, and `summary` says how far the run got.
    NotConverged { dir: PathBuf, summary: Box<Summary> },
    /// The run could not be carried out (writing its results, a checkpoint, the RVE pool).
    Run(RunError),
    /// An RVE solve of [`homogenize`] failed.
    Solve { path: PathBuf, source: SolverError },
    /// Writing or clearing an output file.
    Io { path: PathBuf, source: std::io::Error },
    /// Writing a mesh (`convert`, `tile`).
    Mesh(multifrac::mesh::MeshError),
    /// Writing an output of the preprocessor.
    Prep(multifrac_pre::PreError),
    /// Drawing figures.
    Plot(multifrac_plot::PlotError),
    /// The RVE pool of `config` could not be built: a linked RVE did not solve in its virgin
    /// state, or (MPI) a rank failed.
    Pool { config: String, source: Box<PoolError> },
    /// Standard output could not take the command's output (a full device; a reader that
    /// closed the pipe is `BrokenPipe`, which the binary ends quietly with exit code 0).
    Output(std::io::Error),
    /// A worker rank of an MPI run failed.
    #[cfg(feature = "mpi")]
    Worker(anyhow::Error),
}

impl Error {
    /// The reader of standard output has gone (`… | head -1`): the binary stops quietly with
    /// exit code 0, as Unix tools do.
    pub fn is_closed_pipe(&self) -> bool {
        matches!(self, Error::Output(e) if e.kind() == std::io::ErrorKind::BrokenPipe)
    }
}

/// The exit code of a failed command: 2 for bad input, 1 for a run or command that could not
/// finish (success is 0). The one place of that policy; a new variant must be placed here.
pub fn exit_code(e: &Error) -> u8 {
    match e {
        Error::BadInput(_) => 2,
        // A checkpoint of other inputs (or a damaged one) is the user's to fix, like any bad input.
        Error::Run(RunError::Checkpoint(_)) => 2,
        Error::Run(_) => 1,
        // An RVE of the config that does not solve at zero strain is the config's to fix; a
        // failed MPI rank is not.
        Error::Pool { source, .. } if matches!(**source, PoolError::Distributed(_)) => 1,
        Error::Pool { .. } => 2,
        // An output path the user named that cannot be used is theirs to fix (README: exit 2).
        Error::Io { source, .. } | Error::Mesh(multifrac::mesh::MeshError::Io { source, .. }) if unusable_path(source) => 2,
        // An output file of no mesh format (`convert in.inp out.txt`).
        Error::Mesh(multifrac::mesh::MeshError::UnsupportedFormat { .. }) => 2,
        Error::NotConverged { .. } | Error::Solve { .. } | Error::Io { .. } | Error::Mesh(_) | Error::Prep(_) | Error::Plot(_) => 1,
        // Output that could not be written is never a success (a closed pipe is ended before
        // the exit code is asked for: see `Error::is_closed_pipe`).
        Error::Output(_) => 1,
        #[cfg(feature = "mpi")]
        Error::Worker(_) => 1,
    }
}

/// An I/O error that says the path cannot be used as given (its directory does not exist, it is
/// a directory, it may not be written), as opposed to a write that failed on the way (a full
/// disk, an I/O error of the device): the first is bad input, the second a command that could
/// not finish.
pub fn unusable_path(e: &std::io::Error) -> bool {
    use std::io::ErrorKind::*;
    matches!(e.kind(), NotFound | PermissionDenied | IsADirectory | NotADirectory | ReadOnlyFilesystem | InvalidFilename)
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::BadInput(e) => e.fmt(f),
            Error::NotConverged { dir, summary } => {
                write!(f, "{}: a step did not converge after every cut-back; the results of the {} converged steps are kept", dir.display(), summary.steps_completed)
            }
            Error::Run(e) => e.fmt(f),
            Error::Pool { config, source } => write!(f, "{config}: {source}"),
            Error::Solve { path, source } => write!(f, "{}: RVE solve failed: {source}", path.display()),
            Error::Io { path, source } => write!(f, "cannot write {}: {source}", path.display()),
            Error::Mesh(e) => e.fmt(f),
            Error::Prep(e) => e.fmt(f),
            Error::Plot(e) => e.fmt(f),
            Error::Output(e) => write!(f, "cannot write to standard output: {e}"),
            #[cfg(feature = "mpi")]
            Error::Worker(e) => write!(f, "{e:#}"),
        }
    }
}

impl std::error::Error for Error {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Error::BadInput(_) | Error::NotConverged { .. } => None,
            Error::Run(e) => Some(e),
            Error::Pool { source, .. } => Some(source.as_ref()),
            Error::Solve { source, .. } => Some(source),
            Error::Io { source, .. } => Some(source),
            Error::Mesh(e) => Some(e),
            Error::Prep(e) => Some(e),
            Error::Plot(e) => Some(e),
            Error::Output(e) => Some(e),
            #[cfg(feature = "mpi")]
            Error::Worker(e) => Some(e.as_ref()),
        }
    }
}

impl From<BadInput> for Error {
    fn from(e: BadInput) -> Error {
        Error::BadInput(e)
    }
}

impl From<RunError> for Error {
    fn from(e: RunError) -> Error {
        Error::Run(e)
    }
}

impl From<multifrac_pre::PreError> for Error {
    fn from(e: multifrac_pre::PreError) -> Error {
        Error::Prep(e)
    }
}

/// The API's result; `E` defaults to [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// A run config validated into its model, loads and settings, ready to [`execute`](Run::execute).
pub struct Run {
    validated: Validated,
    /// The config text: copied into the results directory and compared with an earlier run's copy.
    text: String,
}

/// What a validated run holds (`multifrac check` prints it).
#[derive(Debug, Clone, PartialEq)]
pub struct RunSpec {
    /// `"single"` or `"fe2"`.
    pub kind: &'static str,
    pub nodes: usize,
    pub elements: usize,
    /// Unknowns of the global model (two per node).
    pub dofs: usize,
    /// Elements two-way linked to an RVE (FE² integration points).
    pub linked_points: usize,
    /// Prescribed displacement components (one per `ux`/`uy` of each `[[bc]]`).
    pub boundary_conditions: usize,
    /// The most steps the run takes.
    pub steps: usize,
    /// The VTU files the run writes at most (global frames every `vtk_every` steps and the
    /// last, with the watched RVEs' frames), elimination frames not counted.
    pub vtu_files: u64,
}

/// `multifrac check` (and `run`) warn about a run that would write more VTU files than this.
pub const MAX_VTU_FILES: u64 = 10_000;

/// Where and how [`Run::execute`] writes.
#[derive(Debug, Clone, PartialEq)]
pub struct RunOptions {
    /// The results directory.
    pub out: PathBuf,
    /// Continue from the checkpoint in `out`.
    pub resume: bool,
    /// Clear the results of another run found in `out`.
    pub force: bool,
}

impl RunOptions {
    /// A fresh run into `out`.
    pub fn new(out: impl Into<PathBuf>) -> RunOptions {
        RunOptions { out: out.into(), resume: false, force: false }
    }
}

impl Run {
    /// Reads and validates a run config; relative paths in it are relative to its directory.
    pub fn from_path(config: &Path) -> Result<Run> {
        let src = Source::read(config)?;
        Run::from_source(src, &base_dir(config))
    }

    /// Validates a run config given as text; relative paths in it resolve against `base_dir`.
    /// Messages name the config `<config>`.
    pub fn from_str(text: &str, base_dir: &Path) -> Result<Run> {
        Run::from_source(Source::new("<config>", text), base_dir)
    }

    fn from_source(src: Source, base: &Path) -> Result<Run> {
        let validated = run_config::validate(&src, base)?;
        Ok(Run { validated, text: src.text })
    }

    /// What the run holds.
    pub fn spec(&self) -> RunSpec {
        let v = &self.validated;
        let sim = &v.simulation;
        RunSpec {
            kind: v.kind,
            nodes: sim.model.mesh().num_nodes(),
            elements: sim.model.mesh().num_cells(),
            dofs: sim.model.num_dofs(),
            linked_points: v.pool.as_ref().map_or(0, |p| p.len()),
            boundary_conditions: sim.dirichlet.len(),
            steps: sim.settings.steps,
            vtu_files: {
                let frames = (sim.settings.steps / sim.settings.vtk_every.max(1)) as u64;
                frames + 2 + frames * sim.settings.watch.len() as u64
            },
        }
    }

    /// Builds the RVE pool (each linked RVE solved in its virgin state, in parallel) and runs,
    /// writing the results to `options.out`; `progress` is called after every step. A run that
    /// ends on a step that did not converge is [`Error::NotConverged`] (its results are kept).
    pub fn execute(self, options: &RunOptions, progress: &mut dyn FnMut(&Progress)) -> Result<Summary> {
        let pool = |spec: run_config::PoolSpec| spec.in_process();
        self.execute_with(options, pool, progress)
    }

    /// [`Run::execute`] with the pool built by `pool` (the MPI pool of rank 0).
    pub(crate) fn execute_with(
        self,
        options: &RunOptions,
        pool: impl FnOnce(run_config::PoolSpec) -> std::result::Result<Option<Box<dyn multifrac::multiscale::LinkedPool>>, PoolError>,
        progress: &mut dyn FnMut(&Progress),
    ) -> Result<Summary> {
        let out = &options.out;
        if options.resume && options.force {
            return Err(BadInput::arguments("--resume continues the run in the directory, --force clears it: give one of them").into());
        }
        std::fs::create_dir_all(out).map_err(|e| BadInput::in_file(out.display(), format!("cannot create the results directory ({e}): expected a writable directory")))?;
        // One run per results directory: held until this function returns (the lock file stays).
        let _lock = lock_out_dir(out)?;
        if !options.resume {
            prepare_out_dir(out, &self.text, options.force)?;
        }
        if options.resume && !out.join(layout::CHECKPOINT).exists() {
            return Err(BadInput::flag("--resume", format!("{} has no checkpoint.bin (add [checkpoint] every_steps = N to the config)", out.display())).into());
        }
        // RVEs run in parallel; each sparse factorization stays sequential inside.
        multifrac::solver::sequential_factorizations();
        let mut simulation = self.validated.into_simulation(out, options.resume, pool)?;
        if !options.resume {
            let copy = out.join(layout::CONFIG_COPY);
            std::fs::write(&copy, &self.text).map_err(|source| Error::Io { path: copy, source })?;
        }
        let summary = simulation.run(progress)?;
        if summary.status == multifrac::simulation::Status::NotConverged {
            return Err(Error::NotConverged { dir: out.clone(), summary: Box::new(summary) });
        }
        Ok(summary)
    }
}

/// The lock file of a results directory (not a run output: `--force` leaves it).
pub const LOCK_FILE: &str = ".multifrac.lock";

/// Takes the advisory lock of the results directory `out` (`flock` on [`LOCK_FILE`], released
/// by the system when the process ends, however it ends) and writes this process's id into the
/// file. A directory whose lock another process holds is bad input naming that process: a
/// second run would overwrite the first one's results under it, and `--force` does not change
/// that.
fn lock_out_dir(out: &Path) -> Result<std::fs::File> {
    use fs2::FileExt;
    use std::io::{Read, Seek, Write};
    let path = out.join(LOCK_FILE);
    let unusable = |e: std::io::Error| BadInput::in_file(path.display(), format!("cannot open the lock file of the results directory ({e}): expected a writable directory"));
    let mut file = std::fs::OpenOptions::new().read(true).write(true).create(true).truncate(false).open(&path).map_err(unusable)?;
    if let Err(e) = file.try_lock_exclusive() {
        if e.kind() != fs2::lock_contended_error().kind() {
            return Err(unusable(e).into());
        }
        let mut holder = String::new();
        let _ = file.read_to_string(&mut holder);
        let holder = match holder.trim() {
            "" => "another process".to_string(),
            pid => format!("process {pid}"),
        };
        return Err(BadInput::in_file(
            out.display(),
            format!("another multifrac run ({holder}) is writing into this results directory: wait for it to end, or use --out for another directory (--force does not stop a live run)"),
        )
        .into());
    }
    let pid = std::process::id().to_string();
    let written = file.set_len(0).and_then(|()| file.rewind()).and_then(|()| file.write_all(pid.as_bytes())).and_then(|()| file.flush());
    written.map_err(|source| Error::Io { path: path.clone(), source })?;
    Ok(file)
}

/// Makes `out` ready for a fresh run of the config `text`: a directory without results is used
/// as is; the results of an earlier run of the same config (its `config.toml` copy is
/// byte-identical) are cleared, so no file of a longer earlier run survives; the results of
/// another run are refused (bad input) unless `force` clears them. Only files a run writes are
/// removed.
fn prepare_out_dir(out: &Path, text: &str, force: bool) -> Result<()> {
    let unreadable = |e: std::io::Error| BadInput::in_file(out.display(), format!("cannot list the results directory ({e}): expected a readable directory"));
    let entries: Vec<std::fs::DirEntry> = match std::fs::read_dir(out) {
        Ok(rd) => rd.collect::<std::io::Result<_>>().map_err(unreadable)?,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(e) => return Err(unreadable(e).into()),
    };
    let ours: Vec<PathBuf> = entries.iter().filter(|e| layout::is_run_output(&e.file_name().to_string_lossy())).map(|e| e.path()).collect();
    if ours.is_empty() {
        return Ok(());
    }
    let copy = std::fs::read(out.join(layout::CONFIG_COPY)).ok();
    if copy.as_deref() != Some(text.as_bytes()) && !force {
        let what = if copy.is_some() { "its config.toml differs from this run's config" } else { "it has no config.toml" };
        return Err(BadInput::in_file(
            out.display(),
            format!("holds the results of another run ({what}); use --force to clear them, --resume to continue that run, or --out for another directory"),
        )
        .into());
    }
    for path in ours {
        let removed = if path.is_dir() { std::fs::remove_dir_all(&path) } else { std::fs::remove_file(&path) };
        removed.map_err(|source| Error::Io { path: path.clone(), source })?;
    }
    Ok(())
}

/// How the tangent C* of [`homogenize`] is computed and delivered (`--tangent`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum TangentChoice {
    /// Static condensation of the RVE stiffness.
    #[default]
    Condensation,
    /// Finite differences of the averaged stress (the cross-check).
    Probing,
    /// Condensation, then the two-parameter isotropic fit (eqs. 4.9–4.15).
    Isotropic,
}

impl TangentChoice {
    /// The spelling of the flag and of the JSON output.
    pub fn name(self) -> &'static str {
        match self {
            TangentChoice::Condensation => "condensation",
            TangentChoice::Probing => "probing",
            TangentChoice::Isotropic => "isotropic",
        }
    }
}

/// Options of [`homogenize`] (the flags of `multifrac homogenize`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HomogenizeOptions {
    pub tangent: TangentChoice,
    /// Overrides the RVE file's `bc`.
    pub bc: Option<BoundaryCondition>,
    /// Time step of the virgin evaluation (a viscoelastic cohesive law's initial stiffness depends on it).
    pub dt: f64,
}

impl Default for HomogenizeOptions {
    fn default() -> HomogenizeOptions {
        HomogenizeOptions { tangent: TangentChoice::Condensation, bc: None, dt: 1.0 }
    }
}

/// The virgin RVE's homogenized response (`multifrac homogenize` prints it as JSON).
#[derive(Debug, Clone, PartialEq)]
pub struct Homogenized {
    /// C* in Voigt notation (rows and columns xx, yy, xy), always the anisotropic one (so that
    /// `multifrac bifurcation` of the output sees the directional softening).
    pub c: [[f64; 3]; 3],
    /// With [`TangentChoice::Isotropic`]: the isotropic fit of C* (what a run's global model gets).
    pub c_isotropic: Option<[[f64; 3]; 3]>,
    pub area: f64,
    /// Area fraction of each element set.
    pub volume_fractions: BTreeMap<String, f64>,
    pub plane: Plane,
    /// `condensation`, `probing`, `isotropic`, or `inverse_compliance` (traction BC).
    pub tangent: &'static str,
    pub bc: BoundaryCondition,
    pub dt: f64,
    /// With [`TangentChoice::Isotropic`]: bulk and shear moduli, and E*, ν* of the plane idealization.
    pub isotropic: Option<IsotropicFit>,
    /// The border seams of a periodic RVE with `border_cohesive`.
    pub border_cohesive: Option<BorderSeams>,
}

/// The isotropic fit of C* (eqs. 4.10–4.13).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IsotropicFit {
    pub bulk: f64,
    pub shear: f64,
    pub e: f64,
    pub nu: f64,
}

/// The cohesive seams across a periodic RVE's border.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BorderSeams {
    pub seams: usize,
    /// Seams per interface: matrix–matrix, matrix–particle, particle–particle.
    pub by_interface: [usize; 3],
    pub ghost_nodes: usize,
    /// Border nodes tied to their periodic image (particles whole across the border).
    pub tied_nodes: usize,
    /// Label of the node whose displacement fixes the rigid motion.
    pub anchor_node: u64,
}

impl Homogenized {
    /// The JSON object `multifrac homogenize` prints.
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::json!({
            "C": self.c,
            "C_isotropic": self.c_isotropic,
            "area": self.area,
            "volume_fractions": self.volume_fractions,
            "plane": if self.plane == Plane::Strain { "strain" } else { "stress" },
            "tangent": self.tangent,
            "bc": self.bc.name(),
            "dt": self.dt,
            "isotropic": self.isotropic.map(|i| serde_json::json!({ "bulk": i.bulk, "shear": i.shear, "E": i.e, "nu": i.nu })),
            "border_cohesive": self.border_cohesive.map(|b| serde_json::json!({
                "seams": b.seams,
                "matrix_matrix": b.by_interface[0],
                "matrix_particle": b.by_interface[1],
                "particle_particle": b.by_interface[2],
                "ghost_nodes": b.ghost_nodes,
                "tied_nodes": b.tied_nodes,
                "anchor_node": b.anchor_node,
            })),
        })
    }
}

/// An RVE file validated (`multifrac homogenize`'s checks, no solve).
#[derive(Debug, Clone, PartialEq)]
pub struct RveSpec {
    pub nodes: usize,
    pub elements: usize,
    pub bc: BoundaryCondition,
    pub area: f64,
}

/// Reads an RVE file and checks the options against it.
fn rve_definition(rve: &Path, options: &HomogenizeOptions) -> Result<RveDefinition> {
    let dt = options.dt;
    if !(dt > 0.0 && dt.is_finite()) {
        return Err(BadInput::flag(format!("--dt {dt}"), "expected a finite time step > 0").into());
    }
    let mut def = read_rve_file(rve)?;
    if let Some(bc) = options.bc {
        def = def.with_boundary_condition(bc).map_err(|e| BadInput::in_file(rve.display(), format!("--bc: {e}")))?;
    }
    if def.boundary_condition() == BoundaryCondition::Traction && options.tangent != TangentChoice::Condensation {
        return Err(BadInput::flag(
            format!("--tangent {}", options.tangent.name()),
            "with bc = traction C* is the inverse of the stress-driven compliance (three unit-stress solves); probing applies to the strain-driven BCs",
        )
        .into());
    }
    Ok(def)
}

/// Validates an RVE file under `options` and builds its RVE model, without a solve.
pub fn check_rve(rve: &Path, options: &HomogenizeOptions) -> Result<RveSpec> {
    let def = rve_definition(rve, options)?;
    if def.boundary_condition() == BoundaryCondition::Traction {
        def.stress_driven().map_err(|e| BadInput::in_file(rve.display(), e))?;
    } else {
        def.instantiate();
    }
    Ok(RveSpec { nodes: def.mesh().num_nodes(), elements: def.mesh().num_cells(), bc: def.boundary_condition(), area: def.area() })
}

/// The virgin C* of the RVE file `rve`.
pub fn homogenize(rve: &Path, options: &HomogenizeOptions) -> Result<Homogenized> {
    let def = rve_definition(rve, options)?;
    let dt = options.dt;
    let solve_failed = |source: SolverError| Error::Solve { path: rve.to_path_buf(), source };
    let traction = def.boundary_condition() == BoundaryCondition::Traction;
    // Uniform traction standalone is stress-driven: C* = (dε̄/dσ̄)⁻¹ from unit stresses.
    let c: Tangent = if traction {
        let mut r = def.stress_driven().map_err(|e| BadInput::in_file(rve.display(), e))?;
        r.solve(&multifrac::voigt::Stress::zeros(), dt).map_err(solve_failed)?;
        r.tangent().map_err(solve_failed)?
    } else {
        let mut r = def.instantiate();
        r.set_tangent_method(match options.tangent {
            TangentChoice::Probing => TangentMethod::Probing { size: TangentMethod::DEFAULT_PROBE },
            TangentChoice::Condensation | TangentChoice::Isotropic => TangentMethod::Condensation,
        });
        r.evaluate(&Strain::zeros(), dt).map_err(solve_failed)?.tangent
    };
    let form = if options.tangent == TangentChoice::Isotropic { TangentForm::Isotropic } else { TangentForm::Anisotropic };
    // The isotropic fit (eqs. 4.10–4.13): moduli, and E*, ν* for the plane idealization.
    let isotropic = (form == TangentForm::Isotropic).then(|| {
        let (bulk, shear) = isotropic_moduli(&c);
        let (_, e, nu) = isotropic_projection(&c, def.plane());
        IsotropicFit { bulk, shear, e, nu }
    });
    let array = |c: &Tangent| -> [[f64; 3]; 3] { std::array::from_fn(|i| std::array::from_fn(|j| c[(i, j)])) };
    let c_isotropic = (form == TangentForm::Isotropic).then(|| array(&form.deliver(&c)));
    Ok(Homogenized {
        c: array(&c),
        c_isotropic,
        area: def.area(),
        volume_fractions: def.volume_fractions().into_iter().collect(),
        plane: def.plane(),
        tangent: if traction { "inverse_compliance" } else { options.tangent.name() },
        bc: def.boundary_condition(),
        dt,
        isotropic,
        border_cohesive: def.border_cohesive().map(|b| BorderSeams {
            seams: b.cells.len(),
            by_interface: multifrac::seams::Interface::ALL.map(|k| b.kinds.iter().filter(|&&x| x == k).count()),
            ghost_nodes: b.ghosts.len(),
            tied_nodes: b.tied.len(),
            anchor_node: def.mesh().node_labels[b.anchor],
        }),
    })
}

/// `multifrac drive`: the material point of `config` through its history, as CSV.
pub fn drive(config: &Path) -> Result<String> {
    Ok(crate::drive::drive_csv(config)?)
}

/// Validates a PREP file (and the output path `out`, default next to it) without meshing.
pub fn check_prep(prep: &Path, out: Option<&Path>) -> Result<()> {
    let out = out.map(Path::to_path_buf);
    check_out_parent(out.as_deref())?;
    crate::prep::prepare(prep, out, crate::prep::Budget::default())?;
    Ok(())
}

/// `multifrac mesh`: meshes the PREP file `prep` into `out` (`.inp`; default next to it).
pub fn mesh(prep: &Path, out: Option<&Path>) -> Result<()> {
    mesh_with_limit(prep, out, None)
}

/// [`mesh`] with the size limit of `--max-nodes` (`None`: 5e6 triangles, and at most 100 000
/// generated particles); a mesh estimated above it is refused before any work.
pub fn mesh_with_limit(prep: &Path, out: Option<&Path>, max_nodes: Option<u64>) -> Result<()> {
    check_out_parent(out)?;
    crate::prep::mesh(prep, out.map(Path::to_path_buf), crate::prep::Budget::from_max_nodes(max_nodes))?;
    Ok(())
}

/// The directory of an output file must exist, and the file must not be a directory, before
/// the work starts.
fn check_out_parent(out: Option<&Path>) -> Result<(), BadInput> {
    match out {
        Some(out) => check_output_file("--out", out),
        None => Ok(()),
    }
}

/// An output file the user named (`what`: the flag or argument, e.g. `--out`, `OUT`) must be
/// writable where it is: its directory exists and it is not itself a directory. Checked before
/// the work starts (exit 2); a read-only directory shows at the write, also as exit 2
/// ([`unusable_path`]).
pub fn check_output_file(what: &str, out: &Path) -> Result<(), BadInput> {
    let flag = || format!("{what} {}", out.display());
    if out.is_dir() {
        return Err(BadInput::flag(flag(), "is a directory: expected a file path"));
    }
    if let Some(parent) = out.parent().filter(|p| !p.as_os_str().is_empty()) {
        if !parent.is_dir() {
            return Err(BadInput::flag(flag(), format!("the directory {} does not exist", parent.display())));
        }
    }
    Ok(())
}
