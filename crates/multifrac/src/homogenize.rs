//! RVE analysis: the affine boundary condition u = ε̄·x (dissertation eq. 3.2; the printed
//! eqs. 4.1–4.8 are not affine and are not used), homogenized stress by volume average and by
//! boundary reactions, and the homogenized tangent C* by static condensation (default) or by
//! the reference's three probe loadings.
//!
//! Positions x are measured from the centre of the RVE's bounding box, so ε̄ = 0 leaves the
//! RVE in place; the homogenized quantities do not depend on that origin.
//!
//! Periodic boundary conditions ([`BoundaryCondition::Periodic`], see [`crate::periodic`]) are
//! the second option: the same machinery with the tied nodes' offsets in place of the boundary
//! values; the stresses, condensation and probes then work unchanged.
//!
//! The minimal kinematic boundary condition ([`BoundaryCondition::Minimal`]) imposes the average
//! strain only weakly: the fluctuation w = u − ε̄·x satisfies ∫_∂Ω sym(w ⊗ n) dS = 0 and nothing
//! else on the boundary (three linear multi-point constraints with Lagrange multipliers, see
//! [`crate::model::mean_strain`]); the multipliers are a uniform boundary traction t = λ·n and
//! equal the homogenized stress. Rigid motions: a node near the bottom-left corner is held at
//! ε̄·x (translation) and the y-component of a node near the bottom-right corner at its ε̄·x
//! (rotation). The constraint's antisymmetric part, the mean rotation of w, is left out and the
//! rotation is pinned instead: a rigid rotation changes neither the strains nor the symmetric
//! constraint, and at equilibrium the antisymmetric multiplier is zero (moment balance of the
//! uniform traction), so σ̄ and C* are the same, while K stays positive definite on the free DOFs
//! (Cholesky, the model's own pattern) instead of a saddle-point matrix. Both pinned reactions
//! vanish at equilibrium (the uniform traction is self-equilibrated).
//!
//! The uniform traction BC of eq. 3.1 ([`BoundaryCondition::Traction`]) under a prescribed
//! average strain, which is what the strain-driven FE² coupling asks of an RVE, is exactly the
//! minimal kinematic problem (its multiplier is the uniform traction σ̄), so an [`Rve`] of a
//! `Traction` definition runs it. Driven by a macro stress instead, it is [`StressDrivenRve`]
//! (`multifrac homogenize --bc traction`): t = σ·n on the boundary, the average strain read
//! from the boundary integral and C* = the inverse of the compliance.
//!
//! A periodic cell may also carry cohesive seams across its border
//! ([`RveDefinition::with_border_cohesive`], see [`crate::seams`]): ghost nodes tied to the
//! Left/Bottom nodes by the periods replace the edge ties, so the cell is exactly one tile of its
//! tiling and cracks may cross the border. The seams follow the phases on the two sides
//! (matrix–matrix, matrix–particle; particle–particle only when the particles crack, otherwise
//! those border nodes stay tied to their periodic images), each interface with its own law
//! ([`SeamLaws`]).
use crate::assembly::Pattern;
use crate::dof::dof;
use crate::material::{BulkResponse, CohesiveLaw};
use crate::mesh::{Cell, Mesh};
use crate::model::mean_strain::MeanStrain;
use crate::model::{CellRole, Model, ModelError, ModelSpec, SolveCounts};
use crate::periodic::{periodic_ties, PeriodicError};
use crate::seams::{border_seams, Interface, Phases};
use crate::solver::{NewtonSettings, Singularity, SolverError};
use crate::voigt::{isotropic_moduli, isotropic_tangent, Plane, Strain, Stress, Tangent};
use nalgebra::{Matrix3, Vector3};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// How the homogenized tangent is computed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TangentMethod {
    /// Static condensation of the converged RVE tangent onto the three affine modes.
    Condensation,
    /// Three probe loadings ε̄ + h·e_k from the committed state (not committed), forward differences.
    Probing { size: f64 },
}

impl TangentMethod {
    /// Default probe size for [`TangentMethod::Probing`] (strain units).
    pub const DEFAULT_PROBE: f64 = 1e-7;
}

/// How the macro strain is imposed on the RVE.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BoundaryCondition {
    /// u = ε̄·x on the whole boundary (eq. 3.2).
    Affine,
    /// Periodic fluctuations between opposite edges, corners on ε̄·x.
    Periodic,
    /// Minimal kinematic: only the boundary average of the strain is ε̄ (weakly imposed).
    Minimal,
    /// Uniform traction t = σ̄·n (eq. 3.1); under a prescribed ε̄ (FE²) solved as [`Self::Minimal`].
    Traction,
}

impl BoundaryCondition {
    /// The config spelling.
    pub fn name(self) -> &'static str {
        match self {
            BoundaryCondition::Affine => "affine",
            BoundaryCondition::Periodic => "periodic",
            BoundaryCondition::Minimal => "minimal",
            BoundaryCondition::Traction => "traction",
        }
    }
}

