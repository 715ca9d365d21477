//! Mesh data: nodes, cells and named sets. Pure data, 0-based indices; the input labels are
//! kept alongside so every user-facing output can name nodes and elements as the user did.
use std::collections::BTreeMap;

/// A cell of the mesh, with 0-based node indices.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Cell {
    /// Linear triangle (Abaqus CPE3/CPS3), counter-clockwise.
    Tri3([usize; 3]),
    /// Zero-thickness 4-node interface (Abaqus COH2D4): nodes 0–1 bottom face, 2–3 top face,
    /// counter-clockwise, node 3 facing node 0 and node 2 facing node 1.
    Cohesive4([usize; 4]),
}

impl Cell {
    /// Node indices of the cell.
    pub fn nodes(&self) -> &[usize] {
        match self {
            Cell::Tri3(n) => n,
            Cell::Cohesive4(n) => n,
        }
    }
}

/// A 2D mesh with labels and sets.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Mesh {
    /// Node coordinates `[x, y]`.
    pub nodes: Vec<[f64; 2]>,
    /// Input label of each node (1-based Abaqus numbers, kept verbatim).
    pub node_labels: Vec<u64>,
    /// Cells.
    pub cells: Vec<Cell>,
    /// Input label of each cell.
    pub cell_labels: Vec<u64>,
    /// Named node sets (0-based node indices, sorted, unique).
    pub node_sets: BTreeMap<String, Vec<usize>>,
    /// Named element sets (0-based cell indices, sorted, unique).
    pub element_sets: BTreeMap<String, Vec<usize>>,
}

impl Mesh {
    /// Number of nodes.
    pub fn num_nodes(&self) -> usize {
        self.nodes.len()
    }

    /// Number of cells.
    pub fn num_cells(&self) -> usize {
        self.cells.len()
    }

    /// Signed area of triangle `tri` (positive when counter-clockwise).
    pub fn signed_area(&self, tri: [usize; 3]) -> f64 {
        let [a, b, c] = tri.map(|i| self.nodes[i]);
        0.5 * ((b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1]))
    }

    /// Looks a node set up by name, case-insensitively (Abaqus names are case-insensitive).
    pub fn node_set(&self, name: &str) -> Option<&[usize]> {
        lookup(&self.node_sets, name)
    }

    /// Looks an element set up by name, case-insensitively.
    pub fn element_set(&self, name: &str) -> Option<&[usize]> {
        lookup(&self.element_sets, name)
    }
}

fn lookup<'a>(sets: &'a BTreeMap<String, Vec<usize>>, name: &str) -> Option<&'a [usize]> {
    sets.get(name).or_else(|| sets.iter().find(|(k, _)| k.eq_ignore_ascii_case(name)).map(|(_, v)| v)).map(|v| v.as_slice())
}

/// Where a mesh item came from: a file and line, or an in-memory mesh (no line).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Location {
    /// File name as given by the caller, or `"mesh"` for an in-memory mesh.
    pub file: String,
    /// 1-based line number, when known.
    pub line: Option<usize>,
}

impl Location {
    /// A location in a file.
    pub fn at(file: &str, line: usize) -> Location {
        Location { file: file.to_string(), line: Some(line) }
    }

    /// A location without a line (in-memory meshes, whole files).
    pub fn whole(file: &str) -> Location {
        Location { file: file.to_string(), line: None }
    }
}

impl std::fmt::Display for Location {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.line {
            Some(line) => write!(f, "{}:{}", self.file, line),
            None => write!(f, "{}", self.file),
        }
    }
}

