//! Abaqus `.inp` reader and writer: syntax features, validation errors (each message must name
//! file:line, the label and what was expected), reorientation, round trips, no panics.
mod common_io;
use multifrac::io::{parse_inp, read_inp, write_inp, write_inp_file, Warning};
use multifrac::mesh::{Cell, Mesh};
use multifrac::voigt::Plane;

/// Joins lines so that `lines[k]` is line k + 1 of the text.
fn text(lines: &[&str]) -> String {
    lines.join("\n")
}

fn error(lines: &[&str]) -> String {
    match parse_inp(&text(lines), "t.inp") {
        Ok(m) => panic!("expected an error, got a mesh with {} cells", m.mesh.num_cells()),
        Err(e) => e.to_string(),
    }
}

fn assert_has(message: &str, parts: &[&str]) {
    for p in parts {
        assert!(message.contains(p), "message {message:?} lacks {p:?}");
    }
}

/// A unit square of two CCW triangles with non-contiguous labels (lines 1–9).
const SQUARE: [&str; 9] =
    ["*Node", "10, 0.0, 0.0", "20, 1.0, 0.0", "30, 1.0, 1.0", "40, 0.0, 1.0", "*Element, type=CPE3, elset=Bulk", "7, 10, 20, 30", "9, 10, 30, 40", "*Nset, nset=Left"];

fn square_with(extra: &[&str]) -> Vec<&'static str> {
    let mut v: Vec<&str> = SQUARE.to_vec();
    v.push("10, 40");
    v.extend_from_slice(extra);
    // Leak is fine in tests: gives 'static lines for the helpers above.
    v.into_iter().map(|s| &*Box::leak(s.to_string().into_boxed_str())).collect()
}

// Source: Abaqus keyword syntax (comments `**`, case-insensitive keywords and parameters,
// blank lines, trailing-comma continuation, generate, set names inside set lists).
// Setup: one file using every feature. Expected: the exact mesh below (indices in file order).
#[test]
fn syntax_features() {
    let t = text(&[
        "*HEADING",
        "any text, even with commas",
        "** a comment line",
        "",
        "*node, NSET=AllNodes",
        "1, 0., 0.",
        "2,",
        "   1.0D+00, 0.0",
        "3, 1.0, 1.0, 0.0",
        "   ",
        "4, 0.0, 1.0",
        "*ELEMENT, TYPE=cps3,",
        "  ELSET=Tris",
        "100, 1, 2,",
        "  3",
        "200, 1, 3, 4",
        "*elset, elset=gen, GENERATE",
        "100, 200, 100",
        "*Elset, elset=Copy",
        "gen,",
        "*Nset, nset=\"Corner Pair\"",
        "1, 3,",
        "*Material, name=steel",
        "*Elastic",
        "200000., 0.3",
    ]);
    let read = parse_inp(&t, "f.inp").unwrap();
    let m = &read.mesh;
    assert_eq!(m.nodes, vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]);
    assert_eq!(m.node_labels, vec![1, 2, 3, 4]);
    assert_eq!(m.cells, vec![Cell::Tri3([0, 1, 2]), Cell::Tri3([0, 2, 3])]);
    assert_eq!(m.cell_labels, vec![100, 200]);
    assert_eq!(m.element_set("tris"), Some(&[0, 1][..]));
    assert_eq!(m.element_set("GEN"), Some(&[0, 1][..]));
    assert_eq!(m.element_set("copy"), Some(&[0, 1][..]));
    assert_eq!(m.node_set("allnodes"), Some(&[0, 1, 2, 3][..]));
    assert_eq!(m.node_set("Corner Pair"), Some(&[0, 2][..]));
    assert_eq!(read.plane, Some(Plane::Stress));
    // *Material (line 23) and *Elastic (line 24) are skipped with a warning each.
    let skipped: Vec<String> = read.warnings.iter().map(|w| w.to_string()).collect();
    assert_eq!(skipped.len(), 2, "{skipped:?}");
    assert_has(&skipped[0], &["f.inp:23", "*material"]);
    assert_has(&skipped[1], &["f.inp:24", "*elastic", "1 data line"]);
}