/// Why a mesh and its materials do not make an RVE, or not under the requested boundary
/// condition.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RveError {
    #[error("{0}")]
    Model(#[from] ModelError),
    #[error("{0}")]
    Periodic(#[from] PeriodicError),
    #[error("an RVE cannot contain linked (external) points")]
    LinkedPoints,
    #[error("the RVE mesh has no nodes")]
    NoNodes,
    #[error("border cohesive: the RVE already has cohesive seams across its border")]
    SeamsPresent,
    #[error("border cohesive: the mesh already has an element set `{set}`, the name of a seams' set; rename it")]
    SeamSetTaken { set: &'static str },
    #[error(
        "border cohesive: {count} border edge pairs are {interface} interfaces (seams in the set `{seam_set}`; inside the cell the set `{cell_set}`), but no law is given for them"
    )]
    NoSeamLaw { count: usize, interface: &'static str, seam_set: &'static str, cell_set: &'static str },
    #[error("border cohesive: node {node} cannot be the anchor: it is the master of a ghost, tied to its periodic image or used by no triangle")]
    AnchorNotFree { node: u64 },
    #[error("border cohesive: anchor index {index} is not a node of the mesh ({nodes} nodes)")]
    AnchorOutOfRange { index: usize, nodes: usize },
    #[error("border cohesive: no node can be the anchor (every triangle node is on a Left or Bottom edge)")]
    NoAnchor,
    #[error("cohesive seams across the border (border_cohesive) need the periodic boundary condition, not the {bc} one")]
    SeamsNeedPeriodic { bc: &'static str },
    #[error("traction BC: the boundary does not determine the average strain")]
    TractionIndeterminate,
    #[error("minimal/traction boundary condition: triangle edges cover {covered:.6} of the {side} side of the RVE's bounding box, of length {length:.6}: these BCs need the whole box boundary (no pore or gap on it)")]
    BoundaryGap { covered: f64, side: &'static str, length: f64 },
    #[error("minimal/traction boundary condition: the RVE has no boundary edges")]
    NoBoundaryEdges,
    #[error("minimal/traction boundary condition: no two boundary nodes far enough apart along x to hold the rotation")]
    NoRotationHold,
}

/// Everything needed to instantiate RVEs of one microstructure; all RVEs built from one
/// definition share its sparsity pattern and symbolic factorization.
#[derive(Clone)]
pub struct RveDefinition {
    /// The cell as a model: mesh (with the seams, if any), laws and roles.
    spec: ModelSpec,
    pattern: Arc<Pattern>,
    origin: [f64; 2],
    lo: [f64; 2],
    hi: [f64; 2],
    boundary: Vec<usize>,
    /// Prescribed DOFs and their values per unit ε̄_k (from ε̄·lever with the node's position
    /// from the origin, or for a periodic tie its offset from its master).
    levers: DofLevers,
    bc: BoundaryCondition,
    area: f64,
    border: Option<BorderCohesive>,
    /// The average-strain constraint of the minimal BC.
    mean: Option<MeanStrain>,
}

/// The cohesive seams across the border of a periodic RVE (see [`crate::seams`]).
#[derive(Debug, Clone, PartialEq)]
pub struct BorderCohesive {
    /// Per interface that has seams, the index of its law in the spec's `cohesive_laws`
    /// ([`ModelSpec::cohesive_laws`], role `CellRole::Cohesive(law)`), in [`Interface::ALL`] order.
    pub laws: Vec<(Interface, usize)>,
    /// The seam cells (also the element sets [`Interface::seam_set`]).
    pub cells: Vec<usize>,
    /// The interface of each seam cell.
    pub kinds: Vec<Interface>,
    /// Border nodes tied to their periodic image (particle–particle border edges of a cell
    /// whose particles do not crack), roots of the tie classes not counted.
    pub tied: Vec<usize>,
    /// The ghost nodes (images of Left/Bottom nodes on the Right/Top side).
    pub ghosts: Vec<usize>,
    /// The node prescribed at ε̄·(x − origin), which removes the rigid translation.
    pub anchor: usize,
}

/// The seams' cohesive law per interface ([`RveDefinition::with_border_seams`]): an interface
/// that has seams on the border needs one; the others are not used.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SeamLaws {
    laws: [Option<CohesiveLaw>; 3],
}

impl SeamLaws {
    /// `law` for every interface (`border_cohesive = "NAME"`).
    pub fn uniform(law: CohesiveLaw) -> SeamLaws {
        SeamLaws { laws: [Some(law.clone()), Some(law.clone()), Some(law)] }
    }

    /// The same laws with `law` for the seams of `interface`.
    pub fn with(mut self, interface: Interface, law: CohesiveLaw) -> SeamLaws {
        self.laws[interface.index()] = Some(law);
        self
    }

    /// The law of `interface`'s seams, if given.
    pub fn get(&self, interface: Interface) -> Option<&CohesiveLaw> {
        self.laws[interface.index()].as_ref()
    }
}

impl RveDefinition {
    /// Validates the RVE (roles, geometry) and precomputes its pattern and boundary nodes
    /// (every node on the bounding box, including cohesive duplicates).
    pub fn new(spec: ModelSpec) -> Result<RveDefinition, RveError> {
        let mesh = &spec.mesh;
        if spec.roles.iter().any(|r| matches!(r, CellRole::External(_))) {
            return Err(RveError::LinkedPoints);
        }
        if mesh.nodes.is_empty() {
            return Err(RveError::NoNodes);
        }
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for p in &mesh.nodes {
            for i in 0..2 {
                lo[i] = lo[i].min(p[i]);
                hi[i] = hi[i].max(p[i]);
            }
        }
        let size = (hi[0] - lo[0]).max(hi[1] - lo[1]);
        let tol = 1e-9 * size;
        let boundary: Vec<usize> = (0..mesh.num_nodes())
            .filter(|&n| {
                let p = mesh.nodes[n];
                (p[0] - lo[0]).abs() <= tol || (p[0] - hi[0]).abs() <= tol || (p[1] - lo[1]).abs() <= tol || (p[1] - hi[1]).abs() <= tol
            })
            .collect();
        let pattern = Arc::new(Pattern::new(mesh));
        let origin = [0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1])];
        let probe = Model::new(spec.clone(), Some(pattern.clone()))?;
        let area: f64 = (0..mesh.num_cells()).map(|c| probe.cell_area(c)).sum();
        let levers = dof_levers(affine_levers(mesh, &boundary, origin));
        Ok(RveDefinition { spec, pattern, origin, lo, hi, boundary, levers, bc: BoundaryCondition::Affine, area, border: None, mean: None })
    }

    /// The same RVE as a periodic cell whose border carries cohesive elements of `law` to its
    /// periodic images (`border_cohesive`; [`crate::seams`] explains the construction): one tile
    /// of its tiling, in which cracks may cross the border. `law` serves every interface;
    /// which border edge pairs get seams follows the mesh's sets ([`Phases::from_sets`]: a
    /// particle–particle pair is tied, not seamed, unless the particles crack; a mesh without
    /// `Phase2` gets a seam on every pair). See [`Self::with_border_seams`].
    pub fn with_border_cohesive(self, law: CohesiveLaw) -> Result<RveDefinition, RveError> {
        self.border_cohesive_with(SeamLaws::uniform(law), None)
    }

    /// As [`Self::with_border_cohesive`] with a chosen anchor node (0-based index of a node of
    /// the mesh that a triangle uses, that is not on a Left/Bottom edge paired with a seam and
    /// not tied to its periodic image).
    pub fn with_border_cohesive_anchored(self, law: CohesiveLaw, anchor: usize) -> Result<RveDefinition, RveError> {
        self.border_cohesive_with(SeamLaws::uniform(law), Some(anchor))
    }

    /// The same RVE as a periodic cell with cohesive seams across its border where the
    /// material can crack, each interface with its law from `laws`: the interface of a border
    /// edge pair is the one its two triangles form ([`Phases::from_sets`]), as inside the cell;
    /// particle–particle pairs of a cell whose particles do not crack are tied
    /// (`u(x⁺) = u(x⁻) + ε̄·(x⁺ − x⁻)`), so a particle cut by the border is whole across it. The
    /// boundary condition becomes [`BoundaryCondition::Periodic`]; the edge ties of
    /// [`Self::with_boundary_condition`] are not used (border duplicates are independent). Each
    /// interface with seams gets its law appended to the cohesive laws (in [`Interface::ALL`]
    /// order), its seams new cell labels after the largest ones and the element set
    /// [`Interface::seam_set`] (`BorderCohesive`, `BorderAdhesive`, `BorderParticleCohesive`);
    /// ghosts get node labels after the largest ones. The anchor is the node closest to the box
    /// centre that is neither the master of a ghost nor tied; σ̄ and C* do not depend on that
    /// choice. Errors: unmatched border edges (naming the edge), an interface with seams but no
    /// law, a definition that already has seams or one of the seam sets.
    pub fn with_border_seams(self, laws: SeamLaws) -> Result<RveDefinition, RveError> {
        self.border_cohesive_with(laws, None)
    }

    /// As [`Self::with_border_seams`] with a chosen anchor node (see
    /// [`Self::with_border_cohesive_anchored`]).
    pub fn with_border_seams_anchored(self, laws: SeamLaws, anchor: usize) -> Result<RveDefinition, RveError> {
        self.border_cohesive_with(laws, Some(anchor))
    }

    fn border_cohesive_with(self, laws: SeamLaws, anchor: Option<usize>) -> Result<RveDefinition, RveError> {
        if self.border.is_some() {
            return Err(RveError::SeamsPresent);
        }
        let mesh = &self.spec.mesh;
        if let Some(k) = Interface::ALL.into_iter().find(|k| mesh.element_set(k.seam_set()).is_some()) {
            return Err(RveError::SeamSetTaken { set: k.seam_set() });
        }
        let seams = border_seams(mesh, self.lo, self.hi, &Phases::from_sets(mesh))?;
        for kind in seams.interfaces() {
            if laws.get(kind).is_none() {
                let count = seams.kinds.iter().filter(|&&k| k == kind).count();
                return Err(RveError::NoSeamLaw { count, interface: kind.name(), seam_set: kind.seam_set(), cell_set: kind.cell_set() });
            }
        }
        let label = |n: usize| mesh.node_labels.get(n).copied().unwrap_or(n as u64 + 1);
        let anchor = match anchor {
            Some(a) if seams.can_anchor(mesh, a) => a,
            Some(a) if a < mesh.num_nodes() => {
                return Err(RveError::AnchorNotFree { node: label(a) });
            }
            Some(a) => return Err(RveError::AnchorOutOfRange { index: a, nodes: mesh.num_nodes() }),
            None => seams.default_anchor(mesh, self.origin).ok_or(RveError::NoAnchor)?,
        };
        let RveDefinition { mut spec, origin, lo, hi, .. } = self;
        let cells = seams.add_to(&mut spec.mesh);
        // One law per interface that has seams, appended in Interface::ALL order (a cell
        // without particles gets exactly the one law it got before seams followed the phases).
        let mut law_of = [usize::MAX; 3];
        let mut used = Vec::new();
        for kind in seams.interfaces() {
            spec.cohesive_laws.push(laws.get(kind).cloned().expect("checked above"));
            law_of[kind.index()] = spec.cohesive_laws.len() - 1;
            used.push((kind, law_of[kind.index()]));
        }
        spec.roles.extend(seams.kinds.iter().map(|k| CellRole::Cohesive(law_of[k.index()])));
        let mut def = RveDefinition::new(spec)?;
        // The ghosts sit on the box (to round-off): keep the cell's own box and origin.
        (def.lo, def.hi, def.origin) = (lo, hi, origin);
        let ties = seams.ties(&def.spec.mesh, anchor, origin);
        def.pattern = Arc::new(Pattern::with_node_map(&def.spec.mesh, ties.node_map));
        def.levers = dof_levers(ties.levers);
        def.bc = BoundaryCondition::Periodic;
        let ghosts = (seams.num_nodes..seams.num_nodes + seams.ghosts.len()).collect();
        def.border = Some(BorderCohesive { laws: used, cells, kinds: seams.kinds.clone(), tied: seams.ties.iter().map(|t| t.node).collect(), ghosts, anchor });
        Ok(def)
    }

    /// The cohesive seams across the border, if the RVE has them.
    pub fn border_cohesive(&self) -> Option<&BorderCohesive> {
        self.border.as_ref()
    }

    /// The same RVE with boundary condition `bc` (a periodic BC needs matching opposite edges;
    /// the error names the first node without a partner). An RVE with seams across its border
    /// ([`Self::with_border_cohesive`]) is periodic already: `Periodic` keeps it as it is, any
    /// other BC is an error.
    pub fn with_boundary_condition(mut self, bc: BoundaryCondition) -> Result<RveDefinition, RveError> {
        if self.border.is_some() {
            return match bc {
                BoundaryCondition::Periodic => Ok(self),
                other => Err(RveError::SeamsNeedPeriodic { bc: other.name() }),
            };
        }
        self.mean = None;
        match bc {
            BoundaryCondition::Affine => {
                self.pattern = self.plain_pattern();
                self.levers = dof_levers(affine_levers(&self.spec.mesh, &self.boundary, self.origin));
            }
            BoundaryCondition::Periodic => {
                let ties = periodic_ties(&self.spec.mesh, self.lo, self.hi, self.origin)?;
                self.pattern = Arc::new(Pattern::with_node_map(&self.spec.mesh, ties.node_map));
                self.levers = dof_levers(ties.levers);
            }
            BoundaryCondition::Minimal | BoundaryCondition::Traction => {
                let (levers, mean) = minimal_constraint(&self.spec.mesh, self.lo, self.hi, self.origin, self.spec.thickness)?;
                self.pattern = self.plain_pattern();
                self.levers = levers;
                self.mean = Some(mean);
            }
        }
        self.bc = bc;
        Ok(self)
    }

    /// The RVE under uniform traction driven by a macro stress ([`StressDrivenRve`]), in the
    /// virgin state, whatever this definition's own boundary condition (an RVE with seams
    /// across its border is refused: those need the periodic BC).
    pub fn stress_driven(&self) -> Result<StressDrivenRve, RveError> {
        if self.border.is_some() {
            return Err(RveError::SeamsNeedPeriodic { bc: "traction" });
        }
        let (levers, constraint) = minimal_constraint(&self.spec.mesh, self.lo, self.hi, self.origin, self.spec.thickness)?;
        let mut model = Model::new(self.spec.clone(), Some(self.plain_pattern()))?;
        for &(d, _) in &levers {
            model.prescribe(d, 0.0);
        }
        let to_traction = constraint.per_mode().transpose().try_inverse().ok_or(RveError::TractionIndeterminate)?;
        Ok(StressDrivenRve { model, to_traction: to_traction * (self.area * self.spec.thickness), constraint, settings: NewtonSettings::default(), dt: 0.0 })
    }

    /// The boundary condition.
    pub fn boundary_condition(&self) -> BoundaryCondition {
        self.bc
    }

    /// RVE area (sum of triangle areas; cohesive elements have none).
    pub fn area(&self) -> f64 {
        self.area
    }

    /// Nodes on the bounding box (all carry ε̄·x under the affine BC).
    pub fn boundary(&self) -> &[usize] {
        &self.boundary
    }

    /// Area fraction of each element set that holds triangles.
    pub fn volume_fractions(&self) -> Vec<(String, f64)> {
        let model = self.instantiate();
        self.spec
            .mesh
            .element_sets
            .iter()
            .filter_map(|(name, cells)| {
                let a: f64 = cells.iter().map(|&c| model.model.cell_area(c)).sum();
                (a > 0.0).then(|| (name.clone(), a / self.area))
            })
            .collect()
    }

    /// The pattern without node map (every node into its own DOFs): the one held when it has
    /// none (a definition's own, built once, also serves its boundary conditions without ties).
    fn plain_pattern(&self) -> Arc<Pattern> {
        match self.pattern.node_map() {
            None => self.pattern.clone(),
            Some(_) => Arc::new(Pattern::new(&self.spec.mesh)),
        }
    }

    /// The cell as a model: its mesh (with the seams, if any), laws and roles.
    pub fn spec(&self) -> &ModelSpec {
        &self.spec
    }

    /// The cell's mesh (with the seams, if any).
    pub fn mesh(&self) -> &Mesh {
        &self.spec.mesh
    }

    /// The cell's 2D idealization.
    pub fn plane(&self) -> Plane {
        self.spec.plane
    }

    /// A fresh RVE in the virgin state.
    pub fn instantiate(&self) -> Rve {
        let model = Model::new(self.spec.clone(), Some(self.pattern.clone())).expect("validated in RveDefinition::new");
        let modes = strain_modes(self.spec.mesh.num_nodes(), &self.levers);
        let mut rve = Rve {
            model,
            levers: self.levers.clone(),
            origin: self.origin,
            volume: self.area * self.spec.thickness,
            modes,
            strain_committed: Strain::zeros(),
            snapshot: None,
            method: TangentMethod::Condensation,
            settings: NewtonSettings::default(),
            last: None,
            last_trial: None,
            committed_linearization: None,
            cost: EvaluateCost::default(),
            continuation_solves: 0,
        };
        // Affine and periodic cells condense with the modes' products from the boundary cells
        // (`Model::set_condensation_modes`); the minimal BC condenses through its constraint.
        if self.mean.is_none() {
            rve.model.set_condensation_modes(rve.modes.clone());
        }
        rve.model.set_reuse_factors(true);
        if let Some(mean) = &self.mean {
            rve.model.set_mean_strain_constraint(mean.clone());
        }
        rve.prescribe(&Strain::zeros());
        rve
    }
}