/// Errors of mesh reading, writing and validation. Every message names where (file:line), the
/// label involved and what was expected.
#[derive(Debug, thiserror::Error)]
pub enum MeshError {
    /// The file could not be opened, read or written.
    #[error("{path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    /// Malformed input or an inconsistent in-memory mesh.
    #[error("{at}: {found}; expected {expected}")]
    Invalid { at: Location, found: String, expected: String },
    /// The same node or element label appears twice.
    #[error("{at}: {kind} label {label} is defined twice (first at {first}); expected unique {kind} labels")]
    DuplicateLabel { at: Location, kind: &'static str, label: u64, first: Location },
    /// An element names a node that is not defined.
    #[error("{at}: element {element} references undefined node {node}; expected a node defined in the mesh")]
    UndefinedNode { at: Location, element: u64, node: u64 },
    /// A triangle whose nodes are (nearly) collinear.
    #[error("{at}: triangle {label} has zero area (2·area = {twice_area:e}, collinear nodes); expected |2·area| > {tol:e}·(longest edge)²")]
    DegenerateTriangle { at: Location, label: u64, twice_area: f64, tol: f64 },
    /// A cohesive element whose facing nodes are apart.
    #[error("{at}: cohesive element {label}: facing nodes {a} and {b} are {distance:e} apart; expected coincident pairs (nodes 1↔4 and 2↔3) within {tol:e}·face length")]
    CohesivePairMismatch { at: Location, label: u64, a: u64, b: u64, distance: f64, tol: f64 },
    /// A cohesive element whose bottom face has no length.
    #[error("{at}: cohesive element {label} has zero length (nodes {a} and {b} coincide); expected a face of positive length")]
    ZeroLengthCohesive { at: Location, label: u64, a: u64, b: u64 },
    /// A set without members.
    #[error("{at}: {kind} set '{name}' is empty; expected at least one member")]
    EmptySet { at: Location, kind: &'static str, name: String },
    /// A set that names a label (or set) that does not exist.
    #[error("{at}: {kind} set '{name}' references {member}, which is not defined; expected defined {kind}s")]
    UnknownSetMember { at: Location, kind: &'static str, name: String, member: String },
    /// The file extension names no supported format.
    #[error("{path}: unsupported mesh format; expected extension .inp, .msh or .vtu")]
    UnsupportedFormat { path: String },
}

impl MeshError {
    /// The file (and line) the error is about: every message starts with it.
    pub fn location(&self) -> Location {
        match self {
            MeshError::Io { path, .. } | MeshError::UnsupportedFormat { path } => Location::whole(path),
            MeshError::Invalid { at, .. }
            | MeshError::DuplicateLabel { at, .. }
            | MeshError::UndefinedNode { at, .. }
            | MeshError::DegenerateTriangle { at, .. }
            | MeshError::CohesivePairMismatch { at, .. }
            | MeshError::ZeroLengthCohesive { at, .. }
            | MeshError::EmptySet { at, .. }
            | MeshError::UnknownSetMember { at, .. } => at.clone(),
        }
    }
}

/// Something in a mesh that is accepted but worth telling the user.
#[derive(Debug, Clone, PartialEq)]
pub enum Warning {
    /// A clockwise triangle; readers reorient it (`reoriented = true`), `validate` only reports.
    Clockwise { at: Location, label: u64, reoriented: bool },
    /// Input the reader does not use (e.g. an Abaqus `*Material` block), skipped.
    Skipped { at: Location, what: String },
    /// Nodes no element uses (a Gmsh export's geometry points, originals left by a node
    /// duplication), removed as Abaqus ignores them: they would carry DOFs without stiffness.
    UnusedNodes { at: Location, labels: Vec<u64>, emptied_sets: Vec<String> },
}

impl std::fmt::Display for Warning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Warning::Clockwise { at, label, reoriented: true } => {
                write!(f, "{at}: triangle {label} is clockwise; reoriented to counter-clockwise")
            }
            Warning::Clockwise { at, label, reoriented: false } => {
                write!(f, "{at}: triangle {label} is clockwise; expected counter-clockwise")
            }
            Warning::Skipped { at, what } => write!(f, "{at}: skipped {what}"),
            Warning::UnusedNodes { at, labels, emptied_sets } => {
                let shown: Vec<String> = labels.iter().take(8).map(|l| l.to_string()).collect();
                let more = if labels.len() > 8 { ", …" } else { "" };
                write!(f, "{at}: {} node(s) used by no element ignored (labels {}{more})", labels.len(), shown.join(", "))?;
                if !emptied_sets.is_empty() {
                    write!(f, "; node set(s) {} held only such nodes and were dropped", emptied_sets.join(", "))?;
                }
                Ok(())
            }
        }
    }
}

