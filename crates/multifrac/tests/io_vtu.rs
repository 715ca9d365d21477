//! VTK `.vtu` writer/reader and `.pvd` collections: well-formed output (parsed back by our
//! reader), counts, padding of 2-vectors, labels and sets, errors, no panics.
mod common_io;
use std::path::{Path, PathBuf};

use multifrac::io::{parse_vtu, read_mesh, read_pvd, read_vtu, write_mesh, write_pvd, write_vtu, Field, PvdSeries};
use multifrac::mesh::Mesh;
use multifrac::voigt::Plane;

fn tmp(name: &str) -> PathBuf {
    Path::new(env!("CARGO_TARGET_TMPDIR")).join(name)
}

fn assert_has(message: &str, parts: &[&str]) {
    for p in parts {
        assert!(message.contains(p), "message {message:?} lacks {p:?}");
    }
}

fn sample_mesh() -> Mesh {
    let mut m = common_io::sample_mesh(12345.678);
    m.node_sets.insert("A&B <x>".into(), vec![4]);
    m
}

/// Whitespace-separated content of the DataArray named `name` in `text`.
fn array_values(text: &str, name: &str) -> Vec<String> {
    let start = text.find(&format!("Name=\"{name}\"")).unwrap();
    let body = &text[start..];
    let open = body.find('>').unwrap() + 1;
    let close = body.find("</DataArray>").unwrap();
    body[open..close].split_whitespace().map(str::to_string).collect()
}

// Source: VTK XML file format (UnstructuredGrid: Points, Cells connectivity/offsets/types,
// PointData/CellData). Setup: 7 nodes, a subset of 3 cells in a new order [2, 0, 3], a
// 2-component point field, a 3-component and a scalar cell field. Expected: our XML reader
// parses it back to 7 points and exactly those 3 cells with their labels; element sets are
// restricted to the written cells (Cohesive, with no written cell, is left out); the
// 2-vector is padded to 3 components with zeros; the scalar keeps 1 component.
#[test]
fn subset_with_fields_reads_back() {
    let mesh = sample_mesh();
    let cells = [2, 0, 3];
    let disp: Vec<f64> = (0..14).map(|k| k as f64 * 0.5 - 1.0).collect();
    let stress: Vec<f64> = (0..9).map(|k| 1e3 * k as f64 + 0.25).collect();
    let status = [1.0, 0.0, 1.0];
    let path = tmp("io_vtu_subset.vtu");
    write_vtu(
        &path,
        &mesh,
        &cells,
        &[Field { name: "displacement", components: 2, values: &disp }],
        &[Field { name: "stress", components: 3, values: &stress }, Field { name: "status", components: 1, values: &status }],
    )
    .unwrap();
    let back = read_vtu(&path).unwrap().mesh;
    assert_eq!(back.nodes, mesh.nodes);
    assert_eq!(back.node_labels, mesh.node_labels);
    assert_eq!(back.cells, cells.map(|c| mesh.cells[c]).to_vec());
    assert_eq!(back.cell_labels, vec![1_000_000, 40, 8]);
    assert_eq!(back.element_sets.keys().collect::<Vec<_>>(), vec!["Phase1"]);
    assert_eq!(back.element_set("Phase1"), Some(&[0, 1, 2][..]));
    assert_eq!(back.node_sets, mesh.node_sets);

    let text = std::fs::read_to_string(&path).unwrap();
    assert!(text.contains("Name=\"displacement\" NumberOfComponents=\"3\""));
    let d = array_values(&text, "displacement");
    assert_eq!(d.len(), 21);
    for (k, tuple) in d.chunks(3).enumerate() {
        assert_eq!(tuple[0].parse::<f64>().unwrap(), disp[2 * k]);
        assert_eq!(tuple[1].parse::<f64>().unwrap(), disp[2 * k + 1]);
        assert_eq!(tuple[2], "0");
    }
    assert!(text.contains("Name=\"status\" NumberOfComponents=\"1\""));
    assert_eq!(array_values(&text, "stress").len(), 9);
    assert_eq!(array_values(&text, "types"), vec!["5", "5", "5"]);
}

// Source: `multifrac convert` (.inp ↔ .vtu ↔ .msh, README "The command line"). Setup: all cells written through
// write_mesh. Expected: read_mesh gives the same mesh (labels, cells incl. VTK_QUAD cohesive
// elements, sets); the cohesive cell has VTK type 9.
#[test]
fn full_mesh_round_trip() {
    let mesh = sample_mesh();
    let path = tmp("io_vtu_full.vtu");
    write_mesh(&path, &mesh, Plane::Strain).unwrap();
    assert_eq!(read_mesh(&path).unwrap().mesh, mesh);
    let text = std::fs::read_to_string(&path).unwrap();
    assert_eq!(array_values(&text, "types"), vec!["5", "9", "5", "5"]);
    assert_eq!(array_values(&text, "offsets"), vec!["3", "7", "10", "13"]);
}

#[test]
fn writer_rejects_bad_fields() {
    let mesh = sample_mesh();
    let path = tmp("io_vtu_bad.vtu");
    let short = [0.0; 5];
    let e = write_vtu(&path, &mesh, &[0, 1], &[Field { name: "u", components: 2, values: &short }], &[]).unwrap_err().to_string();
    assert_has(&e, &["field 'u' with 5 values", "expected 7 points"]);
    let e = write_vtu(&path, &mesh, &[0], &[], &[Field { name: "label", components: 1, values: &[1.0] }]).unwrap_err().to_string();
    assert_has(&e, &["field name 'label'", "expected a name other than"]);
    let e = write_vtu(&path, &mesh, &[9], &[], &[]).unwrap_err().to_string();
    assert_has(&e, &["cell index 9", "expected indices below 4"]);
}