/// The affine BC's prescribed nodes: every boundary node, with its position from `origin`.
fn affine_levers(mesh: &Mesh, boundary: &[usize], origin: [f64; 2]) -> Vec<(usize, [f64; 2])> {
    boundary.iter().map(|&n| (n, [mesh.nodes[n][0] - origin[0], mesh.nodes[n][1] - origin[1]])).collect()
}

/// Prescribed DOFs with their values per unit ε̄_k.
type DofLevers = Vec<(usize, [f64; 3])>;

/// Prescribed DOFs of node levers `(node, lever)`: `ε̄·lever` per unit ε̄ = e_xx, e_yy, γ_xy.
fn dof_levers(levers: Vec<(usize, [f64; 2])>) -> DofLevers {
    levers.into_iter().flat_map(|(n, [x, y])| [(dof(n, 0), [x, 0.0, 0.5 * y]), (dof(n, 1), [0.0, y, 0.5 * x])]).collect()
}

/// The minimal BC on the box `lo`–`hi` (positions from `origin`, thickness `t`): the pins
/// against rigid motion (see the module doc) as DOF levers, and the average-strain constraint:
/// F from the outward box normals of the triangle edges on the box (each node gets half of each
/// adjacent edge's length × normal), H = Fᵀ(affine field). Errors: a box side not fully covered
/// by triangle edges, pins too close to fix the rotation.
fn minimal_constraint(mesh: &Mesh, lo: [f64; 2], hi: [f64; 2], origin: [f64; 2], t: f64) -> Result<(DofLevers, MeanStrain), RveError> {
    let size = (hi[0] - lo[0]).max(hi[1] - lo[1]);
    let tol = 1e-9 * size;
    // Box sides as (axis, coordinate, outward normal sign).
    let sides = [(0, lo[0], -1.0), (0, hi[0], 1.0), (1, lo[1], -1.0), (1, hi[1], 1.0)];
    let mut area_normal = vec![[0.0f64; 2]; mesh.num_nodes()];
    let mut covered = [0.0f64; 4];
    for cell in &mesh.cells {
        let Cell::Tri3(nodes) = cell else { continue };
        for e in 0..3 {
            let (a, b) = (nodes[e], nodes[(e + 1) % 3]);
            let (pa, pb) = (mesh.nodes[a], mesh.nodes[b]);
            for (side, &(axis, at, sign)) in sides.iter().enumerate() {
                if (pa[axis] - at).abs() <= tol && (pb[axis] - at).abs() <= tol {
                    let half = 0.5 * (pa[1 - axis] - pb[1 - axis]).abs();
                    area_normal[a][axis] += sign * half;
                    area_normal[b][axis] += sign * half;
                    covered[side] += 2.0 * half;
                }
            }
        }
    }
    // The boundary integral needs the whole box boundary: with a gap (a pore cutting a side)
    // the uniform traction is not self-equilibrated and σ̄ would depend on the pins.
    let names = ["Left", "Right", "Bottom", "Top"];
    for (side, &(axis, _, _)) in sides.iter().enumerate() {
        let length = hi[1 - axis] - lo[1 - axis];
        if (covered[side] - length).abs() > 1e-6 * length {
            return Err(RveError::BoundaryGap { covered: covered[side], side: names[side], length });
        }
    }
    let on_boundary: Vec<usize> = (0..mesh.num_nodes()).filter(|&n| area_normal[n] != [0.0, 0.0]).collect();
    let mut forces = Vec::with_capacity(2 * on_boundary.len());
    for &n in &on_boundary {
        let [ax, ay] = area_normal[n];
        forces.push((dof(n, 0), [t * ax, 0.0, t * ay]));
        forces.push((dof(n, 1), [0.0, t * ay, t * ax]));
    }
    let affine = dof_levers(on_boundary.iter().map(|&n| (n, [mesh.nodes[n][0] - origin[0], mesh.nodes[n][1] - origin[1]])).collect());
    let mut per_mode = Matrix3::zeros();
    for ((_, f), (_, g)) in forces.iter().zip(&affine) {
        per_mode += Vector3::from(*f) * Vector3::from(*g).transpose();
    }
    // H = V_box·I (exactly, up to round-off) now that the sides are covered.
    let nearest = |target: [f64; 2]| {
        on_boundary.iter().copied().min_by(|&a, &b| {
            let d = |n: usize| (mesh.nodes[n][0] - target[0]).hypot(mesh.nodes[n][1] - target[1]);
            d(a).total_cmp(&d(b))
        })
    };
    let (Some(a), Some(b)) = (nearest(lo), nearest([hi[0], lo[1]])) else {
        return Err(RveError::NoBoundaryEdges);
    };
    if (mesh.nodes[b][0] - mesh.nodes[a][0]).abs() < 0.5 * (hi[0] - lo[0]) {
        return Err(RveError::NoRotationHold);
    }
    let lever = |n: usize| [mesh.nodes[n][0] - origin[0], mesh.nodes[n][1] - origin[1]];
    let mut levers = dof_levers(vec![(a, lever(a))]);
    levers.push(dof_levers(vec![(b, lever(b))])[1]);
    Ok((levers, MeanStrain::new(forces, per_mode)))
}

