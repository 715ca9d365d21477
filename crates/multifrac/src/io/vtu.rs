//! VTK XML unstructured grids (`.vtu`, ASCII) and `.pvd` time-series collections.
//!
//! A `.vtu` holds all mesh nodes and the chosen cells (triangles VTK type 5, cohesive elements
//! VTK_QUAD 9 with the COH2D4 node order, which is counter-clockwise). Besides the caller's
//! fields it always holds point and cell data `label` (input labels), `nset:NAME` (point data,
//! 1 = in node set) and `set:NAME` (cell data, 1 = in element set; sets with no written cell are
//! left out). [`read_vtu`] reads exactly those back.
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::io::Write;
use std::path::{Path, PathBuf};

use super::xml::{self, escape, Element};
use super::{check_for_writing, read_text, write_file, MeshFile, SourceMap};
use crate::mesh::{Cell, Location, Mesh, MeshError};

/// A named field of f64 values, `components` per point or per written cell, stored
/// item-major. Two-component fields are padded to 3 so VTK treats them as vectors.
#[derive(Debug, Clone, Copy)]
pub struct Field<'a> {
    pub name: &'a str,
    pub components: usize,
    pub values: &'a [f64],
}

const VTK_TRIANGLE: u8 = 5;
const VTK_QUAD: u8 = 9;

/// Writes the nodes of `mesh` and its cells `cells` (indices, in that order) with
/// `point_data` (one tuple per mesh node) and `cell_data` (one tuple per entry of `cells`).
pub fn write_vtu(path: &Path, mesh: &Mesh, cells: &[usize], point_data: &[Field], cell_data: &[Field]) -> Result<(), MeshError> {
    check_for_writing(mesh)?;
    let at = || Location::whole(&path.display().to_string());
    if let Some(&bad) = cells.iter().find(|&&c| c >= mesh.num_cells()) {
        return Err(MeshError::Invalid { at: at(), found: format!("cell index {bad}"), expected: format!("indices below {}", mesh.num_cells()) });
    }
    for (fields, count, what) in [(point_data, mesh.num_nodes(), "points"), (cell_data, cells.len(), "cells")] {
        for f in fields {
            if f.name == "label" || f.name.starts_with("set:") || f.name.starts_with("nset:") {
                return Err(MeshError::Invalid {
                    at: at(),
                    found: format!("field name '{}'", f.name),
                    expected: "a name other than 'label', 'set:…' and 'nset:…' (written by multifrac)".into(),
                });
            }
            if f.components == 0 || f.values.len() != count * f.components {
                return Err(MeshError::Invalid {
                    at: at(),
                    found: format!("field '{}' with {} values and {} components", f.name, f.values.len(), f.components),
                    expected: format!("{count} {what} × components (≥ 1) values"),
                });
            }
        }
    }
    write_file(path, |w| write_body(w, mesh, cells, point_data, cell_data))
}

