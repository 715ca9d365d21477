//! Result files of a model state.
use crate::io::{write_vtu, Field};
use crate::mesh::{Cell, MeshError};
use crate::model::Model;
use std::path::Path;

/// Writes a model state: triangles only (`triangles_only`, the global view) or all cells.
/// Point data: displacement; cell data: strain, stress [xx, yy, xy, zz], damage, opening,
/// status (1 active, 0 eliminated).
pub fn write_model_vtu(path: &Path, model: &Model, triangles_only: bool) -> Result<(), MeshError> {
    let cells: Vec<usize> = (0..model.mesh().num_cells()).filter(|&c| !triangles_only || matches!(model.mesh().cells[c], Cell::Tri3(_))).collect();
    let outs = model.outputs();
    let mut strain = Vec::with_capacity(3 * cells.len());
    let mut stress = Vec::with_capacity(4 * cells.len());
    let mut damage = Vec::with_capacity(cells.len());
    let mut opening = Vec::with_capacity(2 * cells.len());
    let mut status = Vec::with_capacity(cells.len());
    for &c in &cells {
        let o = &outs[c];
        strain.extend_from_slice(o.strain.as_slice());
        stress.extend_from_slice(&[o.stress[0], o.stress[1], o.stress[2], o.szz]);
        damage.push(o.damage);
        opening.extend_from_slice(&o.opening);
        status.push(if model.active()[c] { 1.0 } else { 0.0 });
    }
    write_vtu(
        path,
        model.mesh(),
        &cells,
        &[Field { name: "displacement", components: 2, values: model.u() }],
        &[
            Field { name: "strain", components: 3, values: &strain },
            Field { name: "stress", components: 4, values: &stress },
            Field { name: "damage", components: 1, values: &damage },
            Field { name: "opening", components: 2, values: &opening },
            Field { name: "status", components: 1, values: &status },
        ],
    )?;
    Ok(())
}
