//! Minimal, tolerant reader of the ASCII VTK UnstructuredGrid (`.vtu`) files the solver writes:
//! Points, Cells (connectivity, offsets, types) and named CellData/PointData arrays. Anything
//! else in the file (FieldData, attributes we do not use) is ignored.

use crate::PlotError;
use std::path::{Path, PathBuf};

/// VTK cell type of a linear triangle.
pub(crate) const VTK_TRIANGLE: u8 = 5;
/// VTK cell type of a 4-node quad (how cohesive elements are written).
pub(crate) const VTK_QUAD: u8 = 9;

/// One named data array, `components` values per point or cell.
#[derive(Debug, Clone)]
pub(crate) struct VtuArray {
    pub name: String,
    pub components: usize,
    pub values: Vec<f64>,
}

/// The parts of an unstructured grid the figures need (2D: z is dropped).
#[derive(Debug, Clone)]
pub(crate) struct VtuMesh {
    pub points: Vec<[f64; 2]>,
    pub connectivity: Vec<usize>,
    pub offsets: Vec<usize>,
    pub types: Vec<u8>,
    pub cell_data: Vec<VtuArray>,
    pub point_data: Vec<VtuArray>,
}

impl VtuMesh {
    pub(crate) fn read(path: &Path) -> Result<Self, PlotError> {
        let text = std::fs::read_to_string(path).map_err(|e| PlotError::io(path, e))?;
        parse(path, &text)
    }

    pub(crate) fn n_cells(&self) -> usize {
        self.types.len()
    }

    /// Node indices of cell `c`.
    pub(crate) fn cell(&self, c: usize) -> &[usize] {
        let start = if c == 0 { 0 } else { self.offsets[c - 1] };
        &self.connectivity[start..self.offsets[c]]
    }

    pub(crate) fn cell_array(&self, name: &str) -> Option<&VtuArray> {
        self.cell_data.iter().find(|a| a.name == name)
    }

    pub(crate) fn point_array(&self, name: &str) -> Option<&VtuArray> {
        self.point_data.iter().find(|a| a.name == name)
    }
}

#[derive(Clone, Copy, PartialEq)]
enum Section {
    None,
    PointData,
    CellData,
    Points,
    Cells,
}

fn err(path: &Path, message: impl Into<String>) -> PlotError {
    PlotError::Vtu { path: PathBuf::from(path), message: message.into() }
}

/// Value of attribute `key` inside a tag's attribute text (`key="value"`).
fn attribute<'a>(attrs: &'a str, key: &str) -> Option<&'a str> {
    let mut rest = attrs;
    while let Some(i) = rest.find(key) {
        let before_ok = i == 0 || rest.as_bytes()[i - 1].is_ascii_whitespace();
        let after = rest[i + key.len()..].trim_start();
        if before_ok {
            if let Some(after_eq) = after.strip_prefix('=') {
                let after_eq = after_eq.trim_start();
                let quote = after_eq.chars().next()?;
                if quote == '"' || quote == '\'' {
                    let body = &after_eq[1..];
                    return body.find(quote).map(|end| &body[..end]);
                }
            }
        }
        rest = &rest[i + key.len()..];
    }
    None
}