/// Full-DOF vectors of the prescribed values for unit ε̄ = e_xx, e_yy, γ_xy at every prescribed
/// DOF (the affine boundary field, the periodic offsets and corners, or the minimal BC's pins).
fn strain_modes(num_nodes: usize, levers: &[(usize, [f64; 3])]) -> Vec<Vec<f64>> {
    let n = 2 * num_nodes;
    let mut modes = vec![vec![0.0; n]; 3];
    for &(d, g) in levers {
        for k in 0..3 {
            modes[k][d] = g[k];
        }
    }
    modes
}

/// Committed state of an RVE kept outside its model (the model's own commit is used for
/// sub-steps inside one macro evaluation).
#[derive(Clone)]
struct Snapshot {
    u: Vec<f64>,
    history: Vec<f64>,
    time: f64,
}

/// One RVE attached to a macro integration point: a stateful material point with
/// evaluate (trial) / commit / revert.
pub struct Rve {
    model: Model,
    levers: DofLevers,
    origin: [f64; 2],
    volume: f64,
    modes: Vec<Vec<f64>>,
    strain_committed: Strain,
    snapshot: Option<Snapshot>,
    method: TangentMethod,
    settings: NewtonSettings,
    last: Option<BulkResponse>,
    /// The last trial solve of the current step, linearized: the start of the next evaluation
    /// in the same step (the next global iteration of nested coupling).
    last_trial: Option<Linearization>,
    /// The committed state, linearized: the start of the first evaluation of a step.
    committed_linearization: Option<Linearization>,
    cost: EvaluateCost,
    /// Continuation fractions solved by the last evaluation (0: Newton converged directly).
    continuation_solves: usize,
}

/// A converged RVE state with its linearized response to the macro strain, from which the
/// next solve starts (see `Rve::initial_guess`). Part of a checkpoint, so that a restarted
/// run takes the same Newton iterations as the uninterrupted one.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Linearization {
    pub strain: Strain,
    pub u: Vec<f64>,
    /// Time step the state was solved for.
    pub dt: f64,
    /// ∂u_free/∂ε̄_k of this state (the condensation's responses, [`crate::model::Condensation::response`]);
    /// `None` after a probed tangent, where the affine field takes its place.
    pub response: Option<Vec<Vec<f64>>>,
    /// For a committed state: the step that led to it.
    pub step: Option<StepIncrement>,
}

/// What one committed step tells of the next beyond the strain response of its end state: the
/// second-order terms of the predictor ([`StepIncrement::add_second_order`]).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StepIncrement {
    /// Macro strain change of the step.
    pub de: Strain,
    /// Length of the step (> 0).
    pub dt: f64,
    /// `(Δu − S̄·Δε̄)/dt` with `S̄` the mean of the strain responses at the step's start and end
    /// (trapezoidal rule, exact for a response quadratic in the strain; the end's alone where
    /// the start has none): how fast the displacements moved at fixed strain as the history
    /// relaxed and damaged.
    pub drift_rate: Vec<f64>,
    /// Change of `drift_rate` per unit time since the step before (between their midpoints);
    /// `None` after a first step.
    pub drift_acceleration: Option<Vec<f64>>,
    /// `(S_end − S_start)·Δε̄`, how the strain response changed along the step; `None` where
    /// either state has no responses (probed tangents).
    pub response_change: Option<Vec<f64>>,
}

impl StepIncrement {
    /// The step from a committed state with displacements `u_start` to `end` (macro strain
    /// change `de`), with `start_response`/`end_response` the strain responses to `de` of the
    /// two states (`start_response` only where both are the condensation's) and `before` the
    /// step that led to the start state. `None` for a step of no length.
    fn between(
        u_start: &[f64],
        end: &Linearization,
        de: Strain,
        (start_response, end_response): (Option<&[f64]>, &[f64]),
        before: Option<&StepIncrement>,
    ) -> Option<StepIncrement> {
        if end.dt <= 0.0 {
            return None;
        }
        let mean = |d: usize| start_response.map_or(end_response[d], |s| 0.5 * (s[d] + end_response[d]));
        let drift_rate: Vec<f64> = (0..u_start.len()).map(|d| (end.u[d] - u_start[d] - mean(d)) / end.dt).collect();
        let drift_acceleration = before.map(|b| drift_rate.iter().zip(&b.drift_rate).map(|(now, then)| (now - then) / (0.5 * (end.dt + b.dt))).collect());
        let response_change = start_response.map(|s| end_response.iter().zip(s).map(|(a, b)| a - b).collect());
        Some(StepIncrement { de, dt: end.dt, drift_rate, drift_acceleration, response_change })
    }

    /// Adds to `u`, a prediction from this step's end state `base` moved by its strain
    /// response to the next step's strain change `de` (length `dt`), what this step says
    /// beyond that response:
    /// - first order, the drift at the last step's rate — with the response at the step's end
    ///   in place of the trapezoidal mean, `(dt/Δt)·(Δu − S_end·Δε̄)`;
    /// - second order, the drift rate extrapolated to the next step's midpoint and the response
    ///   change continued along the strain path, `½ s²·(S_end − S_start)·Δε̄` with `s` the
    ///   projection of `de` on this step's `Δε̄` (`∫ S dε` over `de` with `S` linear along
    ///   the path; with the first-order part, the terms exact for a response quadratic in
    ///   strain and time), where they are under [`SECOND_ORDER_TRUST`] of the first-order
    ///   increment.
    ///
    /// Why second order: the first-order start left relative residuals of 1.2e-3–1.5e-3 on
    /// `bench_rve`'s 5 000-DOF and affine cells once damage grows, where one full Newton
    /// iteration lands just above the 1e-8 tolerance; with them 8e-5–3e-4, from which one
    /// iteration converges (RVE Newton iterations per step, both from the at-rest start:
    /// 2.05 → 1.45 and 2.50 → 1.75, BENCHMARKS.md).
    pub fn add_second_order(&self, u: &mut [f64], base: &[f64], de: &Strain, dt: f64) {
        let r = dt / self.dt;
        let along = self.de.norm_squared();
        let s = if along > 0.0 { de.dot(&self.de) / along } else { 0.0 };
        let ahead = 0.5 * (dt + self.dt);
        let half_change = |d: usize| self.response_change.as_ref().map_or(0.0, |c| 0.5 * c[d]);
        let first = |d: usize| dt * self.drift_rate[d] - r * half_change(d);
        let second = |d: usize| self.drift_acceleration.as_ref().map_or(0.0, |a| dt * ahead * a[d]) + (r + s * s) * half_change(d);
        let (mut first_norm, mut second_norm) = (0.0, 0.0);
        for (d, (ui, b)) in u.iter().zip(base).enumerate() {
            first_norm += (ui - b + first(d)).powi(2);
            second_norm += second(d).powi(2);
        }
        let trusted = second_norm.sqrt() <= SECOND_ORDER_TRUST * first_norm.sqrt();
        for (d, ui) in u.iter_mut().enumerate() {
            *ui += first(d) + if trusted { second(d) } else { 0.0 };
        }
    }
}

/// Largest size of the predictor's second-order terms, relative to its first-order increment,
/// at which they are added ([`StepIncrement::add_second_order`]).
///
/// Why: a Taylor correction that is not small says the last step crossed an event — the
/// onset of softening, a separating interface — beyond which its extrapolation misleads, and a
/// softening step can have several equilibria, the start choosing among them. Measured: 0.4–1.3 %
/// in the damaging pre-peak steps of `bench_rve`'s three cells; 7 % and 1 000 % at the softening
/// and the separation of the debonding cell in `homogenize_bc_minimal.rs`, where with the terms
/// the strain-driven minimal solve found an equilibrium 0.13 % off the stress-driven one at
/// the same strain.
pub const SECOND_ORDER_TRUST: f64 = 0.05;

/// What the last [`Rve::evaluate`] cost (benchmarks and `summary.json` → `timing`): wall time
/// of the nonlinear solve at the macro strain and of the tangent (a failed evaluation books
/// its whole time as solve), and the Newton iterations and factorizations it took.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct EvaluateCost {
    pub solve: Duration,
    pub tangent: Duration,
    pub counts: SolveCounts,
}

