//! File formats. The only place that converts 1-based labels to 0-based indices.
//!
//! Readers return a [`MeshFile`]: the mesh with every clockwise triangle reoriented, the
//! warnings, and the plane idealization named by the element types (Abaqus only). Readers
//! validate the mesh, so every error names the file, the line and the label.
//!
//! What round-trips where:
//! - `.inp` and `.msh`: nodes, cells (order included), labels, node and element sets.
//! - `.vtu`: nodes, written cells, labels (point/cell data `label`), element sets (cell data
//!   `set:NAME`, 1 = member) and node sets (point data `nset:NAME`); other data is output only.
//! - The plane idealization is stored only by `.inp` (CPE3 = strain, CPS3 = stress).
mod inp;
pub mod layout;
mod msh;
mod vtu;
mod xml;

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;

use crate::mesh::{Item, Mesh};
pub use crate::mesh::{Location, MeshError, Warning};
use crate::voigt::Plane;
mod results;
pub use inp::{parse_inp, read_inp, write_inp, write_inp_file};
pub use msh::{parse_msh, read_msh, write_msh, write_msh_file};
pub use results::write_model_vtu;
pub use vtu::{parse_vtu, read_pvd, read_vtu, read_vtu_with_data, write_pvd, write_vtu, DataArray, Field, PvdSeries, VtuFile};

/// A mesh read from a file.
#[derive(Debug, Clone, PartialEq)]
pub struct MeshFile {
    /// The validated mesh, triangles counter-clockwise.
    pub mesh: Mesh,
    /// Accepted oddities (reoriented triangles, skipped keywords), in file order.
    pub warnings: Vec<Warning>,
    /// Plane strain for CPE3-only meshes, plane stress for CPS3-only; `None` when mixed,
    /// when there are no triangles, or when the format does not say.
    pub plane: Option<Plane>,
}

/// The result of [`read_inp`] (same shape for every format).
pub type InpMesh = MeshFile;

/// Reads `.inp`, `.msh` or `.vtu`, chosen by the extension (case-insensitive).
pub fn read_mesh(path: &Path) -> Result<MeshFile, MeshError> {
    match Format::of(path)? {
        Format::Inp => read_inp(path),
        Format::Msh => read_msh(path),
        Format::Vtu => read_vtu(path),
    }
}

/// Writes `.inp` (triangles as CPE3 or CPS3 after `plane`), `.msh` or `.vtu` (all cells, labels
/// and sets, no fields), chosen by the extension.
pub fn write_mesh(path: &Path, mesh: &Mesh, plane: Plane) -> Result<(), MeshError> {
    match Format::of(path)? {
        Format::Inp => write_inp_file(path, mesh, plane),
        Format::Msh => write_msh_file(path, mesh),
        Format::Vtu => {
            let all: Vec<usize> = (0..mesh.num_cells()).collect();
            write_vtu(path, mesh, &all, &[], &[])
        }
    }
}

enum Format {
    Inp,
    Msh,
    Vtu,
}

impl Format {
    fn of(path: &Path) -> Result<Format, MeshError> {
        let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
        match ext.as_deref() {
            Some("inp") => Ok(Format::Inp),
            Some("msh") => Ok(Format::Msh),
            Some("vtu") => Ok(Format::Vtu),
            _ => Err(MeshError::UnsupportedFormat { path: path.display().to_string() }),
        }
    }
}

fn read_text(path: &Path) -> Result<String, MeshError> {
    std::fs::read_to_string(path).map_err(io_error(path))
}

fn io_error(path: &Path) -> impl Fn(std::io::Error) -> MeshError + '_ {
    move |source| MeshError::Io { path: path.display().to_string(), source }
}

/// Creates `path`, lets `body` write it buffered, and flushes; errors name the path.
fn write_file(path: &Path, body: impl FnOnce(&mut BufWriter<File>) -> std::io::Result<()>) -> Result<(), MeshError> {
    let file = File::create(path).map_err(io_error(path))?;
    let mut w = BufWriter::new(file);
    body(&mut w).and_then(|()| w.flush()).map_err(io_error(path))
}

/// The error for a failed write to a caller's writer (no path known).
fn writer_error(source: std::io::Error) -> MeshError {
    MeshError::Io { path: "output".into(), source }
}

/// Structure check before writing, so a writer never indexes out of range.
fn check_for_writing(mesh: &Mesh) -> Result<(), MeshError> {
    mesh.check_structure(&|_| Location::whole("mesh"))
}

/// Lines in the source file of each mesh item, for validation messages.
struct SourceMap {
    file: String,
    whole: usize,
    nodes: Vec<usize>,
    cells: Vec<usize>,
    node_sets: BTreeMap<String, usize>,
    element_sets: BTreeMap<String, usize>,
}

impl SourceMap {
    fn new(file: &str) -> SourceMap {
        SourceMap { file: file.to_string(), whole: 1, nodes: Vec::new(), cells: Vec::new(), node_sets: BTreeMap::new(), element_sets: BTreeMap::new() }
    }

    fn at(&self, line: usize) -> Location {
        Location::at(&self.file, line)
    }

    fn locate(&self, item: Item) -> Location {
        let line = match item {
            Item::Mesh => Some(self.whole),
            Item::Node(i) => self.nodes.get(i).copied(),
            Item::Cell(i) => self.cells.get(i).copied(),
            Item::NodeSet(name) => self.node_sets.get(name).copied(),
            Item::ElementSet(name) => self.element_sets.get(name).copied(),
        };
        Location { file: self.file.clone(), line }
    }

    /// Reorients clockwise triangles (one warning each), then validates the mesh.
    fn finish(mut self, mut mesh: Mesh, mut warnings: Vec<Warning>, plane: Option<Plane>) -> Result<MeshFile, MeshError> {
        if mesh.cells.is_empty() {
            return Err(MeshError::Invalid { at: Location::whole(&self.file), found: "no elements".into(), expected: "at least one triangle or cohesive element".into() });
        }
        mesh.check_structure(&|item: Item| self.locate(item))?;
        let before = mesh.node_labels.clone();
        let (removed, emptied_sets) = mesh.remove_unused_nodes();
        if let Some(&first) = removed.first() {
            warnings.push(Warning::UnusedNodes { at: self.locate(Item::Node(first)), labels: removed.iter().map(|&n| before[n]).collect(), emptied_sets });
            let mut k = 0;
            self.nodes.retain(|_| {
                k += 1;
                removed.binary_search(&(k - 1)).is_err()
            });
        }
        let locate = |item: Item| self.locate(item);
        for i in mesh.orient_triangles() {
            warnings.push(Warning::Clockwise { at: self.locate(Item::Cell(i)), label: mesh.cell_labels[i], reoriented: true });
        }
        // After orientation only collinear triangles could still report clockwise: they fail.
        warnings.extend(mesh.validate_at(&locate)?);
        Ok(MeshFile { mesh, warnings, plane })
    }
}