fn write_body(w: &mut impl Write, mesh: &Mesh, cells: &[usize], point_data: &[Field], cell_data: &[Field]) -> std::io::Result<()> {
    writeln!(w, "<?xml version=\"1.0\"?>")?;
    writeln!(w, "<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">")?;
    writeln!(w, "<UnstructuredGrid>\n<Piece NumberOfPoints=\"{}\" NumberOfCells=\"{}\">", mesh.num_nodes(), cells.len())?;
    writeln!(w, "<PointData>")?;
    ints(w, "label", "Int64", mesh.node_labels.iter().copied())?;
    for (name, members) in &mesh.node_sets {
        let mut flags = vec![0u64; mesh.num_nodes()];
        members.iter().for_each(|&i| flags[i] = 1);
        ints(w, &format!("nset:{name}"), "UInt8", flags.into_iter())?;
    }
    point_data.iter().try_for_each(|f| floats(w, f))?;
    writeln!(w, "</PointData>\n<CellData>")?;
    ints(w, "label", "Int64", cells.iter().map(|&c| mesh.cell_labels[c]))?;
    let mut position = vec![usize::MAX; mesh.num_cells()];
    cells.iter().enumerate().for_each(|(k, &c)| position[c] = k);
    for (name, members) in &mesh.element_sets {
        let mut flags = vec![0u64; cells.len()];
        let mut any = false;
        for &c in members.iter().filter(|&&c| position[c] != usize::MAX) {
            flags[position[c]] = 1;
            any = true;
        }
        if any {
            ints(w, &format!("set:{name}"), "UInt8", flags.into_iter())?;
        }
    }
    cell_data.iter().try_for_each(|f| floats(w, f))?;
    writeln!(w, "</CellData>\n<Points>")?;
    let coords: Vec<f64> = mesh.nodes.iter().flat_map(|p| [p[0], p[1], 0.0]).collect();
    floats(w, &Field { name: "", components: 3, values: &coords })?;
    writeln!(w, "</Points>\n<Cells>")?;
    let connectivity = cells.iter().flat_map(|&c| mesh.cells[c].nodes().iter().map(|&n| n as u64));
    ints(w, "connectivity", "Int64", connectivity)?;
    let offsets = cells.iter().scan(0u64, |end, &c| {
        *end += mesh.cells[c].nodes().len() as u64;
        Some(*end)
    });
    ints(w, "offsets", "Int64", offsets)?;
    let types = cells.iter().map(|&c| match mesh.cells[c] {
        Cell::Tri3(_) => u64::from(VTK_TRIANGLE),
        Cell::Cohesive4(_) => u64::from(VTK_QUAD),
    });
    ints(w, "types", "UInt8", types)?;
    writeln!(w, "</Cells>\n</Piece>\n</UnstructuredGrid>\n</VTKFile>")
}

fn ints(w: &mut impl Write, name: &str, ty: &str, values: impl Iterator<Item = u64>) -> std::io::Result<()> {
    writeln!(w, "<DataArray type=\"{ty}\" Name=\"{}\" format=\"ascii\">", escape(name))?;
    let mut line = String::new();
    for (k, v) in values.enumerate() {
        write!(line, "{v}{}", if k % 16 == 15 { '\n' } else { ' ' }).ok();
        if line.len() > 4096 {
            w.write_all(line.as_bytes())?;
            line.clear();
        }
    }
    w.write_all(line.as_bytes())?;
    writeln!(w, "\n</DataArray>")
}

fn floats(w: &mut impl Write, f: &Field) -> std::io::Result<()> {
    let out_components = if f.components == 2 { 3 } else { f.components };
    let name = if f.name.is_empty() { String::new() } else { format!(" Name=\"{}\"", escape(f.name)) };
    writeln!(w, "<DataArray type=\"Float64\"{name} NumberOfComponents=\"{out_components}\" format=\"ascii\">")?;
    let mut line = String::new();
    for tuple in f.values.chunks(f.components) {
        for v in tuple {
            write!(line, "{v:?} ").ok();
        }
        if f.components == 2 {
            line.push_str("0 ");
        }
        line.push('\n');
        if line.len() > 4096 {
            w.write_all(line.as_bytes())?;
            line.clear();
        }
    }
    w.write_all(line.as_bytes())?;
    writeln!(w, "</DataArray>")
}

/// Reads a `.vtu` as written by [`write_vtu`] (ASCII data arrays).
pub fn read_vtu(path: &Path) -> Result<MeshFile, MeshError> {
    parse_vtu(&read_text(path)?, &path.display().to_string())
}

/// A named data array of a `.vtu`: `components` values per point or per cell.
#[derive(Debug, Clone, PartialEq)]
pub struct DataArray {
    pub name: String,
    pub components: usize,
    pub values: Vec<f64>,
}

/// A `.vtu` with its point and cell data (what the figures of a results directory read), in
/// the order of the mesh's nodes and cells.
#[derive(Debug, Clone)]
pub struct VtuFile {
    pub mesh: MeshFile,
    pub point_data: Vec<DataArray>,
    pub cell_data: Vec<DataArray>,
}

/// Reads a `.vtu` with its data arrays. The mesh's nodes and cells keep the file's order
/// except that nodes used by no cell are dropped (see [`MeshFile`]); point data follow.
pub fn read_vtu_with_data(path: &Path) -> Result<VtuFile, MeshError> {
    let text = read_text(path)?;
    let name = path.display().to_string();
    let (mesh, file_labels, point_data, cell_data) = parse_vtu_parts(&text, &name)?;
    // Point data in the order of the kept nodes: labels are unique, so a node's label finds
    // its row in the file.
    let row: BTreeMap<u64, usize> = file_labels.iter().enumerate().map(|(i, &l)| (l, i)).collect();
    let rows: Vec<usize> = mesh.mesh.node_labels.iter().map(|l| row[l]).collect();
    let point_data = point_data
        .into_iter()
        .map(|a| {
            let nc = a.components;
            let values = rows.iter().flat_map(|&r| a.values[r * nc..(r + 1) * nc].iter().copied()).collect();
            DataArray { values, ..a }
        })
        .collect();
    Ok(VtuFile { mesh, point_data, cell_data })
}

/// Parses `.vtu` text; `source_name` is used in messages.
pub fn parse_vtu(text: &str, source_name: &str) -> Result<MeshFile, MeshError> {
    parse_vtu_parts(text, source_name).map(|parts| parts.0)
}

/// What [`parse_vtu_parts`] returns: the mesh, the file's node labels (before unused nodes are
/// dropped), and the point and cell data arrays other than labels and sets.
type VtuParts = (MeshFile, Vec<u64>, Vec<DataArray>, Vec<DataArray>);

/// Parses `.vtu` text into its [`VtuParts`].
fn parse_vtu_parts(text: &str, source_name: &str) -> Result<VtuParts, MeshError> {
    let mut map = SourceMap::new(source_name);
    let root = xml::parse(text, &map)?;
    if root.name != "VTKFile" || root.attr("type") != Some("UnstructuredGrid") {
        return Err(err(&map, &root, format!("root <{}> of type {:?}", root.name, root.attr("type")), "<VTKFile type=\"UnstructuredGrid\">"));
    }
    if root.attr("compressor").is_some() {
        return Err(err(&map, &root, "a compressed file".into(), "uncompressed ASCII data"));
    }
    let grid = child(&map, &root, "UnstructuredGrid")?;
    let pieces: Vec<&Element> = grid.children_named("Piece").collect();
    let [piece] = pieces[..] else {
        return Err(err(&map, grid, format!("{} <Piece> elements", pieces.len()), "exactly one <Piece>"));
    };
    let count = |key: &str| -> Result<usize, MeshError> {
        piece.attr(key).and_then(|v| v.trim().parse().ok()).ok_or_else(|| err(&map, piece, format!("{key}={:?}", piece.attr(key)), &format!("a non-negative integer {key}")))
    };
    let (n_points, n_cells) = (count("NumberOfPoints")?, count("NumberOfCells")?);

    let points = child(&map, piece, "Points")?;
    let point_array = child(&map, points, "DataArray")?;
    // `checked_mul`: a huge NumberOfPoints would overflow (and, unchecked, wrap to a small count).
    let n_coords = n_points.checked_mul(3).ok_or_else(|| err(&map, piece, format!("NumberOfPoints={n_points}"), "a point count matching the Points array"))?;
    let coords = values(point_array, n_coords, &map)?;
    let mut mesh = Mesh::default();
    for (i, p) in coords.chunks(3).enumerate() {
        if p[2] != 0.0 {
            return Err(err(&map, point_array, format!("point {i} has z = {}", p[2]), "a 2D mesh (z = 0)"));
        }
        mesh.nodes.push([p[0], p[1]]);
    }

    let cells = child(&map, piece, "Cells")?;
    let cell_arrays = data_arrays(cells);
    let types = named(&map, &cell_arrays, "types", cells)?;
    let type_values = indices(types, Some(n_cells), &map)?;
    let offsets = named(&map, &cell_arrays, "offsets", cells)?;
    let offset_values = indices(offsets, Some(n_cells), &map)?;
    let conn = named(&map, &cell_arrays, "connectivity", cells)?;
    let conn_values = indices(conn, None, &map)?;
    let mut start = 0usize;
    for (k, (&ty, &end)) in type_values.iter().zip(&offset_values).enumerate() {
        let need = match ty {
            5 => 3,
            9 => 4,
            _ => return Err(err(&map, types, format!("VTK cell type {ty} (cell {k})"), "5 (triangle) or 9 (quad = COH2D4)")),
        };
        if end != (start + need) as u64 || start + need > conn_values.len() {
            let expected = format!("{} ({need} nodes after {start}, within {} connectivity entries)", start + need, conn_values.len());
            return Err(err(&map, offsets, format!("offset {end} of cell {k}"), &expected));
        }
        let mut idx = [0usize; 4];
        for (slot, &n) in idx.iter_mut().zip(&conn_values[start..start + need]) {
            if n >= n_points as u64 {
                return Err(err(&map, conn, format!("point index {n} in cell {k}"), &format!("indices below {n_points}")));
            }
            *slot = n as usize;
        }
        mesh.cells.push(if need == 3 { Cell::Tri3([idx[0], idx[1], idx[2]]) } else { Cell::Cohesive4(idx) });
        start += need;
    }

    let empty = Element::default();
    let point_arrays = data_arrays(piece.child("PointData").unwrap_or(&empty));
    let cell_data_arrays = data_arrays(piece.child("CellData").unwrap_or(&empty));
    mesh.node_labels = labels(&point_arrays, n_points, &map)?;
    mesh.cell_labels = labels(&cell_data_arrays, n_cells, &map)?;
    let file_labels = mesh.node_labels.clone();
    let fields = |list: &[(&str, &Element)], n: usize| -> Result<Vec<DataArray>, MeshError> {
        list.iter()
            .filter(|(name, _)| *name != "label" && !name.starts_with("set:") && !name.starts_with("nset:"))
            .map(|(name, a)| {
                let components: usize = a
                    .attr("NumberOfComponents")
                    .map_or(Some(1), |v| v.trim().parse().ok())
                    .filter(|&c| c > 0)
                    .ok_or_else(|| err(&map, a, format!("NumberOfComponents={:?} of DataArray '{name}'", a.attr("NumberOfComponents")), "a positive integer"))?;
                let count = n.checked_mul(components).ok_or_else(|| err(&map, a, format!("{components} components"), "a size that fits"))?;
                Ok(DataArray { name: name.to_string(), components, values: values(a, count, &map)? })
            })
            .collect()
    };
    let point_data = fields(&point_arrays, n_points)?;
    let cell_data = fields(&cell_data_arrays, n_cells)?;
    mesh.node_sets = sets(&point_arrays, "nset:", n_points, &map)?;
    mesh.element_sets = sets(&cell_data_arrays, "set:", n_cells, &map)?;
    map.nodes = vec![point_array.line; n_points];
    map.cells = vec![conn.line; n_cells];
    map.node_sets = mesh.node_sets.keys().map(|k| (k.clone(), line_of(&point_arrays, "nset:", k))).collect();
    map.element_sets = mesh.element_sets.keys().map(|k| (k.clone(), line_of(&cell_data_arrays, "set:", k))).collect();
    map.whole = piece.line;
    Ok((map.finish(mesh, Vec::new(), None)?, file_labels, point_data, cell_data))
}

fn err(map: &SourceMap, e: &Element, found: String, expected: &str) -> MeshError {
    MeshError::Invalid { at: map.at(e.line), found, expected: expected.to_string() }
}

fn child<'e>(map: &SourceMap, parent: &'e Element, name: &str) -> Result<&'e Element, MeshError> {
    parent.child(name).ok_or_else(|| err(map, parent, format!("no <{name}> in <{}>", parent.name), &format!("<{name}>")))
}