// Source: the .inp element types (CPE3 plane strain, CPS3 plane stress) fix the plane. Setup: CPE3 only, CPE3+CPS3, COH2D4 only.
// Expected: Some(Strain), None (mixed), None (no triangles).
#[test]
fn plane_from_element_types() {
    let strain = parse_inp(&text(&square_with(&[])), "t.inp").unwrap();
    assert_eq!(strain.plane, Some(Plane::Strain));
    let mixed = text(&["*Node", "1, 0, 0", "2, 1, 0", "3, 1, 1", "4, 0, 1", "*Element, type=CPE3", "1, 1, 2, 3", "*Element, type=CPS3", "2, 1, 3, 4"]);
    assert_eq!(parse_inp(&mixed, "t.inp").unwrap().plane, None);
    let cohesive_only = text(&["*Node", "1, 0, 0", "2, 1, 0", "3, 1, 0", "4, 0, 0", "*Element, type=COH2D4", "5, 1, 2, 3, 4"]);
    let read = parse_inp(&cohesive_only, "t.inp").unwrap();
    assert_eq!(read.plane, None);
    assert_eq!(read.mesh.cells, vec![Cell::Cohesive4([0, 1, 2, 3])]);
}

// Source: docs/method.md §1 (triangles counter-clockwise). Setup: element 9 listed clockwise
// (10, 40, 30) on line 8. Expected: nodes swapped to CCW, positive area, one warning naming
// t.inp:8 and triangle 9.
#[test]
fn clockwise_triangle_is_reoriented_with_warning() {
    let mut lines = square_with(&[]);
    lines[7] = "9, 10, 40, 30";
    let read = parse_inp(&text(&lines), "t.inp").unwrap();
    assert_eq!(read.mesh.cells[1], Cell::Tri3([0, 2, 3]));
    assert!(read.mesh.signed_area([0, 2, 3]) > 0.0);
    assert_eq!(read.warnings.len(), 1);
    assert!(matches!(read.warnings[0], Warning::Clockwise { label: 9, reoriented: true, .. }));
    assert_has(&read.warnings[0].to_string(), &["t.inp:8", "triangle 9", "clockwise", "reoriented"]);
}

// Validation errors. Each test: one defect on a known line; the message must
// contain file:line, the label and the word "expected".
#[test]
fn error_collinear_triangle() {
    let e = error(&square_with(&["*Node", "50, 2.0, 0.0", "*Element, type=CPE3", "11, 10, 20, 50"]));
    assert_has(&e, &["t.inp:14", "triangle 11", "zero area", "expected"]);
}

#[test]
fn error_undefined_node() {
    let e = error(&square_with(&["*Element, type=CPE3", "12, 10, 20, 99"]));
    assert_has(&e, &["t.inp:12", "element 12", "undefined node 99", "expected"]);
}

#[test]
fn error_duplicate_node_label() {
    let e = error(&square_with(&["*Node", "20, 5.0, 5.0"]));
    assert_has(&e, &["t.inp:12", "node label 20", "first at t.inp:3", "expected unique"]);
}

#[test]
fn error_duplicate_element_label() {
    let e = error(&square_with(&["*Element, type=CPE3", "7, 20, 30, 40"]));
    assert_has(&e, &["t.inp:12", "element label 7", "first at t.inp:7", "expected unique"]);
}

#[test]
fn error_empty_set() {
    let e = error(&square_with(&["*Elset, elset=Empty", "*Nset, nset=X", "10"]));
    assert_has(&e, &["t.inp:11", "element set 'Empty'", "empty", "expected at least one"]);
}

#[test]
fn error_set_with_unknown_label() {
    let e = error(&square_with(&["*Nset, nset=Top", "40,", "77"]));
    assert_has(&e, &["t.inp:13", "node set 'Top'", "node 77", "expected defined nodes"]);
    let g = error(&square_with(&["*Elset, elset=G, generate", "7, 11, 2"]));
    assert_has(&g, &["t.inp:12", "element set 'G'", "element 11", "expected"]);
}

#[test]
fn error_set_with_unknown_set_name() {
    let e = error(&square_with(&["*Elset, elset=X", "NoSuchSet"]));
    assert_has(&e, &["t.inp:12", "'NoSuchSet'", "element set 'X'", "expected a positive element label or the name"]);
}

/// Two triangles sharing the edge (1,0)-(0,0)... with a cohesive element 5 on line 10.
fn cohesive(top_left: &str) -> Vec<&'static str> {
    let lines = vec![
        "*Node".to_string(),
        "1, 0.0, 0.0".into(),
        "2, 1.0, 0.0".into(),
        "3, 1.0, 0.0".into(),
        format!("4, {top_left}"),
        "5, 0.5, 1.0".into(),
        "6, 0.5, -1.0".into(),
        "*Element, type=COH2D4".into(),
        "5, 1, 2, 3, 4".into(),
        "*Element, type=CPE3".into(),
        "1, 4, 3, 5".into(),
        "2, 1, 6, 2".into(),
    ];
    lines.into_iter().map(|s| &*Box::leak(s.into_boxed_str())).collect()
}

