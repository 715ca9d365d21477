//! Configuration files: raw serde structs (unknown keys rejected) validated into library
//! objects. Validation errors name the file, the line and the key.
use crate::choices::{BcChoice, PlaneChoice};
use crate::input::{BadInput, Source};
use multifrac::homogenize::{BoundaryCondition, RveDefinition, RveError, SeamLaws};
use multifrac::material::{AllenSearcy, BulkLaw, CohesiveLaw, Material, MaterialError, RateIndependent, Softening, Viscoelastic};
use multifrac::mesh::{Cell, Mesh};
use multifrac::model::{CellRole, ModelSpec};
use multifrac::seams::Interface;
use multifrac::voigt::{Plane, Tangent};
use rayon::prelude::*;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// A material table (`[materials.NAME]`).
#[derive(Debug, Clone, Deserialize)]
#[serde(tag = "model", rename_all = "snake_case", deny_unknown_fields)]
pub enum RawMaterial {
    Elastic {
        #[serde(rename = "E")]
        e: f64,
        nu: f64,
    },
    AnisotropicElastic {
        #[serde(rename = "C")]
        c: [[f64; 3]; 3],
    },
    Viscoelastic {
        #[serde(rename = "E_inf")]
        e_inf: f64,
        #[serde(default)]
        prony: Vec<[f64; 2]>,
        nu: f64,
    },
    AllenSearcy {
        delta_n: f64,
        delta_t: f64,
        #[serde(default)]
        sigma_f: [f64; 2],
        #[serde(rename = "E_inf")]
        e_inf: f64,
        #[serde(default)]
        prony: Vec<[f64; 2]>,
        #[serde(rename = "A")]
        a: f64,
        m: f64,
        /// Default: the law's initial normal stiffness E(0)/δ_n (AllenSearcy::initial_normal_stiffness).
        penalty: Option<f64>,
    },
    Bilinear(RawRateIndependent),
    Exponential(RawRateIndependent),
}

/// Parameters shared by the rate-independent cohesive laws.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawRateIndependent {
    sigma_c: f64,
    #[serde(rename = "G_c")]
    g_c: f64,
    #[serde(rename = "K0")]
    k0: f64,
    #[serde(default = "one")]
    beta: f64,
    penalty: Option<f64>,
}

fn one() -> f64 {
    1.0
}

impl RawMaterial {
    /// Builds the law; a parameter error names `materials.NAME.KEY` and its line.
    pub fn build(&self, src: &Source, table: &str) -> Result<Material, BadInput> {
        let err = |e: MaterialError| match e {
            MaterialError::InvalidParameter { key, value, expected } => src.error(table, &key, format!("{value} is out of range: expected {expected}")),
        };
        let prony = |p: &[[f64; 2]]| p.iter().map(|t| (t[0], t[1])).collect::<Vec<_>>();
        Ok(match self {
            RawMaterial::Elastic { e, nu } => Material::Bulk(BulkLaw::elastic(*e, *nu).map_err(err)?),
            RawMaterial::AnisotropicElastic { c } => Material::Bulk(BulkLaw::anisotropic(Tangent::from_fn(|i, j| c[i][j])).map_err(err)?),
            RawMaterial::Viscoelastic { e_inf, prony: p, nu } => Material::Bulk(BulkLaw::Viscoelastic(Viscoelastic::new(*e_inf, prony(p), *nu).map_err(err)?)),
            RawMaterial::AllenSearcy { delta_n, delta_t, sigma_f, e_inf, prony: p, a, m, penalty } => {
                let penalty = penalty.unwrap_or_else(|| AllenSearcy::initial_normal_stiffness(*delta_n, *e_inf, &prony(p)));
                Material::Cohesive(CohesiveLaw::AllenSearcy(AllenSearcy::new(*delta_n, *delta_t, *sigma_f, *e_inf, prony(p), *a, *m, penalty).map_err(err)?))
            }
            RawMaterial::Bilinear(r) | RawMaterial::Exponential(r) => {
                let kind = if matches!(self, RawMaterial::Bilinear(_)) { Softening::Bilinear } else { Softening::Exponential };
                Material::Cohesive(CohesiveLaw::RateIndependent(RateIndependent::new(kind, r.sigma_c, r.g_c, r.k0, r.beta, r.penalty.unwrap_or(r.k0)).map_err(err)?))
            }
        })
    }
}