fn data_arrays(parent: &Element) -> Vec<(&str, &Element)> {
    parent.children_named("DataArray").map(|a| (a.attr("Name").unwrap_or(""), a)).collect()
}

fn named<'e>(map: &SourceMap, list: &[(&str, &'e Element)], name: &str, parent: &Element) -> Result<&'e Element, MeshError> {
    list.iter().find(|(n, _)| *n == name).map(|(_, a)| *a).ok_or_else(|| err(map, parent, format!("no DataArray '{name}'"), &format!("a DataArray named '{name}'")))
}

/// The `label` array, or 1..=n when there is none (files from other tools).
fn labels(list: &[(&str, &Element)], n: usize, map: &SourceMap) -> Result<Vec<u64>, MeshError> {
    match list.iter().find(|(name, _)| *name == "label") {
        Some((_, a)) => indices(a, Some(n), map),
        None => Ok((1..=n as u64).collect()),
    }
}

fn line_of(list: &[(&str, &Element)], prefix: &str, name: &str) -> usize {
    list.iter().find(|(n, _)| n.strip_prefix(prefix) == Some(name)).map_or(1, |(_, a)| a.line)
}

/// Sets from 0/1 arrays named `prefix` + set name.
fn sets(list: &[(&str, &Element)], prefix: &str, n: usize, map: &SourceMap) -> Result<BTreeMap<String, Vec<usize>>, MeshError> {
    let mut out = BTreeMap::new();
    for (name, array) in list {
        if let Some(set) = name.strip_prefix(prefix) {
            let flags = indices(array, Some(n), map)?;
            out.insert(set.to_string(), flags.iter().enumerate().filter(|(_, &f)| f != 0).map(|(i, _)| i).collect());
        }
    }
    Ok(out)
}

