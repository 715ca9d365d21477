//! The run config (`multifrac run`, `multifrac check`): raw tables → a ready [`Simulation`].
use crate::choices::PlaneChoice;
use crate::config::{assign_materials, build_materials, build_rve, check_all_assigned, load_mesh, RawMaterial, RawRve};
use crate::input::{BadInput, Source};
use multifrac::bifurcation::LocalizationCheck;
use multifrac::dof::dof;
use multifrac::homogenize::{RveDefinition, TangentMethod};
use multifrac::material::BulkLaw;
use multifrac::mesh::{Cell, Mesh};
use multifrac::model::{CellRole, Model, ModelSpec};
use multifrac::multiscale::{Coupling, LinkedPool, RvePool, TangentForm};
use multifrac::simulation::{AdaptiveSteps, ArcLengthSettings, ArcNorm, Control, Dirichlet, LoadMeasure, RelativeDisplacement, RunSettings, Simulation, StopCriteria};
use multifrac::solver::{NewtonSettings, PoolError};
use multifrac::voigt::{Plane, Strain};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRun {
    analysis: RawAnalysis,
    mesh: RawMesh,
    #[serde(default)]
    materials: BTreeMap<String, RawMaterial>,
    assign: BTreeMap<String, RawAssign>,
    #[serde(default)]
    rve: BTreeMap<String, RawRveRef>,
    #[serde(default)]
    bc: Vec<RawBc>,
    #[serde(default)]
    load: Vec<RawLoad>,
    localization: Option<RawLocalization>,
    elimination: Option<RawElimination>,
    solver: Option<RawSolver>,
    output: Option<RawOutput>,
    checkpoint: Option<RawCheckpoint>,
    arc_length: Option<RawArcLength>,
    time_step: Option<RawTimeStep>,
}

/// `[arc_length]` (with `[analysis] control = "arc_length"`).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawArcLength {
    increment: Option<f64>,
    stop_load_fraction: Option<f64>,
    target_iterations: Option<usize>,
    norm: Option<NormChoice>,
    relative: Option<RawRelative>,
}

/// `[arc_length] norm`: what the arc measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
enum NormChoice {
    Openings,
    Displacements,
}

/// `[arc_length.relative]`: indirect displacement control of w = (mean u(to) − mean u(from))·direction.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRelative {
    from: String,
    to: String,
    direction: [f64; 2],
}

/// `[time_step]` (time control): adaptive step size.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTimeStep {
    adaptive: bool,
    max_steps: Option<usize>,
    min_dt: Option<f64>,
    max_dt: Option<f64>,
    grow: Option<f64>,
    shrink: Option<f64>,
    easy_iterations: Option<usize>,
    hard_iterations: Option<usize>,
    stop_load_fraction: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawCheckpoint {
    every_steps: usize,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawAnalysis {
    kind: AnalysisKind,
    #[serde(default)]
    plane: PlaneChoice,
    #[serde(default = "one")]
    thickness: f64,
    time: Option<f64>,
    steps: usize,
    #[serde(default)]
    control: ControlChoice,
    #[serde(default)]
    coupling: CouplingChoice,
    #[serde(default)]
    tangent: TangentChoice,
}

/// `[analysis] kind`; an unknown value is a toml error at its line listing the choices.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
enum AnalysisKind {
    Single,
    Fe2,
}

impl AnalysisKind {
    fn name(self) -> &'static str {
        match self {
            AnalysisKind::Single => "single",
            AnalysisKind::Fe2 => "fe2",
        }
    }
}

/// `[analysis] control`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
enum ControlChoice {
    #[default]
    Time,
    ArcLength,
}

/// `[analysis] coupling`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
enum CouplingChoice {
    #[default]
    Nested,
    Staggered,
}

/// `[analysis] tangent`: how C* is computed and what the global model gets of it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
enum TangentChoice {
    #[default]
    Condensation,
    Probing,
    /// C* by condensation; the global model gets its isotropic fit (eqs. 4.9–4.15).
    Isotropic,
}

