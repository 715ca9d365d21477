//! Result files of a model state.
use crate::io::{write_vtu, Field};
use crate::mesh::{Cell, MeshError};
use crate::model::Model;
use std::path::Path;

/// Writes a model state: triangles only (`triangles_only`) or all cells, cohesive elements as
/// VTK_QUAD cells of their four nodes (COH2D4 order; zero area until the crack opens, so show
/// them on the mesh warped by `displacement`). Point data: displacement; cell data: strain,
/// stress [xx, yy, xy, zz], damage, opening [δ_n, δ_t], status (1 active, 0 eliminated), and
/// for thresholding the crack as scalars `cohesive` (1 cohesive, 0 triangle), `opening_n`,
/// `opening_t`, `traction_n`, `traction_t`. Triangles carry 0 in every cohesive array and
/// cohesive cells 0 in strain and stress (never NaN), so a threshold such as
/// `damage ≥ 0.5` or `cohesive = 1` selects crack cells only.
pub fn write_model_vtu(path: &Path, model: &Model, triangles_only: bool) -> Result<(), MeshError> {
    let cells: Vec<usize> = (0..model.mesh().num_cells()).filter(|&c| !triangles_only || matches!(model.mesh().cells[c], Cell::Tri3(_))).collect();
    let outs = model.outputs();
    let mut strain = Vec::with_capacity(3 * cells.len());
    let mut stress = Vec::with_capacity(4 * cells.len());
    let mut damage = Vec::with_capacity(cells.len());
    let mut opening = Vec::with_capacity(2 * cells.len());
    let mut status = Vec::with_capacity(cells.len());
    let mut cohesive = Vec::with_capacity(cells.len());
    let mut scalars: [Vec<f64>; 4] = std::array::from_fn(|_| Vec::with_capacity(cells.len()));
    for &c in &cells {
        let o = &outs[c];
        let is_cohesive = matches!(model.mesh().cells[c], Cell::Cohesive4(_));
        // Each array holds its own kind's value, 0 for the other kind (an output struct may
        // carry leftovers of the other role).
        let own = |v: f64, cohesive_value: bool| if cohesive_value == is_cohesive && v.is_finite() { v } else { 0.0 };
        strain.extend(o.strain.as_slice().iter().map(|&v| own(v, false)));
        stress.extend([o.stress[0], o.stress[1], o.stress[2], o.szz].map(|v| own(v, false)));
        damage.push(own(o.damage, true));
        opening.extend(o.opening.map(|v| own(v, true)));
        status.push(if model.active()[c] { 1.0 } else { 0.0 });
        cohesive.push(if is_cohesive { 1.0 } else { 0.0 });
        for (k, v) in [o.opening[0], o.opening[1], o.traction[0], o.traction[1]].into_iter().enumerate() {
            scalars[k].push(own(v, true));
        }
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
            Field { name: "cohesive", components: 1, values: &cohesive },
            Field { name: "opening_n", components: 1, values: &scalars[0] },
            Field { name: "opening_t", components: 1, values: &scalars[1] },
            Field { name: "traction_n", components: 1, values: &scalars[2] },
            Field { name: "traction_t", components: 1, values: &scalars[3] },
        ],
    )?;
    Ok(())
}