// Source: COH2D4 convention (node 4 faces node 1, node 3 faces node 2). Setup: node 4 at
// (0, 1e-3) instead of (0, 0), face length 1, tolerance 1e-6. Expected: error on line 9 naming
// element 5 and the pair (1, 4). The exact geometry (node 4 at the origin) reads fine.
#[test]
fn error_cohesive_pairs_not_coincident() {
    assert!(parse_inp(&text(&cohesive("0.0, 0.0")), "t.inp").is_ok());
    let e = error(&cohesive("0.0, 1e-3"));
    assert_has(&e, &["t.inp:9", "cohesive element 5", "nodes 1 and 4", "expected coincident"]);
}

// Setup: all four cohesive nodes at the origin. Expected: zero-length error on line 9.
#[test]
fn error_zero_length_cohesive() {
    let mut lines = cohesive("0.0, 0.0");
    lines[2] = "2, 0.0, 0.0";
    lines[3] = "3, 0.0, 0.0";
    lines[11] = "2, 1, 6, 5";
    let e = error(&lines);
    assert_has(&e, &["t.inp:9", "cohesive element 5", "zero length", "expected"]);
}

#[test]
fn error_unsupported_or_missing_type() {
    assert_has(&error(&["*Node", "1, 0, 0", "*Element, type=CPE4", "1, 1, 1, 1, 1"]), &["t.inp:3", "CPE4", "expected CPE3, CPS3 or COH2D4"]);
    assert_has(&error(&["*Node", "1, 0, 0", "*Element", "1, 1, 1, 1"]), &["t.inp:3", "without type", "expected type="]);
}

// Malformed data: garbage numbers, truncated records, data before any keyword, non-finite or
// 3D coordinates, bad generate ranges, no elements, sets without names.
#[test]
fn error_malformed_lines() {
    assert_has(&error(&["*Node", "1, abc, 0.0"]), &["t.inp:2", "'abc' as x coordinate", "expected a finite number"]);
    assert_has(&error(&["*Node", "1, nan, 0.0"]), &["t.inp:2", "x coordinate", "expected a finite number"]);
    assert_has(&error(&["*Node", "1, 0.0"]), &["t.inp:2", "2 field(s)", "expected label, x, y"]);
    assert_has(&error(&["*Node", "-3, 0.0, 0.0"]), &["t.inp:2", "'-3' as node label", "expected a positive integer"]);
    assert_has(&error(&["*Node", "1, 0, 0, 2.5"]), &["t.inp:2", "node 1 has z = 2.5", "expected a 2D mesh"]);
    assert_has(&error(&["*Node", "1, 0, 0", "*Element, type=CPE3", "7, 1, 1"]), &["t.inp:4", "2 node(s)", "expected an element label and 3 node labels"]);
    assert_has(&error(&["*Node", "1, 0, 0", "*Element, type=CPE3", "7, 1, 1, 1, 1"]), &["t.inp:4", "4 node(s)", "expected"]);
    assert_has(&error(&["1, 0, 0", "*Node"]), &["t.inp:1", "before any keyword", "expected a keyword line"]);
    assert_has(&error(&square_with(&["*Nset, nset=R, generate", "40, 10"])), &["t.inp:12", "40 to 10", "expected start <= end"]);
    assert_has(&error(&square_with(&["*Nset, nset=R, generate", "10, 40, 0"])), &["t.inp:12", "'0' as generate step", "expected a positive integer"]);
    assert_has(&error(&square_with(&["*Nset, nset=R, generate", "10"])), &["t.inp:12", "1 value(s)", "expected start, end[, step]"]);
    assert_has(&error(&square_with(&["*Nset", "10"])), &["t.inp:11", "without nset=", "expected nset=NAME"]);
    assert_has(&error(&["*Node", "1, 0, 0"]), &["t.inp", "no elements", "expected at least one"]);
}