/// The keys of an RVE/material file (also an `[rve.NAME]` table of a run config).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawRve {
    /// Required unless the run generates a realization per point (`[rve.NAME] generate`).
    pub mesh: Option<String>,
    #[serde(default)]
    pub plane: PlaneChoice,
    #[serde(default = "unit")]
    pub thickness: f64,
    /// `"affine"` (default, eq. 3.2), `"periodic"` (needs matching opposite edges), `"minimal"`
    /// (weakly imposed average strain) or `"traction"` (uniform traction, eq. 3.1; strain-driven
    /// in a run, where it is the minimal problem; stress-driven in `homogenize`).
    #[serde(default)]
    pub bc: BcChoice,
    /// Cohesive seams across the periodic border (only with `bc = "periodic"`): the cell
    /// becomes one tile of its tiling and cracks may cross the border. Seams follow the phases
    /// as inside the cell (matrix–matrix, matrix–particle; particle–particle only when the
    /// mesh has `ParticleCohesive`; other particle border nodes stay tied to their images).
    /// `"NAME"`: that cohesive material on every seam; `true`: each interface the law
    /// `[assign]` gives its set inside the cell (`Cohesive`, `Adhesive`, `ParticleCohesive`);
    /// a table `{ Cohesive = "czm", Adhesive = "adh" }`: those, the others from `[assign]`.
    /// Checked in [`build_rve_on`] (a toml value here, so the message can say what is expected).
    #[serde(default)]
    pub border_cohesive: Option<toml::Value>,
    pub materials: BTreeMap<String, RawMaterial>,
    pub assign: BTreeMap<String, String>,
}

fn unit() -> f64 {
    1.0
}

/// Reads a mesh file relative to `base` for an analysis under `plane`, printing reader warnings
/// to stderr.
///
/// A mesh whose triangles are all CPS3 (plane stress) under `plane = "strain"`, or all CPE3
/// under `"stress"`, is a warning naming both, not an error: the config's `plane` is what the
/// run uses (documented as such), and the letter in the Abaqus element type is often the
/// mesher's default rather than a choice (Gmsh writes CPS3 for every triangle, whatever the
/// analysis), so refusing it would refuse every such mesh for plane-strain work. The warning
/// says which one is used, so a forgotten `plane` key does not pass unseen.
pub fn load_mesh(src: &Source, table: &str, key: &str, base: &Path, file: &str, plane: Plane) -> Result<Mesh, BadInput> {
    let path = base.join(file);
    if !path.exists() {
        return Err(src.error(table, key, format!("mesh file {} does not exist", path.display())));
    }
    // Checked here so the message names the config line (the reader knows only the path).
    let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    if path.is_dir() || !matches!(ext.as_deref(), Some("inp" | "msh" | "vtu")) {
        return Err(src.error(table, key, format!("\"{file}\": expected a .inp, .msh or .vtu mesh file")));
    }
    let mf = multifrac::io::read_mesh(&path).map_err(BadInput::from)?;
    for w in &mf.warnings {
        eprintln!("warning: {w}");
    }
    if let Some(w) = plane_mismatch(&src.error(table, key, "").at.to_string(), file, mf.plane, plane) {
        eprintln!("warning: {w}");
    }
    Ok(mf.mesh)
}

/// The warning for a mesh whose element types say `mesh_plane` under an analysis of `plane`
/// (see [`load_mesh`]), if they differ; `at` is the config key naming the mesh.
pub fn plane_mismatch(at: &str, file: &str, mesh_plane: Option<Plane>, plane: Plane) -> Option<String> {
    let name = |p: Plane| if p == Plane::Strain { ("strain", "CPE3") } else { ("stress", "CPS3") };
    let mesh_plane = mesh_plane.filter(|m| *m != plane)?;
    let ((used, _), (_, element)) = (name(plane), name(mesh_plane));
    Some(format!(
        "{at}: mesh {file} has only {element} triangles (plane {}), the analysis is plane = \"{used}\": the run uses plane {used} (set plane = \"{}\" if the mesh is right)",
        name(mesh_plane).0,
        name(mesh_plane).0
    ))
}