impl Rve {
    /// Chooses how the tangent is computed.
    pub fn set_tangent_method(&mut self, method: TangentMethod) {
        self.method = method;
    }

    /// Newton settings of the RVE solves.
    pub fn set_newton(&mut self, settings: NewtonSettings) {
        self.settings = settings;
    }

    /// Whether each solve's first Newton iteration reuses the factors of the previous solve
    /// (on by default, see [`Model::set_reuse_factors`]; off for comparisons).
    pub fn set_reuse_factors(&mut self, on: bool) {
        self.model.set_reuse_factors(on);
    }

    /// Whether the solves may iterate on held factors corrected for the interface points whose
    /// tangent jumped (on by default, see [`Model::set_rank_updates`]; off for comparisons).
    pub fn set_rank_updates(&mut self, on: bool) {
        self.model.set_rank_updates(on);
    }

    /// Whether the solves assemble the tangent matrix only where it is used (on by default, see
    /// [`Model::set_lazy_tangent`]; off for comparisons).
    pub fn set_lazy_tangent(&mut self, on: bool) {
        self.model.set_lazy_tangent(on);
    }

    /// The underlying finite element model (for output).
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// Committed macro strain.
    pub fn committed_strain(&self) -> Strain {
        self.strain_committed
    }

    /// Cost of the last evaluation, successful or not.
    pub fn last_cost(&self) -> EvaluateCost {
        self.cost
    }

    /// Continuation fractions the last solve needed (0 when Newton converged from the predictor).
    pub fn last_continuation_solves(&self) -> usize {
        self.continuation_solves
    }

    /// Wall time of one numeric factorization and solve of this RVE's tangent at its current
    /// state: the unit in which benchmarks state the cost of an RVE step. Leaves the committed
    /// state alone but re-evaluates the trial one, so read outputs before calling it.
    pub fn time_factorization_and_solve(&mut self, dt: f64) -> Result<Duration, SolverError> {
        self.model.time_factorization_and_solve(dt)
    }

    /// Last trial response.
    pub fn last_response(&self) -> Option<BulkResponse> {
        self.last
    }

    fn save_committed(&mut self) {
        self.snapshot = Some(Snapshot { u: self.model.committed_u().to_vec(), history: self.model.history().committed_values().to_vec(), time: self.model.time() });
    }

    fn restore_committed(&mut self) {
        if let Some(s) = &self.snapshot {
            let s = s.clone();
            self.model.restore_state(&s.u, &s.history, s.time);
        }
    }

    /// Solves the RVE for macro strain `strain`, `dt` after the committed state; the result is
    /// a trial state (commit or revert it). Its cost is in [`Rve::last_cost`] either way.
    pub fn evaluate(&mut self, strain: &Strain, dt: f64) -> Result<BulkResponse, SolverError> {
        if self.snapshot.is_none() {
            self.save_committed();
        }
        let (start, before) = (Instant::now(), self.model.solve_counts());
        let result = self.solve_and_linearize(strain, dt);
        let counts = self.model.solve_counts() - before;
        self.cost = match &result {
            Ok((_, solve)) => EvaluateCost { solve: *solve, tangent: start.elapsed().saturating_sub(*solve), counts },
            Err(_) => EvaluateCost { solve: start.elapsed(), tangent: Duration::ZERO, counts },
        };
        let response = result?.0;
        self.last = Some(response);
        Ok(response)
    }

    /// The solve and the tangent of [`Rve::evaluate`]; also returns the solve's wall time.
    ///
    /// Only the first evaluation of a step reuses the held factors in its first iteration: it
    /// starts a time step away from them (residual 0.03–0.1), where the previous factors save a
    /// factorization. A later evaluation within the step (a global iteration of nested FE²)
    /// starts nearly converged from the last trial, where one full iteration converges
    /// quadratically and its factors serve the condensation; measured on the main job, reusing
    /// there too added 30 % RVE iterations and 6 % CPU time.
    fn solve_and_linearize(&mut self, strain: &Strain, dt: f64) -> Result<(BulkResponse, Duration), SolverError> {
        let start = Instant::now();
        let first_of_step = self.last_trial.is_none();
        self.restore_committed();
        let guess = self.initial_guess(strain, dt);
        self.model.set_initial_guess(&guess);
        let stress = self.solve_to(strain, dt, first_of_step)?;
        let solve = start.elapsed();
        let (tangent, response) = match self.method {
            TangentMethod::Condensation => {
                let c = self.model.condense(&self.modes)?;
                (Tangent::from_fn(|j, k| c.matrix[j][k] / self.volume), Some(c.response))
            }
            TangentMethod::Probing { size } => (self.probed_tangent(strain, dt, &stress, size)?, None),
        };
        self.last_trial = Some(Linearization { strain: *strain, u: self.model.u().to_vec(), dt, response, step: None });
        Ok((BulkResponse { stress, szz: self.average_szz(), tangent }, solve))
    }

    /// Newton start for macro strain `strain` and time step `dt`: a converged state of this RVE
    /// moved by its linearized response to the strain change, `Σ_k (∂u/∂ε̄_k) Δε̄_k` (the
    /// condensation's responses; the affine field `Δε̄·x` before the first condensation or with
    /// probed tangents).
    /// - Within a step (the next global iteration): from the last trial, same `dt`.
    /// - First evaluation of a step: from the committed state, plus the second-order terms of
    ///   the step that led to it ([`StepIncrement::add_second_order`]): the drift at fixed
    ///   strain — the strain response alone misses what the history does over the step (the
    ///   viscoelastic tractions relax by e^(−dt/τ), damage grows with time): relative residuals
    ///   of 0.1–0.3 at the start measured on the main job's cell — and the change of the
    ///   response along the strain path.
    ///
    /// Why any start is consistent with the history update of the laws: every assembly
    /// integrates each law from the *committed* history to the current iterate, so the start
    /// of Newton does not enter the converged state — the step's solution from the committed
    /// state is the same whatever the start, and the predictor only decides how many
    /// iterations it takes (for an elastic cell the prediction is the solution and Newton takes
    /// none). Where Newton fails from this start, [`Rve::solve_to`] falls back to its
    /// continuation, which starts from the committed state.
    fn initial_guess(&self, strain: &Strain, dt: f64) -> Vec<f64> {
        let Some(from) = self.last_trial.as_ref().or(self.committed_linearization.as_ref()) else {
            let mut u = self.model.committed_u().to_vec();
            self.add_affine(&mut u, &(strain - self.strain_committed));
            return u;
        };
        let mut u = from.u.clone();
        let de = strain - from.strain;
        self.add_strain_response(&mut u, from.response.as_deref(), &de);
        if let Some(step) = &from.step {
            step.add_second_order(&mut u, &from.u, &de, dt);
        }
        u
    }

    /// Adds the linearized response to the strain change `de` to `u`: `response` (the
    /// condensation's), or the affine field where there is none.
    fn add_strain_response(&self, u: &mut [f64], response: Option<&[Vec<f64>]>, de: &Strain) {
        match response {
            Some(response) => {
                for (k, r) in response.iter().enumerate() {
                    u.iter_mut().zip(r).for_each(|(ui, ri)| *ui += de[k] * ri);
                }
            }
            None => self.add_affine(u, de),
        }
    }

    /// Adds the affine field `de·(x − origin)` to every node of `u`.
    fn add_affine(&self, u: &mut [f64], de: &Strain) {
        for (n, p) in self.model.mesh().nodes.iter().enumerate() {
            let (x, y) = (p[0] - self.origin[0], p[1] - self.origin[1]);
            u[dof(n, 0)] += de[0] * x + 0.5 * de[2] * y;
            u[dof(n, 1)] += 0.5 * de[2] * x + de[1] * y;
        }
    }

    /// Prescribes `ε̄·lever` at every prescribed DOF (and the average strain of the minimal BC)
    /// for the next solve.
    fn prescribe(&mut self, strain: &Strain) {
        for &(d, g) in &self.levers {
            self.model.prescribe(d, strain[0] * g[0] + strain[1] * g[1] + strain[2] * g[2]);
        }
        self.model.prescribe_mean_strain(strain);
    }

    /// Solves the RVE at macro strain `strain`, `dt` after the committed state, from the current
    /// `u` as Newton start, and commits the result inside the model (the RVE's own snapshot keeps
    /// the committed state of the macro step).
    ///
    /// When Newton fails from that start, the step is reached by continuation
    /// ([`Rve::continue_to`]): strain change and time step are both scaled by a fraction s → 1.
    /// Each fraction is solved from the *committed* history and is only a Newton start for the
    /// next, nothing is committed in between, so the end state is the solution of the single
    /// step from the committed state to (`strain`, `dt`) whatever fractions were taken, and the
    /// condensed tangent of that end state is the consistent tangent of the macro increment.
    /// Why not commit sub-steps: the response would then depend on the sub-step path through the
    /// history, and its consistent tangent would need the sensitivity of every history variable
    /// to ε̄; the macro step's own cut-back subdivides the time for all points at once. The time
    /// is scaled too because a point whose strain hardly changes still softens with time (the
    /// damage rate A·λ^m), and only a smaller time step eases that problem.
    fn solve_to(&mut self, strain: &Strain, dt: f64, reuse_held_factors: bool) -> Result<Stress, SolverError> {
        self.prescribe(strain);
        self.continuation_solves = 0;
        let start = self.model.u().to_vec();
        if self.model.solve_trial(1.0, dt, &self.settings, reuse_held_factors).is_err() {
            self.continue_to(&start, dt)?;
        }
        self.model.commit_trial(dt)?;
        Ok(self.boundary_stress())
    }