// Setup: generate over labels 1..=10^18 where only labels 1..3 exist. Expected: an error about
// label 4 at once (the range is not expanded), not a hang or an allocation failure.
#[test]
fn huge_generate_range_fails_fast() {
    let e = error(&["*Node", "1, 0, 0", "2, 1, 0", "3, 0, 1", "*Element, type=CPE3", "1, 1, 2, 3", "*Nset, nset=All, generate", "1, 1000000000000000000"]);
    assert_has(&e, &["t.inp:8", "node set 'All'", "node 4"]);
}

fn sample_mesh() -> Mesh {
    let mut m = common_io::sample_mesh(12345.678);
    m.node_sets.insert("Top Row".into(), vec![4]);
    m.element_sets.insert("All".into(), vec![0, 1, 2, 3]);
    m
}

// Source: round trips preserve nodes, elements, sets, labels. Setup: a mesh with
// non-contiguous labels, interleaved cell types, a set name with a space, awkward
// coordinates. Expected: read(write(mesh)) == mesh exactly (f64 written shortest-exact), for
// both planes, via a writer and via a file.
#[test]
fn round_trip_preserves_everything() {
    let mesh = sample_mesh();
    assert!(mesh.validate().unwrap().is_empty());
    for plane in [Plane::Strain, Plane::Stress] {
        let mut buf = Vec::new();
        write_inp(&mesh, plane, &mut buf).unwrap();
        let text = String::from_utf8(buf).unwrap();
        let back = parse_inp(&text, "w.inp").unwrap();
        assert_eq!(back.mesh, mesh);
        assert_eq!(back.plane, Some(plane));
        assert!(back.warnings.is_empty(), "{:?}", back.warnings);
    }
    let path = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("io_inp_round_trip.inp");
    write_inp_file(&path, &mesh, Plane::Strain).unwrap();
    assert_eq!(read_inp(&path).unwrap().mesh, mesh);
}

// Setup: sets with more than 16 members. Expected: at most 16 labels per data line; read back,
// the set's nodes (used by no element) are ignored.
#[test]
fn writer_puts_16_labels_per_line() {
    let mut mesh = sample_mesh();
    let n0 = mesh.nodes.len();
    for k in 0..40 {
        mesh.nodes.push([k as f64, 50.0]);
        mesh.node_labels.push(5000 + k);
    }
    mesh.node_sets.insert("Many".into(), (n0..n0 + 40).collect());
    let mut buf = Vec::new();
    write_inp(&mesh, Plane::Strain, &mut buf).unwrap();
    let text = String::from_utf8(buf).unwrap();
    let after: Vec<&str> = text.lines().skip_while(|l| *l != "*Nset, nset=Many").skip(1).take(3).collect();
    let counts: Vec<usize> = after.iter().map(|l| l.split(',').count()).collect();
    assert_eq!(counts, vec![16, 16, 8]);
    // The 40 nodes are used by no element: reading ignores them (and the set left empty).
    let mut expected = mesh.clone();
    let (removed, emptied) = expected.remove_unused_nodes();
    assert_eq!((removed.len(), emptied), (40, vec!["Many".to_string()]));
    assert_eq!(parse_inp(&text, "w.inp").unwrap().mesh, expected);
}

#[test]
fn missing_file_names_the_path() {
    let e = read_inp(std::path::Path::new("/nonexistent/dir/x.inp")).unwrap_err().to_string();
    assert_has(&e, &["/nonexistent/dir/x.inp"]);
}

// Robustness: every prefix of a valid file, and the file with each line deleted or
// duplicated, must give Ok or Err — never a panic.
#[test]
fn malformed_variants_never_panic() {
    let mut buf = Vec::new();
    write_inp(&sample_mesh(), Plane::Strain, &mut buf).unwrap();
    let full = String::from_utf8(buf).unwrap();
    for cut in (0..full.len()).filter(|&k| full.is_char_boundary(k)) {
        let _ = parse_inp(&full[..cut], "p.inp");
    }
    let lines: Vec<&str> = full.lines().collect();
    for k in 0..lines.len() {
        let mut dropped = lines.clone();
        dropped.remove(k);
        let _ = parse_inp(&dropped.join("\n"), "p.inp");
        let mut doubled = lines.clone();
        doubled.insert(k, lines[k]);
        let _ = parse_inp(&doubled.join("\n"), "p.inp");
        let mut garbled = lines.clone();
        let g = format!("{}\u{e9},,=\"*", lines[k]);
        garbled[k] = &g;
        let _ = parse_inp(&garbled.join("\n"), "p.inp");
    }
}