/// Cell roles from `[assign]` (set → material name). Every cell must be assigned exactly once;
/// triangles need bulk laws and cohesive cells cohesive laws.
pub struct Assignment {
    pub bulk: Vec<BulkLaw>,
    pub cohesive: Vec<CohesiveLaw>,
    pub roles: Vec<Option<CellRole>>,
}

/// Assigns materials to element sets. `extra` is called for assignment values that are not
/// material names (e.g. RVE links) and returns whether it handled the set.
pub fn assign_materials(src: &Source, mesh: &Mesh, materials: &BTreeMap<String, Material>, assign: &[(String, String)]) -> Result<Assignment, BadInput> {
    let mut a = Assignment { bulk: Vec::new(), cohesive: Vec::new(), roles: vec![None; mesh.num_cells()] };
    let mut index: BTreeMap<&str, CellRole> = BTreeMap::new();
    for (set, name) in assign {
        let cells = mesh.element_set(set).ok_or_else(|| {
            src.error("assign", set, format!("element set `{set}` is not in the mesh (sets: {})", mesh.element_sets.keys().cloned().collect::<Vec<_>>().join(", ")))
        })?;
        let material = materials.get(name).ok_or_else(|| src.error("assign", set, format!("material `{name}` is not defined under [materials]")))?;
        let role = match index.get(name.as_str()) {
            Some(r) => *r,
            None => {
                let r = match material {
                    Material::Bulk(b) => {
                        a.bulk.push(b.clone());
                        CellRole::Bulk(a.bulk.len() - 1)
                    }
                    Material::Cohesive(c) => {
                        a.cohesive.push(c.clone());
                        CellRole::Cohesive(a.cohesive.len() - 1)
                    }
                };
                index.insert(name, r);
                r
            }
        };
        for &c in cells {
            let ok = matches!((mesh.cells[c], role), (Cell::Tri3(_), CellRole::Bulk(_)) | (Cell::Cohesive4(_), CellRole::Cohesive(_)));
            if !ok {
                let kind = if matches!(mesh.cells[c], Cell::Tri3(_)) { "a triangle (needs a bulk law)" } else { "a cohesive element (needs a cohesive law)" };
                return Err(src.error("assign", set, format!("material `{name}` cannot be used for element {}, which is {kind}", mesh.cell_labels[c])));
            }
            if a.roles[c].is_some() {
                return Err(src.error("assign", set, format!("element {} is assigned twice (it is in more than one assigned set)", mesh.cell_labels[c])));
            }
            a.roles[c] = Some(role);
        }
    }
    Ok(a)
}

/// Builds every `[materials.*]` table.
pub fn build_materials(src: &Source, prefix: &str, raw: &BTreeMap<String, RawMaterial>) -> Result<BTreeMap<String, Material>, BadInput> {
    raw.iter().map(|(name, m)| Ok((name.clone(), m.build(src, &format!("{prefix}materials.{name}"))?))).collect()
}

/// Error for the first unassigned cell, if any, naming the sets it is in (which `[assign]`
/// could name) or saying it is in none.
pub fn check_all_assigned(src: &Source, mesh: &Mesh, roles: &[Option<CellRole>]) -> Result<Vec<CellRole>, BadInput> {
    roles
        .iter()
        .enumerate()
        .map(|(c, r)| {
            r.ok_or_else(|| {
                let sets: Vec<&str> = mesh.element_sets.iter().filter(|(_, m)| m.binary_search(&c).is_ok()).map(|(n, _)| n.as_str()).collect();
                let kind = if matches!(mesh.cells[c], Cell::Tri3(_)) { "triangle" } else { "cohesive element" };
                let where_ = match sets.as_slice() {
                    [] => "it is in no element set of the mesh".to_string(),
                    [one] => format!("it is in element set `{one}`, which [assign] does not name"),
                    many => format!("it is in element sets {}, which [assign] does not name", many.iter().map(|n| format!("`{n}`")).collect::<Vec<_>>().join(", ")),
                };
                src.error("assign", "", format!("element {} ({kind}) is in no assigned element set: {where_}", mesh.cell_labels[c]))
            })
        })
        .collect()
}