    /// Continuation from the committed state: fractions s of the strain change and of `dt`, each
    /// solved from the last converged one moved by the same fraction of the predicted change
    /// `predicted − u_committed` (the direct solve's start, [`Rve::initial_guess`]); a failed
    /// fraction is halved (at most `settings.max_cutbacks` times in all), a converged one
    /// doubles the next. Leaves the converged trial state at s = 1, or returns the last failure
    /// (iterations and residual).
    fn continue_to(&mut self, predicted: &[f64], dt: f64) -> Result<(), SolverError> {
        let mut u_done = self.model.committed_u().to_vec();
        let change: Vec<f64> = predicted.iter().zip(&u_done).map(|(p, c)| p - c).collect();
        let mut fractions = Fractions::new(self.settings.max_cutbacks);
        while let Some(s) = fractions.next_fraction() {
            let step = s - fractions.done();
            let start: Vec<f64> = u_done.iter().zip(&change).map(|(u, d)| u + step * d).collect();
            self.model.set_initial_guess(&start);
            self.continuation_solves += 1;
            match self.model.solve_trial(s, s * dt, &self.settings, false) {
                Ok(_) => {
                    fractions.converged(s);
                    u_done.copy_from_slice(self.model.u());
                }
                Err(e) => {
                    if !fractions.failed(s) {
                        return Err(e);
                    }
                }
            }
        }
        Ok(())
    }

    /// σ̄ = (1/V) Σ_boundary sym(f ⊗ x) from the reactions, i.e. σ̄_j = g_j·f / V; under the
    /// minimal BC from the multiplier, the uniform boundary traction: σ̄ = Hᵀλ / V (= λ when the
    /// triangles fill the box).
    pub fn boundary_stress(&self) -> Stress {
        match self.model.mean_strain_forces() {
            Some(f) => f / self.volume,
            None => Stress::from_fn(|j, _| self.modes[j].iter().zip(self.model.f_int()).map(|(g, f)| g * f).sum::<f64>() / self.volume),
        }
    }

    /// σ̄ = (1/A) Σ_e A_e σ_e over the triangles.
    pub fn volume_average_stress(&self) -> Stress {
        let mut s = Stress::zeros();
        for (c, out) in self.model.outputs().iter().enumerate() {
            s += out.stress * self.model.cell_area(c);
        }
        s * (self.model.thickness() / self.volume)
    }

    fn average_szz(&self) -> f64 {
        let s: f64 = self.model.outputs().iter().enumerate().map(|(c, o)| o.szz * self.model.cell_area(c)).sum();
        s * self.model.thickness() / self.volume
    }

    /// Forward-difference probes from the committed state; the trial state at `strain` is
    /// restored afterwards, so probing never commits anything.
    fn probed_tangent(&mut self, strain: &Strain, dt: f64, stress: &Stress, h: f64) -> Result<Tangent, SolverError> {
        let (u_trial, hist_trial) = (self.model.u().to_vec(), self.model.history().trial_values().to_vec());
        // `solve_to` committed the trial inside the model; `commit` reads it from there.
        let (hist_step, time_step) = (self.model.history().committed_values().to_vec(), self.model.time());
        let outputs_trial = self.model.outputs().to_vec();
        let f_trial = self.model.f_int().to_vec();
        let mut c = Tangent::zeros();
        for k in 0..3 {
            self.restore_committed();
            self.model.set_initial_guess(&u_trial);
            let mut e = *strain;
            e[k] += h;
            let s = self.solve_to(&e, dt, false)?;
            c.set_column(k, &((s - stress) / h));
        }
        // Back to the trial state at `strain` (the probes overwrote the model's state), with the
        // model's own committed state at the end of the step, as after a plain solve.
        self.model.restore_state(&u_trial, &hist_step, time_step);
        self.prescribe(strain);
        self.model.restore_trial(&u_trial, &hist_trial, &outputs_trial, &f_trial);
        Ok(c)
    }

    /// Accepts the last trial state.
    pub fn commit(&mut self, strain: &Strain) {
        let start = self.committed_linearization.take();
        self.committed_linearization = self.last_trial.take().map(|mut end| {
            if let Some(old) = &self.snapshot {
                let de = end.strain - self.strain_committed;
                let response = |r: Option<&[Vec<f64>]>| {
                    let mut v = vec![0.0; old.u.len()];
                    self.add_strain_response(&mut v, r, &de);
                    v
                };
                let end_response = response(end.response.as_deref());
                let start_response = start.as_ref().and_then(|s| s.response.as_deref()).filter(|_| end.response.is_some()).map(|r| response(Some(r)));
                let before = start.as_ref().and_then(|s| s.step.as_ref());
                end.step = StepIncrement::between(&old.u, &end, de, (start_response.as_deref(), &end_response), before);
            }
            end
        });
        self.strain_committed = *strain;
        self.save_committed();
    }

    /// Solves the RVE at its committed macro strain `dt` later (the initial tangent of a linked
    /// point, before its first step) and discards that trial state; when the committed state
    /// was in equilibrium there (Newton took no iteration, so the trial *is* the committed state
    /// a time step on), its linearization is kept as the predictor of the first step.
    ///
    /// Why: without it the first step starts from the affine field `Δε̄·x`, far from the
    /// heterogeneous cell's fluctuations (relative residual 0.9 measured on `bench_rve`'s affine
    /// cell, against 0.006 from the condensation's responses), and takes a second
    /// factorization.
    pub fn linearize_at_rest(&mut self, dt: f64) -> Result<BulkResponse, SolverError> {
        let strain = self.strain_committed;
        let response = self.evaluate(&strain, dt)?;
        let at_rest = self.cost.counts.newton_iterations == 0 && self.continuation_solves == 0;
        let linearization = self.last_trial.take().filter(|_| at_rest);
        self.revert();
        if linearization.is_some() {
            self.committed_linearization = linearization;
        }
        Ok(response)
    }

    /// Discards the trial state.
    pub fn revert(&mut self) {
        self.last_trial = None;
        self.restore_committed();
    }

    /// Raw committed state (checkpoints): displacements, history, time, macro strain.
    pub fn committed_state(&self) -> (Vec<f64>, Vec<f64>, f64, Strain) {
        match &self.snapshot {
            Some(s) => (s.u.clone(), s.history.clone(), s.time, self.strain_committed),
            None => (self.model.committed_u().to_vec(), self.model.history().committed_values().to_vec(), self.model.time(), self.strain_committed),
        }
    }

    /// Restores the LU/Cholesky choice of the RVE's solver saved with its state
    /// ([`Model::solver_uses_lu`]).
    pub fn set_solver_lu(&mut self, lu: bool) {
        self.model.set_solver_lu(lu);
    }

    /// The matrix of the factors the next solve's first iteration reuses
    /// ([`Model::set_reuse_factors`]); saved with the state so a restored RVE iterates alike.
    pub fn factored_tangent(&self) -> Option<&[f64]> {
        self.model.factored_tangent()
    }

    /// Factors a matrix saved from [`Rve::factored_tangent`] again; `false` if it does not fit.
    pub fn restore_factored_tangent(&mut self, values: &[f64]) -> Result<bool, SolverError> {
        self.model.restore_factored_tangent(values)
    }

    /// The predictor of the committed state (checkpoints).
    pub fn committed_linearization(&self) -> Option<&Linearization> {
        self.committed_linearization.as_ref()
    }

    /// Restores the predictor saved by [`Rve::committed_linearization`], after
    /// [`Rve::restore_committed_state`] (which clears it); false if its vectors do not fit
    /// this RVE's DOFs.
    pub fn restore_committed_linearization(&mut self, l: Option<Linearization>) -> bool {
        let n = self.model.num_dofs();
        let fits = l.as_ref().is_none_or(|l| {
            l.u.len() == n
                && l.response.as_ref().is_none_or(|r| r.len() == self.modes.len() && r.iter().all(|v| v.len() == n))
                && l.step.as_ref().is_none_or(|s| [Some(&s.drift_rate), s.drift_acceleration.as_ref(), s.response_change.as_ref()].into_iter().flatten().all(|v| v.len() == n))
        });
        if fits {
            self.committed_linearization = l;
        }
        fits
    }