fn check_ascii(array: &Element, map: &SourceMap) -> Result<(), MeshError> {
    match array.attr("format") {
        Some("ascii") => Ok(()),
        other => Err(MeshError::Invalid {
            at: map.at(array.line),
            found: format!("DataArray '{}' with format {other:?}", array.attr("Name").unwrap_or("")),
            expected: "format=\"ascii\" (binary and appended data are not read)".into(),
        }),
    }
}

/// Exactly `n` finite numbers from an ASCII data array.
fn values(array: &Element, n: usize, map: &SourceMap) -> Result<Vec<f64>, MeshError> {
    check_ascii(array, map)?;
    let name = array.attr("Name").unwrap_or("");
    let mut out = Vec::with_capacity(n.min(array.text.len()));
    for tok in array.text.split_whitespace() {
        match tok.parse::<f64>() {
            Ok(v) if v.is_finite() => out.push(v),
            _ => {
                return Err(MeshError::Invalid {
                    at: map.at(array.line),
                    found: format!("'{}' in DataArray '{name}'", tok.chars().take(40).collect::<String>()),
                    expected: "finite numbers".into(),
                })
            }
        }
    }
    if out.len() != n {
        return Err(MeshError::Invalid { at: map.at(array.line), found: format!("{} values in DataArray '{name}'", out.len()), expected: format!("{n} values") });
    }
    Ok(out)
}