fn one() -> f64 {
    1.0
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawMesh {
    file: String,
}

#[derive(Debug, Deserialize)]
#[serde(untagged)]
enum RawAssign {
    Material(String),
    Link(RawLink),
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawLink {
    rve: String,
    #[serde(default)]
    hierarchical: bool,
}

/// `[rve.NAME]`: an RVE file (`file = …`) or the RVE's keys inline. Read through
/// [`RawRveTable`], one struct with the keys of both forms, so that a wrong value or an unknown
/// key is reported at its own line (an untagged enum said only "data did not match any variant
/// of untagged enum RawRveRef" at the table's header).
#[derive(Debug, Deserialize)]
#[serde(try_from = "RawRveTable")]
enum RawRveRef {
    File(RawRveFile),
    Inline(RawRve),
}

/// The keys of both forms of `[rve.NAME]`; keys of the inline form beside `file` are refused
/// by [`check_rve_file_keys`], with their line.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRveTable {
    file: Option<String>,
    generate: Option<String>,
    seed: Option<u64>,
    mesh: Option<String>,
    #[serde(default)]
    plane: PlaneChoice,
    #[serde(default = "one")]
    thickness: f64,
    #[serde(default)]
    bc: crate::choices::BcChoice,
    border_cohesive: Option<toml::Value>,
    materials: Option<BTreeMap<String, RawMaterial>>,
    assign: Option<BTreeMap<String, String>>,
}

impl TryFrom<RawRveTable> for RawRveRef {
    type Error = String;

    fn try_from(t: RawRveTable) -> Result<RawRveRef, String> {
        if let Some(file) = t.file {
            return Ok(RawRveRef::File(RawRveFile { file, generate: t.generate, seed: t.seed }));
        }
        if t.generate.is_some() || t.seed.is_some() {
            return Err("`generate` and `seed` need `file = \"rve.toml\"` (the RVE file whose materials each realization gets)".into());
        }
        match (t.materials, t.assign) {
            (Some(materials), Some(assign)) => {
                Ok(RawRveRef::Inline(RawRve { mesh: t.mesh, plane: t.plane, thickness: t.thickness, bc: t.bc, border_cohesive: t.border_cohesive, materials, assign }))
            }
            _ => Err("expected `file = \"rve.toml\"` (an RVE file) or the RVE's keys inline: mesh, [materials.*] and [assign] (missing)".into()),
        }
    }
}

/// `[rve.NAME]` naming an RVE file; other keys are rejected by [`check_rve_file_keys`] (an
/// untagged variant cannot deny them itself without hiding the inline form's messages).
#[derive(Debug, Deserialize)]
struct RawRveFile {
    file: String,
    /// A PREP file of kind "generate": every two-way linked point gets its own realization.
    generate: Option<String>,
    /// Point k (in element label order) uses seed + k.
    seed: Option<u64>,
}

/// The keys of `[rve.NAME]` when it names an RVE file.
const RVE_FILE_KEYS: [&str; 3] = ["file", "generate", "seed"];

/// Rejects keys beside `file`, `generate`, `seed` in an `[rve.NAME]` that names a file (the
/// RVE's own keys belong in that file, and would otherwise be silently ignored).
fn check_rve_file_keys(src: &Source) -> Result<(), BadInput> {
    let doc: toml::Table = src.parse()?;
    let Some(toml::Value::Table(rves)) = doc.get("rve") else { return Ok(()) };
    for (name, table) in rves {
        let Some(t) = table.as_table().filter(|t| t.contains_key("file")) else { continue };
        if let Some(key) = t.keys().find(|k| !RVE_FILE_KEYS.contains(&k.as_str())) {
            return Err(src.error(
                &format!("rve.{name}"),
                key,
                format!("unknown key: with `file`, [rve.{name}] takes only {} (the RVE's own keys go in the RVE file)", RVE_FILE_KEYS.join(", ")),
            ));
        }
        if t.contains_key("seed") && !t.contains_key("generate") {
            return Err(src.error(&format!("rve.{name}"), "seed", "only used together with `generate` (per-point realizations)"));
        }
    }
    Ok(())
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawBc {
    nset: String,
    ux: Option<f64>,
    uy: Option<f64>,
}

/// Nodal forces (`fx`, `fy` per node) or a uniform edge traction (`tx`, `ty`) on the boundary
/// edges whose two nodes are in `nset`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawLoad {
    nset: String,
    fx: Option<f64>,
    fy: Option<f64>,
    tx: Option<f64>,
    ty: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawLocalization {
    tolerance: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawElimination {
    stop_after_simultaneous: Option<usize>,
    stop_after_simultaneous_fraction: Option<f64>,
    stop_below_peak_fraction: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSolver {
    max_iterations: Option<usize>,
    residual_tol: Option<f64>,
    max_cutbacks: Option<usize>,
    rve_residual_tol: Option<f64>,
    rve_max_cutbacks: Option<usize>,
    rve_max_iterations: Option<usize>,
    extrapolate: Option<bool>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawOutput {
    vtk_every: Option<usize>,
    #[serde(default)]
    watch: Vec<u64>,
}

/// Default `[solver] rve_max_iterations`: RVE Newton iterations are cheap next to a failed
/// solve (continuation, then a global cut-back), and an RVE whose cracks close on contact may
/// need a few iterations to settle its contact set (measured: 27 on the main job).
const DEFAULT_RVE_ITERATIONS: usize = 50;

/// Default `[solver] rve_max_cutbacks`.
const DEFAULT_RVE_CUTBACKS: usize = 6;

/// A run config validated into its model, loads and settings; the RVE pool is not built yet
/// (building it solves every linked RVE in its virgin state), nor are the results directory
/// and `resume` set.
pub struct Validated {
    /// Without a pool; `settings.out_dir` empty, `settings.resume` false.
    pub simulation: Simulation,
    /// The linked points of an FE² run (`None` when no point is two-way linked).
    pub pool: Option<PoolPlan>,
    pub kind: &'static str,
    /// The config's name in messages.
    pub source: String,
}

impl Validated {
    /// The run of this config writing to `out_dir`, with the pool `pool` builds.
    pub fn into_simulation(
        self,
        out_dir: &Path,
        resume: bool,
        pool: impl FnOnce(PoolSpec) -> Result<Option<Box<dyn LinkedPool>>, PoolError>,
    ) -> Result<Simulation, crate::api::Error> {
        let mut simulation = self.simulation;
        simulation.settings.out_dir = out_dir.to_path_buf();
        simulation.settings.resume = resume;
        if let Some(plan) = self.pool {
            let (spec, realization_meshes) = plan.into_spec()?;
            if !realization_meshes.is_empty() {
                // A checkpoint must match the microstructure of every point, not only the PREP file
                // it was generated from (the generator may change between builds).
                let before = simulation.settings.config_hash.to_le_bytes();
                simulation.settings.config_hash = multifrac::checkpoint::inputs_hash(std::iter::once(&before[..]).chain(realization_meshes.iter().map(|m| m.as_slice())));
            }
            simulation.pool = pool(spec).map_err(|source| crate::api::Error::Pool { config: self.source.clone(), source: Box::new(source) })?;
        }
        Ok(simulation)
    }
}

/// The linked points of a validated run, some of whose RVEs (per-point realizations) are not
/// built yet: [`PoolPlan::into_spec`] builds them.
pub struct PoolPlan {
    /// `(cell, label, RVE)` in the model's external point order.
    links: Vec<(usize, u64, LinkedRve)>,
    /// The per-point realizations the links name, by RVE name.
    realizations: BTreeMap<String, Realizations>,
    coupling: Coupling,
    method: TangentMethod,
    form: TangentForm,
    newton: NewtonSettings,
    dt0: f64,
}

impl PoolPlan {
    /// Number of linked points.
    pub fn len(&self) -> usize {
        self.links.len()
    }

    /// Builds the remaining realizations; returns the pool's spec and the geometry of every
    /// realization's mesh (for the checkpoint identity).
    fn into_spec(self) -> Result<(PoolSpec, Vec<Vec<u8>>), BadInput> {
        let mut built = BTreeMap::new();
        let mut meshes = Vec::new();
        for (name, r) in self.realizations {
            let per_point = r.build()?;
            meshes.extend(per_point.values().map(|d| mesh_geometry_bytes(d.mesh())));
            built.insert(name, per_point);
        }
        let links = self
            .links
            .into_iter()
            .map(|(cell, label, rve)| {
                let def = match rve {
                    LinkedRve::Shared(def) => def,
                    LinkedRve::Realization(name) => built[&name][&label].clone(),
                };
                (cell, label, def)
            })
            .collect();
        Ok((PoolSpec { links, coupling: self.coupling, method: self.method, form: self.form, newton: self.newton, dt0: self.dt0 }, meshes))
    }
}

/// What the RVE pool of a run is made from: the linked points `(cell, label, RVE)` in the
/// model's external point order and the settings every RVE is solved with.
pub struct PoolSpec {
    pub links: Vec<(usize, u64, Arc<RveDefinition>)>,
    pub coupling: Coupling,
    pub method: TangentMethod,
    /// What the global model gets of each RVE tangent.
    pub form: TangentForm,
    pub newton: NewtonSettings,
    pub dt0: f64,
}

impl PoolSpec {
    /// The in-process (rayon) pool.
    pub fn in_process(self) -> Result<Option<Box<dyn LinkedPool>>, PoolError> {
        Ok(Some(Box::new(RvePool::new(self.links, self.coupling, self.method, self.newton, self.dt0)?.with_tangent_form(self.form))))
    }
}

/// Reads and validates a run config writing to `out_dir`, with the pool built by `pool` (MPI
/// ranks; `None` leaves the run without one).
#[cfg(feature = "mpi")]
pub fn build_run_with(
    path: &Path,
    out_dir: &Path,
    resume: bool,
    pool: impl FnOnce(PoolSpec) -> Result<Option<Box<dyn LinkedPool>>, PoolError>,
) -> Result<Simulation, crate::api::Error> {
    validate(&Source::read(path)?, &crate::config::base_dir(path))?.into_simulation(out_dir, resume, pool)
}

/// Validates the run config `src` (relative paths resolve against `base`): builds its meshes,
/// materials, RVE definitions (homogenizing the hierarchical ones), model, loads and settings,
/// and checks that every body is supported; solves no linked RVE.
pub fn validate(src: &Source, base: &Path) -> Result<Validated, BadInput> {
    crate::schema::check_run(src)?;
    // Before the typed parse: a key beside `file` gets the message of the file form.
    check_rve_file_keys(src)?;
    let raw: RawRun = src.parse()?;
    check_ranges(src, &raw)?;
    let base = base.to_path_buf();
    let a = &raw.analysis;
    let plane = Plane::from(a.plane);
    if !(a.thickness > 0.0 && a.thickness.is_finite()) {
        return Err(src.error("analysis", "thickness", format!("{}: expected a finite value > 0", a.thickness)));
    }
    let arc_length = a.control == ControlChoice::ArcLength;
    // Under arc length the load factor is the run's time: an end time has no meaning.
    let end_time = match (a.time, arc_length) {
        (Some(_), true) => return Err(src.error("analysis", "time", "has no meaning under control = \"arc_length\" (the load factor is the time): remove it")),
        (None, true) => 1.0,
        (Some(t), false) if t > 0.0 && t.is_finite() => t,
        (Some(t), false) => return Err(src.error("analysis", "time", format!("{t}: expected a finite end time > 0"))),
        (None, false) => return Err(src.error("analysis", "", "missing key `time`: expected the end time (> 0) of the time-controlled run")),
    };
    if a.steps == 0 {
        return Err(src.error("analysis", "steps", "0: expected at least 1 step"));
    }
    if arc_length && a.kind != AnalysisKind::Single {
        return Err(src.error("analysis", "control", "\"arc_length\" is for single-scale runs: expected kind = \"single\" (FE² runs use control = \"time\")"));
    }
    if !arc_length && raw.arc_length.is_some() {
        return Err(src.error("arc_length", "", "the [arc_length] table needs `control = \"arc_length\"` in [analysis]"));
    }
    if arc_length && raw.time_step.is_some() {
        return Err(src.error("time_step", "", "[time_step] applies to control = \"time\"; under arc length the step adapts through [arc_length]"));
    }
    if raw.checkpoint.is_some() && raw.time_step.as_ref().is_some_and(|t| t.adaptive) {
        return Err(src.error("checkpoint", "", "checkpoints are not supported with an adaptive [time_step] yet (a resumed run would not reproduce the step sizes)"));
    }
    if arc_length && raw.checkpoint.is_some() {
        return Err(src.error("checkpoint", "", "checkpoints are not supported under control = \"arc_length\" yet"));
    }
    let coupling = match a.coupling {
        CouplingChoice::Nested => Coupling::Nested,
        CouplingChoice::Staggered => Coupling::Staggered,
    };
    let (method, form) = match a.tangent {
        TangentChoice::Condensation => (TangentMethod::Condensation, TangentForm::Anisotropic),
        TangentChoice::Probing => (TangentMethod::Probing { size: TangentMethod::DEFAULT_PROBE }, TangentForm::Anisotropic),
        TangentChoice::Isotropic => (TangentMethod::Condensation, TangentForm::Isotropic),
    };
    let newton = newton_settings(src, raw.solver.as_ref())?;
    // `rve_max_cutbacks` bounds the halvings of an RVE's continuation in its macro strain and time
    // (homogenize::Rve::continue_to); an RVE that still fails makes the global step cut back.
    let solver = raw.solver.as_ref();
    let mut rve_newton = NewtonSettings {
        max_cutbacks: solver.and_then(|s| s.rve_max_cutbacks).unwrap_or(DEFAULT_RVE_CUTBACKS),
        max_iterations: solver.and_then(|s| s.rve_max_iterations).unwrap_or(DEFAULT_RVE_ITERATIONS),
        ..newton
    };
    if let Some(t) = raw.solver.as_ref().and_then(|s| s.rve_residual_tol) {
        rve_newton.residual_tol = t;
    }
    let mesh = load_mesh(src, "mesh", "file", &base, &raw.mesh.file, plane)?;
    let materials = build_materials(src, "", &raw.materials)?;

    // Split [assign] into plain materials and RVE links.
    let mut plain = Vec::new();
    let mut links = Vec::new();
    for (set, v) in &raw.assign {
        match v {
            RawAssign::Material(m) => plain.push((set.clone(), m.clone())),
            RawAssign::Link(l) => links.push((set.clone(), l)),
        }
    }
    let mut assignment = assign_materials(src, &mesh, &materials, &plain)?;
    let dt0 = end_time / a.steps as f64;
    if a.kind == AnalysisKind::Single {
        if let Some((set, _)) = links.iter().find(|(_, l)| !l.hierarchical) {
            return Err(src.error("assign", set, "two-way linked RVEs need `kind = \"fe2\"` in [analysis] (or `hierarchical = true`)"));
        }
    }
    let realized = realizations(src, &base, &raw, &mesh, plane, &links)?;
    let mut rves: BTreeMap<String, Arc<RveDefinition>> = BTreeMap::new();
    let mut pool_links = Vec::new();
    for (set, link) in links {
        let linked = match (realized.contains_key(&link.rve), rves.get(&link.rve)) {
            (true, _) => LinkedRve::Realization(link.rve.clone()),
            (false, Some(d)) => LinkedRve::Shared(d.clone()),
            (false, None) => {
                let r = raw.rve.get(&link.rve).ok_or_else(|| src.error("assign", &set, format!("RVE `{}` is not defined (expected a [rve.{}] table)", link.rve, link.rve)))?;
                let def = Arc::new(match r {
                    RawRveRef::File(f) => crate::config::read_rve_file(&existing(src, &base, &link.rve, "file", &f.file)?)?,
                    RawRveRef::Inline(raw_rve) => build_rve(src, &base, &format!("rve.{}.", link.rve), raw_rve)?,
                });
                check_rve_plane(src, &link.rve, &def, plane)?;
                rves.insert(link.rve.clone(), def.clone());
                LinkedRve::Shared(def)
            }
        };
        let cells = mesh.element_set(&set).ok_or_else(|| src.error("assign", &set, format!("element set `{set}` is not in the mesh")))?.to_vec();
        let hierarchical_law = match (&linked, link.hierarchical) {
            (LinkedRve::Shared(def), true) => {
                let mut rve = def.instantiate();
                rve.set_tangent_method(method);
                let r = rve.evaluate(&Strain::zeros(), dt0).map_err(|e| BadInput::in_file(&src.path, format!("RVE `{}` could not be homogenized: {e}", link.rve)))?;
                assignment.bulk.push(
                    BulkLaw::anisotropic(form.deliver(&r.tangent)).map_err(|e| BadInput::in_file(&src.path, format!("RVE `{}`: homogenized tangent unusable: {e}", link.rve)))?,
                );
                Some(assignment.bulk.len() - 1)
            }
            _ => None,
        };
        for c in cells {
            if !matches!(mesh.cells[c], Cell::Tri3(_)) {
                return Err(src.error("assign", &set, format!("element {} is not a triangle and cannot be linked to an RVE", mesh.cell_labels[c])));
            }
            if assignment.roles[c].is_some() {
                return Err(src.error("assign", &set, format!("element {} is assigned twice", mesh.cell_labels[c])));
            }
            assignment.roles[c] = Some(match hierarchical_law {
                Some(l) => CellRole::Bulk(l),
                None => {
                    pool_links.push((c, mesh.cell_labels[c], linked.clone()));
                    CellRole::External(pool_links.len() - 1)
                }
            });
        }
    }
    let roles = check_all_assigned(src, &mesh, &assignment.roles)?;
    let dirichlet = boundary_conditions(src, &mesh, &raw.bc)?;
    let forces_end = loads(src, &mesh, a.thickness, &raw.load)?;
    let load_measure = load_measure(src, &mesh, a.thickness, &raw.load)?;
    let control = if arc_length {
        // Rate-dependent laws need a time step that the load factor does not give.
        for (set, name) in &plain {
            if let Some(m @ (RawMaterial::Viscoelastic { .. } | RawMaterial::AllenSearcy { .. })) = raw.materials.get(name) {
                let kind = if matches!(m, RawMaterial::Viscoelastic { .. }) { "viscoelastic" } else { "allen_searcy" };
                return Err(src.error(
                    &format!("materials.{name}"),
                    "model",
                    format!("\"{kind}\" is rate-dependent (assigned to {set}): control = \"arc_length\" needs rate-independent laws (elastic, anisotropic_elastic, bilinear, exponential); use control = \"time\""),
                ));
            }
        }
        for (i, bc) in raw.bc.iter().enumerate() {
            for (key, v) in [("ux", bc.ux), ("uy", bc.uy)] {
                if v.is_some_and(|v| v != 0.0) {
                    return Err(src.error(
                        &format!("bc.{i}"),
                        key,
                        format!(
                            "{}: under control = \"arc_length\" [[bc]] entries are fixed supports (expected 0); the load is the [[load]] reference scaled by the load factor",
                            v.unwrap_or_default()
                        ),
                    ));
                }
            }
        }
        if load_measure.is_none() {
            return Err(src.error("analysis", "control", "\"arc_length\" needs at least one [[load]] entry (the reference load)"));
        }
        Control::ArcLength(arc_length_settings(src, &mesh, raw.arc_length.as_ref())?)
    } else {
        Control::Time
    };
    let adaptive = raw.time_step.as_ref().map(|t| adaptive_steps(src, t, dt0, a.steps)).transpose()?.flatten();
    let localization = match &raw.localization {
        Some(l) => Some(LocalizationCheck::new(l.tolerance).map_err(|e| src.error("localization", "tolerance", e))?),
        None if a.kind == AnalysisKind::Fe2 => Some(LocalizationCheck::new(0.01).expect("valid default")),
        None => None,
    };
    let stop = match &raw.elimination {
        Some(e) => {
            if let Some(f) = e.stop_below_peak_fraction {
                if !(0.0..1.0).contains(&f) {
                    return Err(src.error("elimination", "stop_below_peak_fraction", format!("{f}: expected a fraction in [0, 1)")));
                }
            }
            if let Some(f) = e.stop_after_simultaneous_fraction {
                if !(f > 0.0 && f <= 1.0) {
                    return Err(src.error("elimination", "stop_after_simultaneous_fraction", format!("{f}: expected a fraction of the linked area in (0, 1]")));
                }
            }
            StopCriteria {
                after_simultaneous: e.stop_after_simultaneous,
                after_simultaneous_fraction: e.stop_after_simultaneous_fraction,
                below_peak_fraction: e.stop_below_peak_fraction,
            }
        }
        None => StopCriteria::default(),
    };
    let labels: Vec<u64> = mesh.cell_labels.clone();
    let output = raw.output.as_ref();
    for w in output.map(|o| o.watch.clone()).unwrap_or_default() {
        if !labels.contains(&w) {
            return Err(src.error("output", "watch", format!("element {w} is not in the mesh")));
        }
    }
    if raw.checkpoint.as_ref().is_some_and(|c| c.every_steps == 0) {
        return Err(src.error("checkpoint", "every_steps", "0: expected at least 1"));
    }
    // Inputs that a checkpoint must match: the config, its mesh, its RVE and PREP files, and the
    // mesh of every RVE in use (an RVE file names its mesh; realizations are generated).
    let mut inputs: Vec<Vec<u8>> = vec![src.text.clone().into_bytes(), std::fs::read(base.join(&raw.mesh.file)).unwrap_or_default()];
    for r in raw.rve.values() {
        if let RawRveRef::File(f) = r {
            inputs.extend([Some(&f.file), f.generate.as_ref()].into_iter().flatten().map(|p| std::fs::read(base.join(p)).unwrap_or_default()));
        }
    }
    let mut hashed = std::collections::HashSet::new();
    for def in rves.values() {
        if hashed.insert(Arc::as_ptr(def)) {
            inputs.push(mesh_geometry_bytes(def.mesh()));
        }
    }
    let config_hash = multifrac::checkpoint::inputs_hash(inputs.iter().map(|v| v.as_slice()));
    let mut model = Model::new(ModelSpec { mesh, plane, thickness: a.thickness, bulk_laws: assignment.bulk, cohesive_laws: assignment.cohesive, roles }, None)
        .map_err(|e| BadInput::in_file(&src.path, e))?;
    model.set_step_extrapolation(raw.solver.as_ref().and_then(|s| s.extrapolate).unwrap_or(true));
    let pool = (!pool_links.is_empty()).then(|| PoolPlan { links: pool_links, realizations: realized, coupling, method, form, newton: rve_newton, dt0 });
    let settings = RunSettings {
        checkpoint_every: raw.checkpoint.as_ref().map(|c| c.every_steps),
        resume: false,
        config_hash,
        end_time,
        // With adaptive steps, `steps` gives the first Δt and `max_steps` bounds the run.
        steps: adaptive.map_or(a.steps, |(_, max)| max),
        control,
        adaptive: adaptive.map(|(a, _)| a),
        newton,
        localization,
        stop,
        out_dir: PathBuf::new(),
        vtk_every: output.and_then(|o| o.vtk_every).unwrap_or(1).max(1),
        watch: output.map(|o| o.watch.clone()).unwrap_or_default(),
    };
    let simulation = Simulation { model, pool: None, dirichlet, forces_end, load_measure, settings };
    check_supported(src, &simulation)?;
    Ok(Validated { simulation, pool, kind: a.kind.name(), source: src.path.clone() })
}

/// The most steps of a run (`[analysis] steps`, `[time_step] max_steps`): a million steps of
/// even a one-element model take hours and write a million CSV rows per file.
pub const MAX_STEPS: usize = 1_000_000;
/// The most step cut-backs (`[solver] max_cutbacks`, `rve_max_cutbacks`): 2⁻³⁰ ≈ 1e-9 of a
/// step is below what the load ramp resolves, and each halving repeats the failed solve.
pub const MAX_CUTBACKS: usize = 30;

/// Keys with a meaningful range, checked before anything is built (each message names the key
/// and its line). Other engineers' new keys get their range here too.
fn check_ranges(src: &Source, raw: &RawRun) -> Result<(), BadInput> {
    let cap = |table: &str, key: &str, v: Option<usize>, max: usize| match v {
        Some(v) if v > max => Err(src.error(table, key, format!("{v}: expected at most {max}"))),
        _ => Ok(()),
    };
    cap("analysis", "steps", Some(raw.analysis.steps), MAX_STEPS)?;
    cap("time_step", "max_steps", raw.time_step.as_ref().and_then(|t| t.max_steps), MAX_STEPS)?;
    let solver = raw.solver.as_ref();
    cap("solver", "max_cutbacks", solver.and_then(|s| s.max_cutbacks), MAX_CUTBACKS)?;
    cap("solver", "rve_max_cutbacks", solver.and_then(|s| s.rve_max_cutbacks), MAX_CUTBACKS)?;
    if let Some(l) = &raw.localization {
        // The ratio min det Q / det Q₀ of a point is 1 until it softens: a tolerance above 1
        // localizes every point at its first check (5.0 eliminated every element at step 1 and
        // reported "completed"), one ≤ 0 none. 1 itself is kept: it localizes exactly the points
        // that are not stiffer than their virgin state, which tests use to force eliminations.
        if !(l.tolerance > 0.0 && l.tolerance <= 1.0) {
            return Err(src.error("localization", "tolerance", format!("{}: expected a det Q ratio in (0, 1]", l.tolerance)));
        }
    }
    if raw.elimination.as_ref().and_then(|e| e.stop_after_simultaneous) == Some(0) {
        return Err(src.error("elimination", "stop_after_simultaneous", "0: expected at least 1 (the number of eliminations in one step that ends the run)"));
    }
    Ok(())
}

/// Every body of the (global) model must be held against rigid motion by the `[[bc]]` entries
/// (multifrac::supports): an unsupported body makes the tangent singular, and a solver may then
/// return a meaningless answer (zero load) instead of failing.
fn check_supported(src: &Source, sim: &Simulation) -> Result<(), BadInput> {
    let fixed: Vec<(usize, usize)> = sim.dirichlet.iter().flat_map(|d| d.nodes.iter().map(move |&n| (n, d.component))).collect();
    multifrac::supports::check_supports(sim.model.mesh(), &fixed).map_err(|e| BadInput::in_file(&src.path, format!("[[bc]]: {e}")))
}

/// The RVE of a link: one definition shared by its points, or the point's own realization of
/// the named RVE ([`Realizations`]).
#[derive(Clone)]
enum LinkedRve {
    Shared(Arc<RveDefinition>),
    Realization(String),
}

/// The per-point realizations of an RVE with `generate`: point k of `labels` (element-label
/// order) is meshed from the PREP file with seed `seeds[k]`. Validation builds only the first
/// one — it checks the PREP and RVE files against each other (sets, materials, plane), which
/// every realization shares — so `multifrac check` meshes one cell, not one per point;
/// [`Realizations::build`] meshes the others when the pool is built.
struct Realizations {
    name: String,
    generate: PathBuf,
    file: PathBuf,
    labels: Vec<u64>,
    seeds: Vec<u64>,
    first: Arc<RveDefinition>,
}

impl Realizations {
    /// Every point's definition by element label, the rest meshed in parallel.
    fn build(self) -> Result<BTreeMap<u64, Arc<RveDefinition>>, BadInput> {
        let rest = &self.seeds[1..];
        let mut defs = vec![self.first];
        if !rest.is_empty() {
            eprintln!("meshing {} more realizations of RVE `{}` ({}, seeds {}..={})", rest.len(), self.name, self.generate.display(), rest[0], rest[rest.len() - 1]);
            let meshes = crate::prep::generate_realizations(&self.generate, rest)?;
            let named = meshes.into_iter().zip(rest).map(|(m, s)| (m, format!("seed {s}"))).collect();
            defs.extend(crate::config::read_rve_file_on(&self.file, named, false)?.into_iter().map(Arc::new));
        }
        Ok(self.labels.into_iter().zip(defs).collect())
    }
}

/// Per-point realizations of the RVEs with `generate`: the two-way linked elements of each
/// such RVE in element-label order, point k meshed from the PREP file with seed + k (so a
/// point keeps its microstructure when other sets are added or reordered); the first one is
/// built here ([`Realizations`]).
fn realizations(src: &Source, base: &Path, raw: &RawRun, mesh: &Mesh, plane: Plane, links: &[(String, &RawLink)]) -> Result<BTreeMap<String, Realizations>, BadInput> {
    let mut out = BTreeMap::new();
    for (name, r) in &raw.rve {
        let RawRveRef::File(RawRveFile { file, generate: Some(generate), seed }) = r else { continue };
        let mut labels = Vec::new();
        for (set, link) in links.iter().filter(|(_, l)| &l.rve == name) {
            if link.hierarchical {
                return Err(src.error(
                    "assign",
                    set,
                    format!("RVE `{name}` has a realization per point (`generate`); a hierarchical link needs one homogenized RVE: link an [rve] table without `generate`"),
                ));
            }
            let cells = mesh.element_set(set).ok_or_else(|| src.error("assign", set, format!("element set `{set}` is not in the mesh")))?;
            labels.extend(cells.iter().map(|&c| mesh.cell_labels[c]));
        }
        if labels.is_empty() {
            continue;
        }
        labels.sort_unstable();
        labels.dedup();
        let table = format!("rve.{name}");
        let first = seed.unwrap_or(0);
        let seeds = (0..labels.len() as u64)
            .map(|k| first.checked_add(k).ok_or_else(|| src.error(&table, "seed", format!("{first} + {k} does not fit in 64 bits"))))
            .collect::<Result<Vec<u64>, BadInput>>()?;
        let generate = existing(src, base, name, "generate", generate)?;
        let file = existing(src, base, name, "file", file)?;
        let mesh = crate::prep::generate_realizations(&generate, &seeds[..1])?.pop().expect("one realization per seed");
        let first = crate::config::read_rve_file_on(&file, vec![(mesh, format!("seed {}", seeds[0]))], true)?.pop().expect("one definition per mesh");
        check_rve_plane(src, name, &first, plane)?;
        out.insert(name.clone(), Realizations { name: name.clone(), generate, file, labels, seeds, first: Arc::new(first) });
    }
    Ok(out)
}

/// `base/file`, named by `key` of `[rve.NAME]`; it must exist.
fn existing(src: &Source, base: &Path, name: &str, key: &str, file: &str) -> Result<PathBuf, BadInput> {
    let p = base.join(file);
    if !p.exists() {
        return Err(src.error(&format!("rve.{name}"), key, format!("{} does not exist", p.display())));
    }
    Ok(p)
}

/// An RVE must use the plane idealization of the run.
fn check_rve_plane(src: &Source, name: &str, def: &RveDefinition, plane: Plane) -> Result<(), BadInput> {
    if def.plane() != plane {
        return Err(src.error(&format!("rve.{name}"), "plane", "the RVE's plane idealization differs from [analysis] plane"));
    }
    Ok(())
}

/// A mesh's nodes and connectivity as bytes, for the checkpoint identity.
fn mesh_geometry_bytes(mesh: &Mesh) -> Vec<u8> {
    let mut bytes: Vec<u8> = mesh.nodes.iter().flatten().flat_map(|x| x.to_le_bytes()).collect();
    for cell in &mesh.cells {
        let nodes: &[usize] = match cell {
            Cell::Tri3(n) => n,
            Cell::Cohesive4(n) => n,
        };
        bytes.push(nodes.len() as u8);
        bytes.extend(nodes.iter().flat_map(|&n| (n as u64).to_le_bytes()));
    }
    bytes
}

/// `[arc_length]` validated (defaults: increment 0.02, stop at 5 % of the peak, 5 target
/// iterations, the norm over cohesive openings).
fn arc_length_settings(src: &Source, mesh: &Mesh, raw: Option<&RawArcLength>) -> Result<ArcLengthSettings, BadInput> {
    let mut s = ArcLengthSettings::default();
    let Some(r) = raw else { return Ok(s) };
    if let Some(v) = r.increment {
        if !(v > 0.0 && v.is_finite()) {
            return Err(src.error("arc_length", "increment", format!("{v}: expected a finite load-factor increment > 0 (a fraction of the [[load]] reference)")));
        }
        s.increment = v;
    }
    if let Some(v) = r.stop_load_fraction {
        if !(0.0..1.0).contains(&v) {
            return Err(src.error("arc_length", "stop_load_fraction", format!("{v}: expected a fraction of the peak load in [0, 1)")));
        }
        s.stop_load_fraction = v;
    }
    if let Some(v) = r.target_iterations {
        if v == 0 {
            return Err(src.error("arc_length", "target_iterations", "0: expected at least 1 Newton iteration per step"));
        }
        s.target_iterations = v;
    }
    if let Some(n) = r.norm {
        s.norm = match n {
            NormChoice::Openings => ArcNorm::Openings,
            NormChoice::Displacements => ArcNorm::Displacements,
        };
    }
    if let Some(rel) = &r.relative {
        if r.norm.is_some() {
            return Err(src.error("arc_length", "norm", "[arc_length.relative] replaces the arc by a relative-displacement control: give one of the two"));
        }
        let table = "arc_length.relative";
        let set = |key: &str, name: &str| {
            mesh.node_set(name).filter(|n| !n.is_empty()).map(|n| n.to_vec()).ok_or_else(|| {
                src.error(table, key, format!("node set `{name}` is not in the mesh or is empty (sets: {})", mesh.node_sets.keys().cloned().collect::<Vec<_>>().join(", ")))
            })
        };
        let (from, to) = (set("from", &rel.from)?, set("to", &rel.to)?);
        if rel.from == rel.to {
            return Err(src.error(table, "to", format!("\"{}\": expected a node set other than `from`", rel.to)));
        }
        let len = rel.direction[0].hypot(rel.direction[1]);
        if !(len.is_finite() && len > 0.0) {
            return Err(src.error(table, "direction", format!("{:?}: expected a finite non-zero vector [x, y]", rel.direction)));
        }
        s.norm = ArcNorm::Relative(RelativeDisplacement { from, to, direction: [rel.direction[0] / len, rel.direction[1] / len] });
    }
    Ok(s)
}

/// `[time_step]` validated; `None` when `adaptive = false`. The first Δt is Δt₀ = time/steps;
/// defaults: Δt within [Δt₀/1024, Δt₀], ×1.5 after ≤ 4 iterations, ×0.5 after > 10 or a
/// cut-back, at most `max_steps` = 20 × steps steps.
fn adaptive_steps(src: &Source, t: &RawTimeStep, dt0: f64, steps: usize) -> Result<Option<(AdaptiveSteps, usize)>, BadInput> {
    if !t.adaptive {
        let set = [t.max_steps.is_some(), t.min_dt.is_some(), t.max_dt.is_some(), t.grow.is_some(), t.shrink.is_some()];
        if set.iter().any(|&b| b) || t.easy_iterations.is_some() || t.hard_iterations.is_some() || t.stop_load_fraction.is_some() {
            return Err(src.error("time_step", "adaptive", "false: the other [time_step] keys need adaptive = true"));
        }
        return Ok(None);
    }
    let max_steps = t.max_steps.unwrap_or(20 * steps);
    if max_steps < steps {
        return Err(src.error("time_step", "max_steps", format!("{max_steps}: expected at least [analysis] steps ({steps})")));
    }
    let positive = |key: &str, v: Option<f64>, default: f64| -> Result<f64, BadInput> {
        match v {
            Some(v) if !(v > 0.0 && v.is_finite()) => Err(src.error("time_step", key, format!("{v}: expected a finite step size > 0"))),
            Some(v) => Ok(v),
            None => Ok(default),
        }
    };
    let min_dt = positive("min_dt", t.min_dt, dt0 / 1024.0)?;
    let max_dt = positive("max_dt", t.max_dt, dt0)?;
    if min_dt > max_dt {
        return Err(src.error("time_step", "min_dt", format!("{min_dt}: expected min_dt ≤ max_dt ({max_dt})")));
    }
    let grow = t.grow.unwrap_or(1.5);
    if !(grow >= 1.0 && grow.is_finite()) {
        return Err(src.error("time_step", "grow", format!("{grow}: expected a finite factor ≥ 1")));
    }
    let shrink = t.shrink.unwrap_or(0.5);
    if !(shrink > 0.0 && shrink < 1.0) {
        return Err(src.error("time_step", "shrink", format!("{shrink}: expected a factor in (0, 1)")));
    }
    let easy_iterations = t.easy_iterations.unwrap_or(4);
    let hard_iterations = t.hard_iterations.unwrap_or(10);
    if hard_iterations < easy_iterations {
        return Err(src.error("time_step", "hard_iterations", format!("{hard_iterations}: expected at least easy_iterations ({easy_iterations})")));
    }
    if let Some(f) = t.stop_load_fraction {
        if !(0.0..1.0).contains(&f) {
            return Err(src.error("time_step", "stop_load_fraction", format!("{f}: expected a fraction of the peak load in [0, 1)")));
        }
    }
    Ok(Some((AdaptiveSteps { initial_dt: dt0, min_dt, max_dt, easy_iterations, hard_iterations, grow, shrink, stop_load_fraction: t.stop_load_fraction }, max_steps)))
}

/// The first `[[load]]` node set and the unit direction of its total force (`None` without loads
/// or when that force is zero).
fn load_measure(src: &Source, mesh: &Mesh, thickness: f64, raw: &[RawLoad]) -> Result<Option<LoadMeasure>, BadInput> {
    let Some(first) = raw.first() else { return Ok(None) };
    let f = loads(src, mesh, thickness, std::slice::from_ref(first))?;
    let total = [(0..mesh.num_nodes()).map(|n| f[dof(n, 0)]).sum::<f64>(), (0..mesh.num_nodes()).map(|n| f[dof(n, 1)]).sum::<f64>()];
    let len = total[0].hypot(total[1]);
    if len <= 0.0 || !len.is_finite() {
        return Ok(None);
    }
    let nodes = node_set(src, "load.0", mesh, &first.nset)?;
    Ok(Some(LoadMeasure { set: first.nset.clone(), nodes, direction: [total[0] / len, total[1] / len] }))
}

fn newton_settings(src: &Source, s: Option<&RawSolver>) -> Result<NewtonSettings, BadInput> {
    let mut n = NewtonSettings::default();
    if let Some(s) = s {
        for (key, v) in [("max_iterations", s.max_iterations), ("rve_max_iterations", s.rve_max_iterations)] {
            if v == Some(0) {
                return Err(src.error("solver", key, "0: expected at least 1"));
            }
        }
        if let Some(v) = s.max_iterations {
            n.max_iterations = v;
        }
        for (key, v) in [("residual_tol", s.residual_tol), ("rve_residual_tol", s.rve_residual_tol)] {
            if let Some(v) = v {
                if !(v > 0.0 && v < 1.0) {
                    return Err(src.error("solver", key, format!("{v}: expected a tolerance in (0, 1)")));
                }
            }
        }
        if let Some(v) = s.residual_tol {
            n.residual_tol = v;
        }
        if let Some(v) = s.max_cutbacks {
            n.max_cutbacks = v;
        }
    }
    Ok(n)
}

fn node_set(src: &Source, table: &str, mesh: &Mesh, name: &str) -> Result<Vec<usize>, BadInput> {
    let nodes = mesh
        .node_set(name)
        .ok_or_else(|| src.error(table, "nset", format!("node set `{name}` is not in the mesh (sets: {})", mesh.node_sets.keys().cloned().collect::<Vec<_>>().join(", "))))?;
    if nodes.is_empty() {
        return Err(src.error(table, "nset", format!("node set `{name}` is empty")));
    }
    Ok(nodes.to_vec())
}

fn finite(src: &Source, table: &str, key: &str, v: f64) -> Result<f64, BadInput> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(src.error(table, key, format!("{v}: expected a finite number")))
    }
}

fn boundary_conditions(src: &Source, mesh: &Mesh, bcs: &[RawBc]) -> Result<Vec<Dirichlet>, BadInput> {
    let mut out = Vec::new();
    for (i, bc) in bcs.iter().enumerate() {
        let table = format!("bc.{i}");
        let nodes = node_set(src, &table, mesh, &bc.nset)?;
        if bc.ux.is_none() && bc.uy.is_none() {
            return Err(src.error(&table, "", "expected `ux` and/or `uy`"));
        }
        for (component, key, v) in [(0, "ux", bc.ux), (1, "uy", bc.uy)] {
            if let Some(v) = v {
                out.push(Dirichlet { set: bc.nset.clone(), nodes: nodes.clone(), component, end_value: finite(src, &table, key, v)? });
            }
        }
    }
    Ok(out)
}

fn loads(src: &Source, mesh: &Mesh, thickness: f64, loads: &[RawLoad]) -> Result<Vec<f64>, BadInput> {
    let mut f = vec![0.0; 2 * mesh.num_nodes()];
    for (i, l) in loads.iter().enumerate() {
        let table = format!("load.{i}");
        let nodes = node_set(src, &table, mesh, &l.nset)?;
        let nodal = l.fx.is_some() || l.fy.is_some();
        let traction = l.tx.is_some() || l.ty.is_some();
        if nodal == traction {
            return Err(src.error(&table, "", "expected either nodal forces `fx`/`fy` or an edge traction `tx`/`ty`"));
        }
        if nodal {
            let (fx, fy) = (finite(src, &table, "fx", l.fx.unwrap_or(0.0))?, finite(src, &table, "fy", l.fy.unwrap_or(0.0))?);
            for &n in &nodes {
                f[dof(n, 0)] += fx;
                f[dof(n, 1)] += fy;
            }
        } else {
            let t = [finite(src, &table, "tx", l.tx.unwrap_or(0.0))?, finite(src, &table, "ty", l.ty.unwrap_or(0.0))?];
            let edges = boundary_edges(mesh, &nodes);
            if edges.is_empty() {
                return Err(src.error(&table, "nset", format!("node set `{}` contains no boundary edge", l.nset)));
            }
            for (a, b) in edges {
                let (pa, pb) = (mesh.nodes[a], mesh.nodes[b]);
                let len = ((pb[0] - pa[0]).powi(2) + (pb[1] - pa[1]).powi(2)).sqrt();
                for n in [a, b] {
                    for c in 0..2 {
                        f[dof(n, c)] += 0.5 * len * thickness * t[c];
                    }
                }
            }
        }
    }
    Ok(f)
}

/// Triangle edges that belong to one triangle only and whose two nodes are in `nodes`.
fn boundary_edges(mesh: &Mesh, nodes: &[usize]) -> Vec<(usize, usize)> {
    let in_set: std::collections::HashSet<usize> = nodes.iter().copied().collect();
    let mut count: BTreeMap<(usize, usize), usize> = BTreeMap::new();
    for cell in &mesh.cells {
        if let Cell::Tri3(n) = cell {
            for k in 0..3 {
                let (a, b) = (n[k], n[(k + 1) % 3]);
                *count.entry((a.min(b), a.max(b))).or_default() += 1;
            }
        }
    }
    count.into_iter().filter(|((a, b), c)| *c == 1 && in_set.contains(a) && in_set.contains(b)).map(|(e, _)| e).collect()
}