fn parse(path: &Path, text: &str) -> Result<VtuMesh, PlotError> {
    if !text.contains("UnstructuredGrid") {
        return Err(err(path, "not a VTK UnstructuredGrid file"));
    }
    let mut section = Section::None;
    let mut points: Option<Vec<f64>> = None;
    let mut points_nc = 3;
    let (mut conn, mut offs, mut types) = (None, None, None);
    let mut cell_data = Vec::new();
    let mut point_data = Vec::new();
    let mut pos = 0;
    while let Some(lt) = text[pos..].find('<') {
        let start = pos + lt + 1;
        let close = text[start..].find('>').map(|i| start + i).ok_or_else(|| err(path, "unterminated tag"))?;
        let tag = &text[start..close];
        pos = close + 1;
        let closing = tag.starts_with('/');
        let name_end = tag.find(|c: char| c.is_ascii_whitespace() || c == '/').filter(|&i| i > 0).unwrap_or(tag.len());
        let name = if closing { &tag[1..] } else { &tag[..name_end] };
        let name = name.trim();
        match (name, closing) {
            ("PointData", false) => section = Section::PointData,
            ("CellData", false) => section = Section::CellData,
            ("Points", false) => section = Section::Points,
            ("Cells", false) => section = Section::Cells,
            ("PointData" | "CellData" | "Points" | "Cells", true) => section = Section::None,
            ("DataArray", false) => {
                let attrs = &tag[name_end..];
                let label = attribute(attrs, "Name").unwrap_or("").to_string();
                let format = attribute(attrs, "format").unwrap_or("ascii");
                if format != "ascii" {
                    return Err(err(path, format!("DataArray `{label}` has format=\"{format}\", only ascii is read")));
                }
                let components: usize = match attribute(attrs, "NumberOfComponents") {
                    Some(s) => s.trim().parse().map_err(|_| err(path, format!("DataArray `{label}`: NumberOfComponents=\"{s}\"")))?,
                    None => 1,
                };
                let values = if tag.ends_with('/') {
                    Vec::new()
                } else {
                    let end = text[pos..].find("</DataArray").map(|i| pos + i).ok_or_else(|| err(path, format!("DataArray `{label}` is not closed")))?;
                    let body = &text[pos..end];
                    pos = end;
                    body.split_ascii_whitespace()
                        .map(|w| w.parse::<f64>().map_err(|_| err(path, format!("DataArray `{label}`: `{w}` is not a number"))))
                        .collect::<Result<Vec<_>, _>>()?
                };
                match section {
                    Section::Points => {
                        points = Some(values);
                        points_nc = components;
                    }
                    Section::Cells => match label.as_str() {
                        "connectivity" => conn = Some(values),
                        "offsets" => offs = Some(values),
                        "types" => types = Some(values),
                        _ => {}
                    },
                    Section::CellData => cell_data.push(VtuArray { name: label, components: components.max(1), values }),
                    Section::PointData => point_data.push(VtuArray { name: label, components: components.max(1), values }),
                    Section::None => {}
                }
            }
            _ => {}
        }
    }
    let points = points.ok_or_else(|| err(path, "no <Points> DataArray"))?;
    if points_nc < 2 || points.len() % points_nc != 0 {
        return Err(err(path, "Points: expected 2 or 3 components per point"));
    }
    let points: Vec<[f64; 2]> = points.chunks(points_nc).map(|p| [p[0], p[1]]).collect();
    let to_index = |v: Vec<f64>, what: &str| -> Result<Vec<usize>, PlotError> {
        v.into_iter().map(|x| if x >= 0.0 && x.fract() == 0.0 { Ok(x as usize) } else { Err(err(path, format!("Cells {what}: `{x}` is not a non-negative integer"))) }).collect()
    };
    let connectivity = to_index(conn.ok_or_else(|| err(path, "no Cells `connectivity` DataArray"))?, "connectivity")?;
    let offsets = to_index(offs.ok_or_else(|| err(path, "no Cells `offsets` DataArray"))?, "offsets")?;
    let types: Vec<u8> = to_index(types.ok_or_else(|| err(path, "no Cells `types` DataArray"))?, "types")?
        .into_iter()
        .map(|t| u8::try_from(t).map_err(|_| err(path, format!("Cells types: `{t}` out of range"))))
        .collect::<Result<_, _>>()?;
    if offsets.len() != types.len() {
        return Err(err(path, format!("{} offsets but {} cell types", offsets.len(), types.len())));
    }
    let mut prev = 0;
    for &o in &offsets {
        if o < prev || o > connectivity.len() {
            return Err(err(path, format!("Cells offsets: `{o}` is not increasing within the connectivity")));
        }
        prev = o;
    }
    if let Some(&bad) = connectivity.iter().find(|&&i| i >= points.len()) {
        return Err(err(path, format!("connectivity refers to point {bad}, only {} points", points.len())));
    }
    // Figures index triangle nodes 0..3 and quad nodes 0..4: check the counts once here.
    for (c, &t) in types.iter().enumerate() {
        let start = if c == 0 { 0 } else { offsets[c - 1] };
        let need = match t {
            VTK_TRIANGLE => 3,
            VTK_QUAD => 4,
            _ => continue,
        };
        if offsets[c] - start != need {
            return Err(err(path, format!("cell {c} of type {t} has {} nodes, expected {need}", offsets[c] - start)));
        }
    }
    for a in &cell_data {
        if a.values.len() != a.components * types.len() {
            return Err(err(path, format!("CellData `{}`: {} values, expected {} cells × {} components", a.name, a.values.len(), types.len(), a.components)));
        }
    }
    for a in &point_data {
        if a.values.len() != a.components * points.len() {
            return Err(err(path, format!("PointData `{}`: {} values, expected {} points × {} components", a.name, a.values.len(), points.len(), a.components)));
        }
    }
    Ok(VtuMesh { points, connectivity, offsets, types, cell_data, point_data })
}