/// Non-negative integers from an ASCII data array (exactly `n` if given).
fn indices(array: &Element, n: Option<usize>, map: &SourceMap) -> Result<Vec<u64>, MeshError> {
    check_ascii(array, map)?;
    let name = array.attr("Name").unwrap_or("");
    let mut out = Vec::new();
    for tok in array.text.split_whitespace() {
        match tok.parse::<u64>() {
            Ok(v) => out.push(v),
            _ => {
                return Err(MeshError::Invalid {
                    at: map.at(array.line),
                    found: format!("'{}' in DataArray '{name}'", tok.chars().take(40).collect::<String>()),
                    expected: "non-negative integers".into(),
                })
            }
        }
    }
    if let Some(n) = n.filter(|&n| n != out.len()) {
        return Err(MeshError::Invalid { at: map.at(array.line), found: format!("{} values in DataArray '{name}'", out.len()), expected: format!("{n} values") });
    }
    Ok(out)
}

/// Writes a `.pvd` collection of `(time, file)` steps, replacing `path` atomically (temporary
/// file + rename) so a run killed mid-write leaves the previous collection intact. `file` is
/// written as given (relative to the `.pvd` for ParaView).
pub fn write_pvd(path: &Path, steps: &[(f64, String)]) -> Result<(), MeshError> {
    // write_file replaces the file atomically (temporary file + rename).
    write_file(path, |w| {
        writeln!(w, "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n<Collection>")?;
        for (time, file) in steps {
            writeln!(w, "<DataSet timestep=\"{time:?}\" group=\"\" part=\"0\" file=\"{}\"/>", escape(file))?;
        }
        writeln!(w, "</Collection>\n</VTKFile>")
    })
}