    /// Restores a committed state saved by [`Rve::committed_state`]; the predictor is cleared
    /// (see [`Rve::restore_committed_linearization`]).
    pub fn restore_committed_state(&mut self, u: &[f64], history: &[f64], time: f64, strain: Strain) -> bool {
        if !self.model.restore_state(u, history, time) {
            return false;
        }
        self.strain_committed = strain;
        self.committed_linearization = None;
        self.last_trial = None;
        self.save_committed();
        true
    }
}

/// The fractions of an RVE's continuation ([`Rve::continue_to`]): from 0 to 1, the first try
/// half the way, a converged fraction doubles the next step, a failed one halves it, at most
/// `max_halvings` halvings in all.
///
/// A failed fraction is halved until the next one differs from it: after a success doubled the
/// step, the fraction is clamped at 1, and one halving can leave it there. Solving the same
/// fraction again repeats the same failure (same start, same committed history), which cost
/// 50 RVE iterations each time in the fibre beam's localization step. Every halving still
/// counts, so the fractions tried are those of plain halving with the repeats left out.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Fractions {
    done: f64,
    step: f64,
    halvings: usize,
    max_halvings: usize,
}

impl Fractions {
    fn new(max_halvings: usize) -> Fractions {
        Fractions { done: 0.0, step: 0.5, halvings: 0, max_halvings }
    }

    /// The fraction reached so far.
    fn done(&self) -> f64 {
        self.done
    }

    /// The next fraction to solve; `None` once 1 is reached.
    fn next_fraction(&self) -> Option<f64> {
        (self.done < 1.0).then(|| (self.done + self.step).min(1.0))
    }

    /// Fraction `s` converged.
    fn converged(&mut self, s: f64) {
        self.done = s;
        self.step *= 2.0;
    }

    /// Fraction `s` failed; `false` when the halvings are used up.
    fn failed(&mut self, s: f64) -> bool {
        loop {
            self.halvings += 1;
            if self.halvings > self.max_halvings {
                return false;
            }
            self.step *= 0.5;
            if self.next_fraction().is_some_and(|next| next < s) {
                return true;
            }
        }
    }
}

/// The RVE under the uniform boundary traction t = σ_t·n of eq. 3.1, driven by a macro stress:
/// the stress-driven counterpart of the minimal BC (`multifrac homogenize --bc traction`). The
/// boundary forces are `F σ_t` (F of [`crate::model::mean_strain`]) with σ_t chosen so that the
/// homogenized stress (1/V) Σ sym(f ⊗ x) is the given σ̄; the average strain is read from the
/// boundary integral, ε̄ = H⁻¹ Fᵀu = (1/V_box) ∫ sym(u ⊗ n) dS. Rigid motions are held by the
/// minimal BC's pins, whose reactions vanish because the traction is self-equilibrated.
pub struct StressDrivenRve {
    model: Model,
    /// F and H (its constraint is not imposed here: it only measures).
    constraint: MeanStrain,
    /// σ_t per unit σ̄: V H⁻ᵀ.
    to_traction: Matrix3<f64>,
    settings: NewtonSettings,
    /// Time step of the last solve.
    dt: f64,
}

impl StressDrivenRve {
    /// Newton settings of the solves.
    pub fn set_newton(&mut self, settings: NewtonSettings) {
        self.settings = settings;
    }

    /// The underlying finite element model.
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// External forces `F σ_t` of the homogenized stress `stress`.
    fn forces(&self, stress: &Stress) -> Vec<f64> {
        let traction = self.to_traction * stress;
        let mut f = vec![0.0; self.model.num_dofs()];
        for &(d, g) in self.constraint.forces() {
            f[d] = Vector3::from(g).dot(&traction);
        }
        f
    }

    /// Solves for the homogenized stress `stress`, `dt` after the committed state, from the
    /// current displacements (one Newton solve, no cut-back; the caller chooses the steps).
    /// Leaves a trial state (see [`Self::commit`]) and returns its average strain.
    pub fn solve(&mut self, stress: &Stress, dt: f64) -> Result<Strain, SolverError> {
        let f = self.forces(stress);
        self.model.set_external_forces(&f);
        self.model.solve_trial(1.0, dt, &self.settings, false)?;
        self.dt = dt;
        Ok(self.strain())
    }

    /// Accepts the last trial state.
    pub fn commit(&mut self) -> Result<(), SolverError> {
        self.model.commit_trial(self.dt)
    }

    /// Average strain of the current displacements.
    pub fn strain(&self) -> Strain {
        self.average_strain(self.model.u())
    }

    /// H⁻¹ Fᵀu: the boundary average of sym(u ⊗ n) (H is V_box·I for a box covered by edges).
    fn average_strain(&self, u: &[f64]) -> Strain {
        let value = self.constraint.forces().iter().fold(Vector3::zeros(), |acc: Vector3<f64>, &(d, g)| acc + Vector3::from(g) * u[d]);
        self.constraint.per_mode().lu().solve(&value).unwrap_or_else(Strain::zeros)
    }

    /// The consistent tangent dσ̄/dε̄ of the last solve: the compliance dε̄/dσ̄ from three
    /// unit-stress load cases on the tangent of the converged state (factorized afresh), inverted.
    pub fn tangent(&mut self) -> Result<Tangent, SolverError> {
        let n = self.model.num_dofs();
        let mut scratch = vec![0.0; n];
        self.model.assemble_residual(self.dt, &vec![0.0; n], &mut scratch)?;
        let mut columns: Vec<Vec<f64>> = (0..3).map(|k| self.forces(&Stress::from_fn(|i, _| if i == k { 1.0 } else { 0.0 }))).collect();
        let mut views: Vec<&mut [f64]> = columns.iter_mut().map(|c| c.as_mut_slice()).collect();
        self.model.factorize_and_solve(&mut views)?;
        let mut compliance = Tangent::zeros();
        for (k, x) in columns.iter().enumerate() {
            compliance.set_column(k, &self.average_strain(x));
        }
        compliance.try_inverse().ok_or(SolverError::Singular(Singularity::TractionCompliance))
    }
}

/// Closest isotropic tangent (orthogonal projection on the isotropic tensors): 2D bulk
/// k = (C11 + C22 + C12 + C21)/4 and shear μ = [(C11 + C22 − C12 − C21)/4 + C33]/2. This replaces
/// the 3D-style formulas 4.10–4.11, which are ambiguous in 2D. Returns the tangent with
/// λ = k − μ and the equivalent (E*, ν*) for the plane idealization (plane strain:
/// E = μ(3λ+2μ)/(λ+μ), ν = λ/(2(λ+μ)); plane stress: E = 4kμ/(k+μ), ν = (k−μ)/(k+μ)).
pub fn isotropic_projection(c: &Tangent, plane: Plane) -> (Tangent, f64, f64) {
    let (k, mu) = isotropic_moduli(c);
    let (e, nu) = match plane {
        Plane::Strain => {
            let lambda = k - mu;
            (mu * (3.0 * lambda + 2.0 * mu) / (lambda + mu), lambda / (2.0 * (lambda + mu)))
        }
        Plane::Stress => (4.0 * k * mu / (k + mu), (k - mu) / (k + mu)),
    };
    (isotropic_tangent(plane, e, nu), e, nu)
}

#[cfg(test)]
mod tests {
    use super::{Fractions, Linearization, StepIncrement, SECOND_ORDER_TRUST};
    use crate::voigt::Strain;

    /// The schedule before repeats were left out (the reference): halve the nominal step once
    /// per failure, whatever the next fraction. Returns the fractions tried and whether 1 was
    /// reached.
    fn plain_halving(max_halvings: usize, fails: &mut dyn FnMut(f64, f64) -> bool) -> (Vec<(f64, f64)>, bool) {
        let (mut done, mut h, mut halvings, mut tried) = (0.0f64, 0.5f64, 0, Vec::new());
        while done < 1.0 {
            let s = (done + h).min(1.0);
            tried.push((done, s));
            if fails(done, s) {
                halvings += 1;
                if halvings > max_halvings {
                    return (tried, false);
                }
                h *= 0.5;
            } else {
                done = s;
                h *= 2.0;
            }
        }
        (tried, true)
    }

    fn schedule(max_halvings: usize, fails: &mut dyn FnMut(f64, f64) -> bool) -> (Vec<(f64, f64)>, bool) {
        let (mut f, mut tried) = (Fractions::new(max_halvings), Vec::new());
        while let Some(s) = f.next_fraction() {
            tried.push((f.done(), s));
            if fails(f.done(), s) {
                if !f.failed(s) {
                    return (tried, false);
                }
            } else {
                f.converged(s);
            }
        }
        (tried, true)
    }