fn written() -> String {
    let path = tmp("io_vtu_written.vtu");
    write_mesh(&path, &sample_mesh(), Plane::Strain).unwrap();
    std::fs::read_to_string(&path).unwrap()
}

fn error(text: &str) -> String {
    match parse_vtu(text, "t.vtu") {
        Ok(_) => panic!("expected an error"),
        Err(e) => e.to_string(),
    }
}

/// Line (1-based) of the first occurrence of `needle` in `text`.
fn line_of(text: &str, needle: &str) -> usize {
    text[..text.find(needle).unwrap()].matches('\n').count() + 1
}

// Reader errors: each names t.vtu:line and what was expected.
#[test]
fn reader_errors() {
    let w = written();
    let types_line = line_of(&w, "Name=\"types\"");
    let e = error(&w.replace("5 9 5 5", "5 12 5 5"));
    assert_has(&e, &[&format!("t.vtu:{types_line}"), "VTK cell type 12 (cell 1)", "expected 5 (triangle) or 9"]);
    let offsets_line = line_of(&w, "Name=\"offsets\"");
    assert_has(&error(&w.replace("3 7 10 13", "3 8 10 13")), &[&format!("t.vtu:{offsets_line}"), "offset 8 of cell 1", "expected 7"]);
    let e = error(&w.replacen("format=\"ascii\"", "format=\"binary\"", 1));
    assert_has(&e, &["format Some(\"binary\")", "expected format=\"ascii\""]);
    // quick-xml's wording: "expected `</Cells>`, but `</Piece>` was found".
    assert_has(&error(&w.replace("</Cells>", "")), &["expected `</Cells>`", "`</Piece>` was found"]);
    assert_has(&error(&w.replace("NumberOfPoints=\"7\"", "NumberOfPoints=\"8\"")), &["21 values in DataArray", "expected 24 values"]);
    assert_has(&error(&w.replace("12345.678 0", "12345.678 1")), &["point 6 has z = 1", "expected a 2D mesh"]);
    assert_has(&error(&w.replace("12345.678 0", "abc 0")), &["'abc'", "expected finite numbers"]);
    assert_has(&error(&w.replace("&amp;", "&bogus;")), &["attribute 'Name' in <DataArray>", "unrecognized entity `bogus`", "expected &lt;"]);
    assert_has(&error("<VTKFile type=\"PolyData\"></VTKFile>"), &["t.vtu:1", "expected <VTKFile type=\"UnstructuredGrid\">"]);
    assert_has(&error(""), &["no root element", "expected an XML document"]);
    // Collinear triangle 40 (nodes 3, 2, 4 → 3, 2, 1 all on y = 0): error names its label.
    let conn_line = line_of(&w, "Name=\"connectivity\"");
    assert_has(&error(&w.replacen("3 2 4 ", "3 2 1 ", 1)), &[&format!("t.vtu:{conn_line}"), "triangle 40", "zero area"]);
}

// Source: ParaView .pvd collection format. Setup: five steps pushed one by one (a file name
// with '&' to exercise escaping); then resume at t = 0.3. Expected: after every push the file
// parses and lists all steps so far in order; resume keeps the first three.
#[test]
fn pvd_lists_every_step() {
    let path = tmp("io_vtu_series.pvd");
    let mut series = PvdSeries::new(&path);
    for k in 1..=5 {
        let file = format!("vtk/a&b_{k:05}.vtu");
        series.push(0.1 * k as f64, &file).unwrap();
        let listed = read_pvd(&path).unwrap();
        assert_eq!(listed.len(), k);
        assert_eq!(listed[k - 1], (0.1 * k as f64, file));
    }
    assert_eq!(read_pvd(&path).unwrap(), series.steps());
    let resumed = PvdSeries::resume(&path, 0.3 + 1e-12).unwrap();
    assert_eq!(resumed.steps().len(), 3);
    write_pvd(&path, &[]).unwrap();
    assert!(read_pvd(&path).unwrap().is_empty());
}

#[test]
fn unsupported_extension_is_an_error() {
    let e = read_mesh(Path::new("mesh.stl")).unwrap_err().to_string();
    assert_has(&e, &["mesh.stl", "expected extension .inp, .msh or .vtu"]);
    let e = write_mesh(Path::new("mesh"), &sample_mesh(), Plane::Strain).unwrap_err().to_string();
    assert_has(&e, &["expected extension"]);
}

// Robustness: every prefix of a written file, and each line deleted, gives Ok or Err, never a
// panic.
#[test]
fn malformed_variants_never_panic() {
    let full = written();
    for cut in 0..full.len() {
        let _ = parse_vtu(&full[..cut], "p.vtu");
    }
    let lines: Vec<&str> = full.lines().collect();
    for k in 0..lines.len() {
        let mut dropped = lines.clone();
        dropped.remove(k);
        let _ = parse_vtu(&dropped.join("\n"), "p.vtu");
        let mut garbled = lines.clone();
        let g = format!("<{}&#xFFFFFFFF; '\"", lines[k]);
        garbled[k] = &g;
        let _ = parse_vtu(&garbled.join("\n"), "p.vtu");
    }
}