/// Reads the `(time, file)` steps of a `.pvd` collection.
pub fn read_pvd(path: &Path) -> Result<Vec<(f64, String)>, MeshError> {
    let map = SourceMap::new(&path.display().to_string());
    let root = xml::parse(&read_text(path)?, &map)?;
    let invalid = |e: &Element, found: String, expected: &str| MeshError::Invalid { at: map.at(e.line), found, expected: expected.to_string() };
    if root.name != "VTKFile" || root.attr("type") != Some("Collection") {
        return Err(invalid(&root, format!("root <{}>", root.name), "<VTKFile type=\"Collection\">"));
    }
    let collection = root.child("Collection").ok_or_else(|| invalid(&root, "no <Collection>".into(), "<Collection>"))?;
    collection
        .children_named("DataSet")
        .map(|d| {
            let time = d.attr("timestep").and_then(|t| t.parse::<f64>().ok());
            match (time, d.attr("file")) {
                (Some(t), Some(f)) => Ok((t, f.to_string())),
                _ => Err(invalid(d, "DataSet without a numeric timestep or a file".into(), "timestep=\"T\" file=\"F\"")),
            }
        })
        .collect()
}

/// A growing `.pvd` time series: [`PvdSeries::push`] after every written step rewrites the
/// collection, so it is complete whenever the run stops.
#[derive(Debug, Clone)]
pub struct PvdSeries {
    path: PathBuf,
    steps: Vec<(f64, String)>,
}

impl PvdSeries {
    /// An empty series written to `path` on the first push.
    pub fn new(path: &Path) -> PvdSeries {
        PvdSeries { path: path.to_path_buf(), steps: Vec::new() }
    }

    /// Continues an existing collection (for a resumed run), keeping the steps up to and
    /// including time `until` and dropping later ones.
    pub fn resume(path: &Path, until: f64) -> Result<PvdSeries, MeshError> {
        let mut steps = read_pvd(path)?;
        steps.retain(|(t, _)| *t <= until);
        Ok(PvdSeries { path: path.to_path_buf(), steps })
    }

    /// Adds a step and rewrites the collection.
    pub fn push(&mut self, time: f64, file: &str) -> Result<(), MeshError> {
        self.steps.push((time, file.to_string()));
        write_pvd(&self.path, &self.steps)
    }

    /// The steps written so far.
    pub fn steps(&self) -> &[(f64, String)] {
        &self.steps
    }
}