    /// Source: the rule of `Fractions` (docs there). Setup: 4 000 deterministic failure patterns,
    /// each fraction (from, to) failing or not by a hash of its bits with a pattern-dependent
    /// failure rate, with 6 and with 40 halvings allowed. Expected, exactly: the fractions tried
    /// are the reference's with its immediate repeats removed (a repeat has the same start and
    /// history, so the same outcome), the same end (1 reached or halvings used up), and no
    /// fraction is tried twice in a row.
    #[test]
    fn the_schedule_is_plain_halving_without_its_repeats() {
        let mut repeats_seen = 0;
        for pattern in 0u64..4000 {
            let rate = (pattern % 97) as f64 / 97.0;
            let mut fails = |from: f64, to: f64| {
                let mut x = from.to_bits() ^ to.to_bits().rotate_left(17) ^ pattern.wrapping_mul(0x9E37_79B9_7F4A_7C15);
                x ^= x >> 33;
                x = x.wrapping_mul(0xff51_afd7_ed55_8ccd);
                x ^= x >> 33;
                ((x >> 11) as f64) / ((1u64 << 53) as f64) < rate
            };
            for max in [6, 40] {
                let (reference, reached) = plain_halving(max, &mut fails);
                let mut without_repeats = reference.clone();
                without_repeats.dedup();
                repeats_seen += reference.len() - without_repeats.len();
                let (tried, ok) = schedule(max, &mut fails);
                assert_eq!(tried, without_repeats, "pattern {pattern}, {max} halvings");
                assert_eq!(ok, reached, "pattern {pattern}, {max} halvings");
                assert!(tried.windows(2).all(|w| w[0] != w[1]));
            }
        }
        assert!(repeats_seen > 1000, "the patterns must exercise the repeats ({repeats_seen})");
    }

    /// A field quadratic in macro strain and time, `u_d(ε, t) = a_d·ε + ½ εᵀB_d ε + c_d t +
    /// ½ q_d t² + t·e_d·ε` (4 DOFs, coefficients of mixed signs), with its exact strain
    /// response `∂u/∂ε`, sampled along a proportional path ε = ε̇·t.
    struct Quadratic {
        scale: f64,
    }

    impl Quadratic {
        fn u(&self, e: &Strain, t: f64) -> Vec<f64> {
            (0..4)
                .map(|d| {
                    let (a, b, c, q, m) = Self::coefficients(d);
                    let quad: f64 = (0..3).map(|i| (0..3).map(|j| e[i] * b[i][j] * e[j]).sum::<f64>()).sum();
                    a.dot(e) + self.scale * 0.5 * quad + c * t + self.scale * (0.5 * q * t * t + t * m.dot(e))
                })
                .collect()
        }

        /// `response[k][d] = ∂u_d/∂ε_k`.
        fn response(&self, e: &Strain, t: f64) -> Vec<Vec<f64>> {
            (0..3)
                .map(|k| {
                    (0..4)
                        .map(|d| {
                            let (a, b, _, _, m) = Self::coefficients(d);
                            a[k] + self.scale * ((0..3).map(|j| 0.5 * (b[k][j] + b[j][k]) * e[j]).sum::<f64>() + t * m[k])
                        })
                        .collect()
                })
                .collect()
        }

        fn coefficients(d: usize) -> (Strain, [[f64; 3]; 3], f64, f64, Strain) {
            let f = d as f64 + 1.0;
            let a = Strain::new(2.0 * f, -1.0 + f, 0.5 * f);
            let b = [[30.0 * f, -7.0, 3.0], [5.0, -20.0 + f, 11.0], [-4.0, 9.0 * f, 16.0]];
            (a, b, 1e-3 * f, -2e-3 * f, Strain::new(0.4 * f, -0.3, 0.2 * f))
        }

        fn linearization(&self, e: Strain, t: f64, dt: f64) -> Linearization {
            Linearization { strain: e, u: self.u(&e, t), dt, response: Some(self.response(&e, t)), step: None }
        }
    }

    fn apply(response: &[Vec<f64>], de: &Strain) -> Vec<f64> {
        (0..response[0].len()).map(|d| (0..3).map(|k| response[k][d] * de[k]).sum()).collect()
    }

    /// Source: Taylor's theorem — along a path with ε̄ proportional to t, a field quadratic in
    /// (ε̄, t) is reproduced exactly by the trapezoidal drift, its rate extrapolated linearly
    /// in time and the response change continued along the path (the second-order predictor).
    /// Setup: `Quadratic` at t = 0, 0.7, 1.6 (unequal steps), predicting t = 2.1 (a shorter
    /// step); small quadratic terms (scale 1e-2, strain 1e-3: far under the trust bound).
    /// Expected: the prediction equals u(ε̄(2.1), 2.1) to 1e-12 relative (round-off of sums of
    /// terms of size ~1); the first-order start alone misses by more than 1e-7 (the quadratic
    /// terms' size), so the test sees the second-order terms.
    #[test]
    fn the_second_order_predictor_is_exact_for_a_quadratic_field() {
        let field = Quadratic { scale: 1e-2 };
        let rate = Strain::new(1e-3, -0.4e-3, 0.7e-3);
        let times = [0.0, 0.7, 1.6, 2.1];
        let lin: Vec<Linearization> = (0..3).map(|i| field.linearization(rate * times[i], times[i], if i == 0 { 0.0 } else { times[i] - times[i - 1] })).collect();
        let step = |i: usize, before: Option<&StepIncrement>| {
            let de = lin[i].strain - lin[i - 1].strain;
            let (start, end) = (apply(lin[i - 1].response.as_ref().unwrap(), &de), apply(lin[i].response.as_ref().unwrap(), &de));
            StepIncrement::between(&lin[i - 1].u, &lin[i], de, (Some(&start), &end), before).unwrap()
        };
        let first = step(1, None);
        let second = step(2, Some(&first));
        let (e3, dt) = (rate * times[3], times[3] - times[2]);
        let de = e3 - lin[2].strain;
        let base: Vec<f64> = lin[2].u.iter().zip(apply(lin[2].response.as_ref().unwrap(), &de)).map(|(u, s)| u + s).collect();
        let mut predicted = base.clone();
        second.add_second_order(&mut predicted, &base, &de, dt);
        let exact = field.u(&e3, times[3]);
        let size = exact.iter().map(|v| v.abs()).fold(0.0, f64::max);
        for (p, x) in predicted.iter().zip(&exact) {
            assert!((p - x).abs() <= 1e-12 * size, "predicted {p} vs exact {x}");
        }
        let first_order: Vec<f64> =
            base.iter().enumerate().map(|(d, b)| b + dt * second.drift_rate[d] - dt / second.dt * 0.5 * second.response_change.as_ref().unwrap()[d]).collect();
        assert!(first_order.iter().zip(&exact).any(|(p, x)| (p - x).abs() > 1e-7 * size), "the quadratic terms must matter");
    }

    /// Source: the predictor's trust bound (`SECOND_ORDER_TRUST`) and its first-order part,
    /// `u_end + S_end·Δε̄ + (dt/Δt)·(Δu − S_end·Δε̄_step)`, the start before the second-order
    /// terms. Setup: `Quadratic` with quadratic terms 10⁶ times larger (scale 1e4, an event
    /// such as a separating interface), where the second-order terms exceed the bound.
    /// Expected: the prediction is that first-order start, built here from the states directly,
    /// to 1e-12 relative.
    #[test]
    fn large_second_order_terms_leave_the_first_order_start() {
        let field = Quadratic { scale: 1e4 };
        let rate = Strain::new(1e-3, -0.4e-3, 0.7e-3);
        let lin: Vec<Linearization> = [0.0, 1.0, 2.0].iter().map(|&t| field.linearization(rate * t, t, 1.0)).collect();
        let steps: Vec<StepIncrement> = (1..3)
            .scan(None, |before: &mut Option<StepIncrement>, i| {
                let de = lin[i].strain - lin[i - 1].strain;
                let (start, end) = (apply(lin[i - 1].response.as_ref().unwrap(), &de), apply(lin[i].response.as_ref().unwrap(), &de));
                *before = StepIncrement::between(&lin[i - 1].u, &lin[i], de, (Some(&start), &end), before.as_ref());
                before.clone()
            })
            .collect();
        let (de, dt) = (rate * 1.5, 1.5);
        let base: Vec<f64> = lin[2].u.iter().zip(apply(lin[2].response.as_ref().unwrap(), &de)).map(|(u, s)| u + s).collect();
        let mut predicted = base.clone();
        steps[1].add_second_order(&mut predicted, &base, &de, dt);
        let step_de = lin[2].strain - lin[1].strain;
        let end_response = apply(lin[2].response.as_ref().unwrap(), &step_de);
        let expected: Vec<f64> = (0..4).map(|d| base[d] + 1.5 * (lin[2].u[d] - lin[1].u[d] - end_response[d])).collect();
        let size = expected.iter().map(|v| v.abs()).fold(0.0, f64::max);
        let first_norm = expected.iter().zip(&base).map(|(e, b)| (e - b).powi(2)).sum::<f64>().sqrt();
        let full_norm = field.u(&(rate * 3.5), 3.5).iter().zip(&expected).map(|(x, e)| (x - e).powi(2)).sum::<f64>().sqrt();
        assert!(full_norm > SECOND_ORDER_TRUST * first_norm, "the setup must exceed the trust bound: {full_norm} vs {first_norm}");
        for (p, x) in predicted.iter().zip(&expected) {
            assert!((p - x).abs() <= 1e-12 * size, "predicted {p} vs first order {x}");
        }
    }
}