/// An RVE definition read from a raw table; `table` is the prefix for messages (e.g. `rve.circle.`).
pub fn build_rve(src: &Source, base: &Path, prefix: &str, raw: &RawRve) -> Result<RveDefinition, BadInput> {
    let table = prefix.trim_end_matches('.');
    let file = raw.mesh.as_deref().ok_or_else(|| src.error(table, "", "missing key `mesh`: expected the RVE mesh file (.inp, .msh or .vtu)"))?;
    let mesh = load_mesh(src, table, "mesh", base, file, Plane::from(raw.plane))?;
    build_rve_on(src, prefix, raw, mesh, &format!("mesh {file}"))
}

/// [`build_rve`] on a given mesh (`what` names it in messages, e.g. "mesh rve.inp").
pub fn build_rve_on(src: &Source, prefix: &str, raw: &RawRve, mesh: Mesh, what: &str) -> Result<RveDefinition, BadInput> {
    let plane = Plane::from(raw.plane);
    if !(raw.thickness > 0.0 && raw.thickness.is_finite()) {
        return Err(src.error(prefix.trim_end_matches('.'), "thickness", format!("{}: expected a finite value > 0", raw.thickness)));
    }
    let materials = build_materials(src, prefix, &raw.materials)?;
    let assign: Vec<(String, String)> = raw.assign.iter().map(|(k, v)| (k.clone(), v.clone())).collect();
    let a = assign_materials(src, &mesh, &materials, &assign)?;
    let roles = check_all_assigned(src, &mesh, &a.roles)?;
    let table = prefix.trim_end_matches('.');
    let bc = BoundaryCondition::from(raw.bc);
    let border = raw.border_cohesive.as_ref().map(|value| border_laws(src, table, &materials, &raw.assign, value, bc)).transpose()?.flatten();
    let def = RveDefinition::new(ModelSpec { mesh, plane, thickness: raw.thickness, bulk_laws: a.bulk, cohesive_laws: a.cohesive, roles })
        .map_err(|e| BadInput::in_file(&src.path, e))?;
    match border {
        // The seams replace the edge ties of the periodic BC (with_border_seams makes it periodic).
        Some(laws) => def.with_border_seams(laws).map_err(|e| {
            let hint = match &e {
                RveError::NoSeamLaw { cell_set, .. } => format!(": name one, border_cohesive = {{ {cell_set} = \"…\" }}, or give `{cell_set}` a cohesive law in [assign]"),
                _ => String::new(),
            };
            src.error(table, "border_cohesive", format!("{e}{hint} ({what})"))
        }),
        None => def.with_boundary_condition(bc).map_err(|e| src.error(table, "bc", format!("{e} ({what})"))),
    }
}

/// The `model` values of the cohesive laws, for messages.
const COHESIVE_MODELS: &str = "model = \"exponential\", \"bilinear\" or \"allen_searcy\"";

/// What `border_cohesive` may be, for messages.
const BORDER_FORMS: &str =
    "a cohesive material name, true (the [assign] laws of the sets Cohesive, Adhesive, ParticleCohesive) or false, or a table such as { Cohesive = \"czm\", Adhesive = \"adh\" }";