#[cfg(test)]
mod tests {
    use super::*;

    // Setup: a 2-cell grid (one triangle, one quad) with a 3-component cell array, written the
    // way VTK's XML ASCII layout specifies. Expected: exact round trip of the numbers (they are
    // small integers / short decimals, so no tolerance is needed).
    #[test]
    fn reads_points_cells_and_cell_data() {
        let text = r#"<?xml version="1.0"?>
<VTKFile type="UnstructuredGrid" version="1.0" byte_order="LittleEndian">
<UnstructuredGrid><Piece NumberOfPoints="5" NumberOfCells="2">
<PointData><DataArray type="Float64" Name="displacement" NumberOfComponents="3" format="ascii">
0 0 0 0 0 0 0 0 0 0 0 0 0 0 0</DataArray></PointData>
<CellData>
<DataArray type="Float64" Name="stress" NumberOfComponents="3" format="ascii">1 2 3 4.5 5 6</DataArray>
<DataArray type="Int32" Name="status" format="ascii">1 0</DataArray>
</CellData>
<Points><DataArray type="Float64" NumberOfComponents="3" format="ascii">
0 0 0 1 0 0 1 1 0 0 1 0 2 2 0</DataArray></Points>
<Cells>
<DataArray type="Int64" Name="connectivity" format="ascii">0 1 2 0 1 2 3</DataArray>
<DataArray type="Int64" Name="offsets" format="ascii">3 7</DataArray>
<DataArray type="UInt8" Name="types" format="ascii">5 9</DataArray>
</Cells></Piece></UnstructuredGrid></VTKFile>"#;
        let m = parse(Path::new("t.vtu"), text).unwrap();
        assert_eq!(m.points.len(), 5);
        assert_eq!(m.points[4], [2.0, 2.0]);
        assert_eq!(m.n_cells(), 2);
        assert_eq!(m.cell(0), &[0, 1, 2]);
        assert_eq!(m.cell(1), &[0, 1, 2, 3]);
        assert_eq!(m.types, vec![VTK_TRIANGLE, VTK_QUAD]);
        assert_eq!(m.cell_array("stress").unwrap().values[3], 4.5);
        assert_eq!(m.cell_array("status").unwrap().values, vec![1.0, 0.0]);
        assert!(m.cell_array("displacement").is_none(), "point data is not cell data");
    }

    // Setup: connectivity pointing past the last point, a 2-node triangle and a binary array.
    // Expected: errors
    // that name the file, since a corrupt VTU must not panic the plotter.
    #[test]
    fn corrupt_files_are_errors() {
        let bad = r#"<VTKFile type="UnstructuredGrid"><Points><DataArray NumberOfComponents="3" format="ascii">0 0 0</DataArray></Points>
<Cells><DataArray Name="connectivity" format="ascii">0 1 2</DataArray><DataArray Name="offsets" format="ascii">3</DataArray><DataArray Name="types" format="ascii">5</DataArray></Cells></VTKFile>"#;
        let e = parse(Path::new("b.vtu"), bad).unwrap_err().to_string();
        assert!(e.contains("b.vtu") && e.contains("point 1"), "{e}");
        let short = bad.replace(">0 1 2</DataArray>", ">0 0</DataArray>").replace(">3</DataArray>", ">2</DataArray>");
        let e = parse(Path::new("b.vtu"), &short).unwrap_err().to_string();
        assert!(e.contains("has 2 nodes, expected 3"), "{e}");
        let bin = bad.replacen("format=\"ascii\"", "format=\"binary\"", 1);
        let e = parse(Path::new("b.vtu"), &bin).unwrap_err().to_string();
        assert!(e.contains("only ascii"), "{e}");
    }
}