/// Keeps the entries of `v` whose flag in `used` is set.
fn retain_used<T>(v: &mut Vec<T>, used: &[bool]) {
    let mut flags = used.iter();
    v.retain(|_| flags.next().copied().unwrap_or(false));
}

/// What a validation message is about, so a reader can map it to its file line.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Item<'a> {
    Mesh,
    Node(usize),
    Cell(usize),
    NodeSet(&'a str),
    ElementSet(&'a str),
}

/// Relative tolerance below which a triangle counts as collinear: |2·area| ≤ tol·(longest edge)².
/// A sliver with aspect ratio 10⁹ still passes; exactly collinear input (rounding 1e-16) fails.
pub const TRIANGLE_AREA_TOL: f64 = 1e-10;
/// Relative tolerance on the distance of facing cohesive nodes (times the face length). Loose
/// enough for coordinates printed with ~7 significant digits by other tools.
pub const COHESIVE_PAIR_TOL: f64 = 1e-6;
/// A cohesive face shorter than this times the mesh bounding-box diagonal has zero length.
pub const ZERO_LENGTH_TOL: f64 = 1e-10;

impl Mesh {
    /// Checks an in-memory mesh (e.g. from the preprocessor): consistent lengths, indices in
    /// range, unique non-zero labels, non-empty sorted sets, finite coordinates, no collinear
    /// triangles, coincident cohesive node pairs. Clockwise triangles are warnings (not fixed;
    /// see [`Mesh::orient_triangles`]). Errors name the labels involved.
    pub fn validate(&self) -> Result<Vec<Warning>, MeshError> {
        self.validate_at(&|_| Location::whole("mesh"))
    }

    /// Removes the nodes no cell uses, renumbering the others in order (labels kept) and
    /// dropping them from the node sets; a set left empty is dropped. Returns the removed
    /// nodes' original indices and the dropped sets' names.
    pub fn remove_unused_nodes(&mut self) -> (Vec<usize>, Vec<String>) {
        let mut used = vec![false; self.nodes.len()];
        for cell in &self.cells {
            cell.nodes().iter().for_each(|&n| used[n] = true);
        }
        let removed: Vec<usize> = (0..self.nodes.len()).filter(|&n| !used[n]).collect();
        if removed.is_empty() {
            return (removed, Vec::new());
        }
        let mut new_index = vec![usize::MAX; self.nodes.len()];
        let mut next = 0;
        for (n, &u) in used.iter().enumerate() {
            if u {
                new_index[n] = next;
                next += 1;
            }
        }
        retain_used(&mut self.nodes, &used);
        retain_used(&mut self.node_labels, &used);
        for cell in &mut self.cells {
            match cell {
                Cell::Tri3(t) => t.iter_mut().for_each(|n| *n = new_index[*n]),
                Cell::Cohesive4(q) => q.iter_mut().for_each(|n| *n = new_index[*n]),
            }
        }
        let mut emptied = Vec::new();
        for (name, set) in &mut self.node_sets {
            *set = set.iter().filter(|&&n| used[n]).map(|&n| new_index[n]).collect();
            if set.is_empty() {
                emptied.push(name.clone());
            }
        }
        self.node_sets.retain(|_, s| !s.is_empty());
        (removed, emptied)
    }

    /// Flips every clockwise triangle to counter-clockwise (swaps its last two nodes) and
    /// returns the indices of the flipped cells. Cells with out-of-range nodes are left alone.
    pub fn orient_triangles(&mut self) -> Vec<usize> {
        let mut flipped = Vec::new();
        for i in 0..self.cells.len() {
            if let Cell::Tri3([a, b, c]) = self.cells[i] {
                let n = self.nodes.len();
                if a < n && b < n && c < n && self.signed_area([a, b, c]) < 0.0 {
                    self.cells[i] = Cell::Tri3([a, c, b]);
                    flipped.push(i);
                }
            }
        }
        flipped
    }

    /// [`Mesh::validate`] with a caller-supplied location for each item (readers give lines).
    pub(crate) fn validate_at(&self, at: &dyn Fn(Item) -> Location) -> Result<Vec<Warning>, MeshError> {
        self.check_structure(at)?;
        self.check_geometry(at)
    }

    /// Lengths, index ranges, labels and sets: what a writer needs to not fail half-way.
    pub(crate) fn check_structure(&self, at: &dyn Fn(Item) -> Location) -> Result<(), MeshError> {
        let whole = || at(Item::Mesh);
        if self.node_labels.len() != self.nodes.len() {
            return Err(MeshError::Invalid {
                at: whole(),
                found: format!("{} node labels for {} nodes", self.node_labels.len(), self.nodes.len()),
                expected: "one label per node".into(),
            });
        }
        if self.cell_labels.len() != self.cells.len() {
            return Err(MeshError::Invalid {
                at: whole(),
                found: format!("{} cell labels for {} cells", self.cell_labels.len(), self.cells.len()),
                expected: "one label per cell".into(),
            });
        }
        check_labels(&self.node_labels, "node", &|i| at(Item::Node(i)))?;
        check_labels(&self.cell_labels, "element", &|i| at(Item::Cell(i)))?;
        for (i, cell) in self.cells.iter().enumerate() {
            if let Some(&bad) = cell.nodes().iter().find(|&&n| n >= self.nodes.len()) {
                return Err(MeshError::Invalid {
                    at: at(Item::Cell(i)),
                    found: format!("element {} references node index {bad}", self.cell_labels[i]),
                    expected: format!("node indices below {}", self.nodes.len()),
                });
            }
        }
        check_sets(&self.node_sets, "node", self.nodes.len(), &|name| at(Item::NodeSet(name)))?;
        check_sets(&self.element_sets, "element", self.cells.len(), &|name| at(Item::ElementSet(name)))
    }

    fn check_geometry(&self, at: &dyn Fn(Item) -> Location) -> Result<Vec<Warning>, MeshError> {
        let mut lo = [f64::INFINITY; 2];
        let mut hi = [f64::NEG_INFINITY; 2];
        for (i, p) in self.nodes.iter().enumerate() {
            if !(p[0].is_finite() && p[1].is_finite()) {
                return Err(MeshError::Invalid {
                    at: at(Item::Node(i)),
                    found: format!("node {} has coordinates ({}, {})", self.node_labels[i], p[0], p[1]),
                    expected: "finite coordinates".into(),
                });
            }
            for k in 0..2 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        let diagonal = if self.nodes.is_empty() { 0.0 } else { dist(lo, hi) };
        let mut warnings = Vec::new();
        for (i, cell) in self.cells.iter().enumerate() {
            let label = self.cell_labels[i];
            match *cell {
                Cell::Tri3(tri) => {
                    let [a, b, c] = tri.map(|n| self.nodes[n]);
                    let longest = dist(a, b).max(dist(b, c)).max(dist(c, a));
                    let twice_area = 2.0 * self.signed_area(tri);
                    // Finite coordinates can still overflow here (|x| ≳ 1e154); a NaN area
                    // would pass every comparison below.
                    if !(twice_area.is_finite() && (longest * longest).is_finite()) {
                        return Err(MeshError::Invalid {
                            at: at(Item::Cell(i)),
                            found: format!("triangle {label}: 2·area = {twice_area}, longest edge {longest:e} (floating-point overflow)"),
                            expected: "coordinates whose squared differences are finite (|x| below about 1e150)".into(),
                        });
                    }
                    if twice_area.abs() <= TRIANGLE_AREA_TOL * longest * longest {
                        return Err(MeshError::DegenerateTriangle { at: at(Item::Cell(i)), label, twice_area, tol: TRIANGLE_AREA_TOL });
                    }
                    if twice_area < 0.0 {
                        warnings.push(Warning::Clockwise { at: at(Item::Cell(i)), label, reoriented: false });
                    }
                }
                Cell::Cohesive4(q) => {
                    let x = q.map(|n| self.nodes[n]);
                    let length = dist(x[0], x[1]);
                    let node = |k: usize| self.node_labels[q[k]];
                    if length <= ZERO_LENGTH_TOL * diagonal {
                        return Err(MeshError::ZeroLengthCohesive { at: at(Item::Cell(i)), label, a: node(0), b: node(1) });
                    }
                    for (p, r) in [(0, 3), (1, 2)] {
                        let distance = dist(x[p], x[r]);
                        if distance > COHESIVE_PAIR_TOL * length {
                            return Err(MeshError::CohesivePairMismatch { at: at(Item::Cell(i)), label, a: node(p), b: node(r), distance, tol: COHESIVE_PAIR_TOL });
                        }
                    }
                }
            }
        }
        Ok(warnings)
    }
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

fn check_labels(labels: &[u64], kind: &'static str, at: &dyn Fn(usize) -> Location) -> Result<(), MeshError> {
    let mut first = std::collections::HashMap::with_capacity(labels.len());
    for (i, &label) in labels.iter().enumerate() {
        if label == 0 {
            return Err(MeshError::Invalid { at: at(i), found: format!("{kind} label 0"), expected: "positive labels".into() });
        }
        if let Some(&j) = first.get(&label) {
            return Err(MeshError::DuplicateLabel { at: at(i), kind, label, first: at(j) });
        }
        first.insert(label, i);
    }
    Ok(())
}

fn check_sets(sets: &BTreeMap<String, Vec<usize>>, kind: &'static str, len: usize, at: &dyn Fn(&str) -> Location) -> Result<(), MeshError> {
    for (name, members) in sets {
        // BTreeMap order puts "A" and "a" apart, so compare against every earlier name.
        if let Some(other) = sets.keys().take_while(|k| *k != name).find(|k| k.eq_ignore_ascii_case(name)) {
            return Err(MeshError::Invalid {
                at: at(name),
                found: format!("{kind} sets '{other}' and '{name}' differ only in case"),
                expected: "set names unique ignoring case (Abaqus names are case-insensitive)".into(),
            });
        }
        if name.is_empty() || name.contains([',', '"', '\n', '\r', '*']) {
            return Err(MeshError::Invalid {
                at: at(name),
                found: format!("{kind} set name {name:?}"),
                expected: "a non-empty name without commas, quotes, '*' or line breaks".into(),
            });
        }
        if members.is_empty() {
            return Err(MeshError::EmptySet { at: at(name), kind, name: name.clone() });
        }
        if let Some(&bad) = members.iter().find(|&&m| m >= len) {
            return Err(MeshError::Invalid { at: at(name), found: format!("{kind} set '{name}' contains index {bad}"), expected: format!("indices below {len}") });
        }
        if members.windows(2).any(|w| w[0] >= w[1]) {
            return Err(MeshError::Invalid { at: at(name), found: format!("{kind} set '{name}' is not sorted and unique"), expected: "sorted, unique indices".into() });
        }
    }
    Ok(())
}

/// The unit square split into n × n squares of two counter-clockwise triangles each (nodes row
/// by row, labels 1-based): the shared fixture of the periodic-border unit tests.
#[cfg(test)]
pub(crate) fn unit_square_grid(n: usize) -> Mesh {
    let mut m = Mesh::default();
    for j in 0..=n {
        for i in 0..=n {
            m.nodes.push([i as f64 / n as f64, j as f64 / n as f64]);
        }
    }
    m.node_labels = (1..=m.nodes.len() as u64).collect();
    let id = |i: usize, j: usize| j * (n + 1) + i;
    for j in 0..n {
        for i in 0..n {
            m.cells.push(Cell::Tri3([id(i, j), id(i + 1, j), id(i + 1, j + 1)]));
            m.cells.push(Cell::Tri3([id(i, j), id(i + 1, j + 1), id(i, j + 1)]));
        }
    }
    m.cell_labels = (1..=m.cells.len() as u64).collect();
    m
}
