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
    let bytes = std::fs::read(path).map_err(io_error(path))?;
    String::from_utf8(bytes).map_err(|e| {
        let (line, column, byte) = utf8_error_position(e.as_bytes(), &e.utf8_error());
        MeshError::Invalid {
            at: Location::at(&path.display().to_string(), line),
            found: format!("a byte 0x{byte:02x} that is not UTF-8 at byte offset {} (column {column})", e.utf8_error().valid_up_to()),
            expected: "UTF-8 text (an ASCII or UTF-8 heading or comment; re-save a Latin-1 file as UTF-8)".into(),
        }
    })
}

/// The 1-based line and byte column of the first invalid byte of `bytes`, and that byte.
pub fn utf8_error_position(bytes: &[u8], e: &std::str::Utf8Error) -> (usize, usize, u8) {
    let at = e.valid_up_to();
    let before = &bytes[..at];
    let line = before.iter().filter(|&&b| b == b'\n').count() + 1;
    let column = at - before.iter().rposition(|&b| b == b'\n').map_or(0, |p| p + 1) + 1;
    (line, column, bytes.get(at).copied().unwrap_or(0))
}

fn io_error(path: &Path) -> impl Fn(std::io::Error) -> MeshError + '_ {
    move |source| MeshError::Io { path: path.display().to_string(), source }
}

/// Writes `path` with `body` (buffered, then flushed); errors name the path. A regular file (or
/// a new one) is written to `path.tmp` and renamed over `path`, so a reader never sees it half
/// written, and a failed write (a full disk) leaves no partial file; anything else (a device
/// such as `/dev/stdout`, a pipe, a symbolic link, which a rename would replace) is written in
/// place.
fn write_file(path: &Path, body: impl FnOnce(&mut BufWriter<File>) -> std::io::Result<()>) -> Result<(), MeshError> {
    let in_place = std::fs::symlink_metadata(path).is_ok_and(|m| !m.is_file());
    let target = if in_place {
        path.to_path_buf()
    } else {
        let mut tmp = path.as_os_str().to_owned();
        tmp.push(".tmp");
        std::path::PathBuf::from(tmp)
    };
    let file = File::create(&target).map_err(io_error(path))?;
    let mut w = BufWriter::new(file);
    let written = body(&mut w).and_then(|()| w.flush());
    drop(w);
    if in_place {
        return written.map_err(io_error(path));
    }
    if let Err(e) = written.and_then(|()| std::fs::rename(&target, path)) {
        let _ = std::fs::remove_file(&target);
        return Err(io_error(path)(e));
    }
    Ok(())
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