/// The seams' laws of `border_cohesive` (only with the periodic boundary condition); `None`
/// for `false`. A material name is that law for every interface; `true` the law `[assign]`
/// gives each interface's set inside the cell; a table names laws by those set names, the
/// missing ones from `[assign]`. An interface left without a law is reported by
/// [`RveDefinition::with_border_seams`] only if the border has seams of it.
fn border_laws(
    src: &Source,
    table: &str,
    materials: &BTreeMap<String, Material>,
    assign: &BTreeMap<String, String>,
    value: &toml::Value,
    bc: BoundaryCondition,
) -> Result<Option<SeamLaws>, BadInput> {
    let key = "border_cohesive";
    if bc != BoundaryCondition::Periodic && value.as_bool() != Some(false) {
        return Err(src.error(table, key, format!("needs bc = \"periodic\" (bc is \"{}\"): the seams join the border to its periodic images", bc.name())));
    }
    let law = |name: &str, what: &str| match materials.get(name) {
        Some(Material::Cohesive(law)) => Ok(law.clone()),
        Some(Material::Bulk(_)) => Err(src.error(table, key, format!("{what}material `{name}` is a bulk material: expected a cohesive law ({COHESIVE_MODELS})"))),
        None => {
            let defined = materials.keys().cloned().collect::<Vec<_>>().join(", ");
            Err(src.error(table, key, format!("{what}material `{name}` is not defined under [materials] (defined: {defined})")))
        }
    };
    // The [assign] law of each interface's set inside the cell, where it is a cohesive law.
    let from_assign = || {
        Interface::ALL.into_iter().fold(SeamLaws::default(), |laws, k| match assign.get(k.cell_set()).and_then(|m| materials.get(m)) {
            Some(Material::Cohesive(law)) => laws.with(k, law.clone()),
            _ => laws,
        })
    };
    match value {
        toml::Value::Boolean(false) => Ok(None),
        toml::Value::Boolean(true) => Ok(Some(from_assign())),
        toml::Value::String(name) => Ok(Some(SeamLaws::uniform(law(name, "")?))),
        toml::Value::Table(t) => {
            let mut laws = from_assign();
            for (set, name) in t {
                let kind = Interface::ALL.into_iter().find(|k| k.cell_set() == set).ok_or_else(|| {
                    src.error(
                        table,
                        key,
                        format!("`{set}` is not an interface set: expected Cohesive (matrix–matrix), Adhesive (matrix–particle) or ParticleCohesive (particle–particle)"),
                    )
                })?;
                let name = name.as_str().ok_or_else(|| src.error(table, key, format!("`{set}` = {name}: expected a cohesive material name (a string)")))?;
                laws = laws.with(kind, law(name, &format!("{set}: "))?);
            }
            Ok(Some(laws))
        }
        other => Err(src.error(table, key, format!("{other}: expected {BORDER_FORMS}"))),
    }
}

/// Reads an RVE file (`multifrac homogenize RVE.toml`, or `file = …` in `[rve.NAME]`).
pub fn read_rve_file(path: &Path) -> Result<RveDefinition, BadInput> {
    let src = Source::read(path)?;
    crate::schema::check_rve(&src)?;
    let raw: RawRve = src.parse()?;
    build_rve(&src, &base_dir(path), "", &raw)
}

/// Per-point realizations: the materials, assignment, plane and bc of an RVE file on each of
/// `meshes` (named by `what`, e.g. "seed 7"), built in parallel; the file's own `mesh`, if it
/// has one, is not used (`warn`: say so).
pub fn read_rve_file_on(path: &Path, meshes: Vec<(Mesh, String)>, warn: bool) -> Result<Vec<RveDefinition>, BadInput> {
    let src = Source::read(path)?;
    crate::schema::check_rve(&src)?;
    let raw: RawRve = src.parse()?;
    if let (Some(m), true) = (&raw.mesh, warn) {
        eprintln!("warning: {}: mesh = \"{m}\" is not used: every linked point gets its own generated realization", src.path);
    }
    meshes.into_par_iter().map(|(mesh, what)| build_rve_on(&src, "", &raw, mesh, &format!("realization {what}"))).collect()
}

/// Directory of a config file (relative paths inside it are relative to it).
pub fn base_dir(path: &Path) -> PathBuf {
    path.parent().map(|p| if p.as_os_str().is_empty() { PathBuf::from(".") } else { p.to_path_buf() }).unwrap_or_else(|| PathBuf::from("."))
}
