//! The `.vtu` and `.pvd` files of a results directory, read with the solver's own reader
//! (`multifrac::io`, quick-xml based; one reader for writer, run and figures), in the shape the
//! figures use: points, cells as VTK types, named point and cell arrays.

use crate::PlotError;
use multifrac::io::DataArray;
use multifrac::mesh::Cell;
use std::path::{Path, PathBuf};

/// VTK cell type of a linear triangle.
pub(crate) const VTK_TRIANGLE: u8 = 5;
/// VTK cell type of a 4-node quad (how cohesive elements are written).
pub(crate) const VTK_QUAD: u8 = 9;

/// The parts of an unstructured grid the figures need (2D).
#[derive(Debug, Clone)]
pub(crate) struct VtuMesh {
    pub points: Vec<[f64; 2]>,
    /// Element labels (the file's `label` array; 1, 2, … for files without one).
    pub cell_labels: Vec<u64>,
    cells: Vec<Cell>,
    pub types: Vec<u8>,
    cell_data: Vec<DataArray>,
    point_data: Vec<DataArray>,
}

impl VtuMesh {
    pub(crate) fn read(path: &Path) -> Result<Self, PlotError> {
        let f = multifrac::io::read_vtu_with_data(path).map_err(|e| PlotError::Vtu { path: PathBuf::from(path), message: e.to_string() })?;
        let types = f.mesh.mesh.cells.iter().map(|c| if matches!(c, Cell::Tri3(_)) { VTK_TRIANGLE } else { VTK_QUAD }).collect();
        let m = f.mesh.mesh;
        Ok(VtuMesh { points: m.nodes, cell_labels: m.cell_labels, cells: m.cells, types, cell_data: f.cell_data, point_data: f.point_data })
    }

    pub(crate) fn n_cells(&self) -> usize {
        self.cells.len()
    }

    /// Node indices of cell `c`.
    pub(crate) fn cell(&self, c: usize) -> &[usize] {
        self.cells[c].nodes()
    }

    pub(crate) fn cell_array(&self, name: &str) -> Option<&DataArray> {
        self.cell_data.iter().find(|a| a.name == name)
    }

    pub(crate) fn point_array(&self, name: &str) -> Option<&DataArray> {
        self.point_data.iter().find(|a| a.name == name)
    }
}

/// The last data set of a `.pvd` series (the run's index of its VTU files), as a path next to
/// the `.pvd`; `None` for an empty series.
pub(crate) fn last_in_series(pvd: &Path) -> Result<Option<PathBuf>, PlotError> {
    let steps = multifrac::io::read_pvd(pvd).map_err(|e| PlotError::Vtu { path: PathBuf::from(pvd), message: e.to_string() })?;
    Ok(steps.last().map(|(_, file)| pvd.parent().unwrap_or(Path::new(".")).join(file)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use multifrac::io::{write_vtu, Field};
    use multifrac::mesh::Mesh;

    fn temp(name: &str) -> PathBuf {
        std::env::temp_dir().join(format!("multifrac-plot-vtu-{}-{name}", std::process::id()))
    }

    // Setup: a triangle pair split by one cohesive element (duplicated nodes 1, 2 → 4, 5),
    // written by the solver's writer with a 2-component point array (written padded to VTK's 3)
    // and a 3-component cell array. Expected: the same points, cells, VTK types and numbers back
    // (exact: short decimals round-trip through the writer's shortest representation).
    #[test]
    fn reads_what_the_solver_writes() {
        let mesh = Mesh {
            nodes: vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [2.0, 1.0], [1.0, 0.0], [1.0, 1.0]],
            node_labels: (1..=6).collect(),
            cells: vec![Cell::Tri3([0, 1, 2]), Cell::Tri3([4, 3, 5]), Cell::Cohesive4([1, 2, 5, 4])],
            cell_labels: vec![1, 2, 3],
            ..Mesh::default()
        };
        let path = temp("ok.vtu");
        let u: Vec<f64> = (0..12).map(|k| 0.5 * k as f64).collect();
        let stress: Vec<f64> = (0..9).map(|k| k as f64 + 0.25).collect();
        write_vtu(&path, &mesh, &[0, 1, 2], &[Field { name: "displacement", components: 2, values: &u }], &[Field { name: "stress", components: 3, values: &stress }]).unwrap();
        let m = VtuMesh::read(&path).unwrap();
        assert_eq!(m.points, mesh.nodes);
        assert_eq!((m.n_cells(), m.cell(2)), (3, &[1, 2, 5, 4][..]));
        assert_eq!(m.types, vec![VTK_TRIANGLE, VTK_TRIANGLE, VTK_QUAD]);
        assert_eq!(m.cell_array("stress").unwrap().values, stress);
        // The writer pads 2D vectors to VTK's three components.
        let d = m.point_array("displacement").unwrap();
        let padded: Vec<f64> = u.chunks(2).flat_map(|p| [p[0], p[1], 0.0]).collect();
        assert_eq!((d.components, &d.values), (3, &padded));
        assert!(m.cell_array("displacement").is_none(), "point data is not cell data");
        std::fs::remove_file(&path).ok();
    }

    // Setup: connectivity past the last point, and a file cut in the middle. Expected: errors
    // naming the file (a corrupt VTU must not panic the plotter).
    #[test]
    fn corrupt_files_are_errors() {
        let path = temp("bad.vtu");
        let bad = r#"<VTKFile type="UnstructuredGrid"><UnstructuredGrid><Piece NumberOfPoints="1" NumberOfCells="1"><Points><DataArray NumberOfComponents="3" format="ascii">0 0 0</DataArray></Points>
<Cells><DataArray Name="connectivity" format="ascii">0 1 2</DataArray><DataArray Name="offsets" format="ascii">3</DataArray><DataArray Name="types" format="ascii">5</DataArray></Cells></Piece></UnstructuredGrid></VTKFile>"#;
        std::fs::write(&path, bad).unwrap();
        let e = VtuMesh::read(&path).unwrap_err().to_string();
        assert!(e.contains("bad.vtu") && e.contains("point index 1"), "{e}");
        std::fs::write(&path, &bad[..bad.len() / 2]).unwrap();
        let e = VtuMesh::read(&path).unwrap_err().to_string();
        assert!(e.contains("bad.vtu"), "{e}");
        std::fs::remove_file(&path).ok();
    }
}
