//! Regression tests for reader bugs found by the fuzzers in `fuzz/`: each
//! feeds the offending input and asserts the fixed behaviour — a located error message
//! (`file:line: …`) or, where the input is valid, the right mesh — within a time bound.
use multifrac::io::{parse_inp, parse_msh, parse_vtu, MeshFile};
use multifrac::mesh::MeshError;

/// A unit square of two triangles, nodes 1–4 (lines 1–7).
const SQUARE: &str = "*Node\n1, 0, 0\n2, 1, 0\n3, 1, 1\n4, 0, 1\n*Element, type=CPE3, elset=All\n1, 1, 2, 3\n2, 1, 3, 4\n";

fn error_of(r: Result<MeshFile, MeshError>) -> String {
    match r {
        Ok(m) => panic!("expected an error, got {} cells", m.mesh.num_cells()),
        Err(e) => e.to_string(),
    }
}

fn assert_has(message: &str, parts: &[&str]) {
    for p in parts {
        assert!(message.contains(p), "message {message:?} lacks {p:?}");
    }
}

// Source: fuzz_msh, artifact panic at core num (`attempt to negate with overflow`): a physical
// tag of -2^63 in $Entities made `p.abs()` overflow (a panic with overflow checks, a wrapped
// tag without). Setup: tests/data/gmsh_square.msh with the surface's physical tag 2 replaced by
// -9223372036854775808. Expected: read, the cells in element set `physical_9223372036854775808`
// (the sign is ignored, as for other negative tags).
#[test]
fn msh_physical_tag_i64_min_is_read_not_panicking() {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/gmsh_square.msh")).unwrap();
    let line = "1 0 0 0 1 1 0 1 2 4 1 2 3 4";
    assert!(text.contains(line));
    let text = text.replace(line, "1 0 0 0 1 1 0 1 -9223372036854775808 4 1 2 3 4");
    let mf = parse_msh(&text, "square.msh").unwrap();
    assert_eq!(mf.mesh.element_sets["physical_9223372036854775808"], (0..mf.mesh.num_cells()).collect::<Vec<_>>());
}

// Source: fuzz_msh / fuzz_vtu round-trip check, artifact panic at msh.rs (`attempt to add with
// overflow`): write_msh numbered the node-set point elements after the largest cell label, so a
// cell label near u64::MAX (valid in every reader) overflowed. Setup: a square whose cells are
// labelled u64::MAX - 1 and u64::MAX, with a node set. Expected: the .msh round trip gives the
// identical mesh (point elements take unused tags 1, 2, …; they are not read back as cells).
#[test]
fn msh_writer_handles_cell_labels_near_u64_max() {
    let text = format!("{SQUARE}*Nset, nset=Left\n1, 4\n").replace("\n1, 1, 2, 3\n2, 1, 3, 4\n", &format!("\n{}, 1, 2, 3\n{}, 1, 3, 4\n", u64::MAX - 1, u64::MAX));
    let mesh = parse_inp(&text, "big.inp").unwrap().mesh;
    assert_eq!(mesh.cell_labels, vec![u64::MAX - 1, u64::MAX]);
    let mut buf = Vec::new();
    multifrac::io::write_msh(&mesh, &mut buf).unwrap();
    let back = parse_msh(std::str::from_utf8(&buf).unwrap(), "big.msh").unwrap();
    assert_eq!(back.mesh, mesh);
}

// Source: review of the .inp set reader while writing fuzz_inp (the fuzzer's coverage-free
// mutations did not build the input in its runs): naming a set inside its own definition
// copied the set into itself, so `A, A, …` (64 names) doubled it 64 times — memory exhaustion
// from a 300-byte file. Setup: SQUARE, set A = {1} then 64 self-references and a chain B = A, A.
// Expected: read in well under 1 s, A = {node 1}, B = A (entries are kept once each).
#[test]
fn inp_self_referencing_set_does_not_blow_up() {
    let names = vec!["A"; 64].join(", ");
    let text = format!("{SQUARE}*Nset, nset=A\n1\n{names}\n*Nset, nset=B\nA, A, {names}\n");
    let mf = parse_inp(&text, "sets.inp").unwrap();
    assert_eq!(mf.mesh.node_sets["A"], vec![0]);
    assert_eq!(mf.mesh.node_sets["B"], vec![0]);
}

// Source: fuzz_inp invariant "triangle area not finite and positive" (finite coordinates near
// 1e308 whose area products overflow: inf − inf = NaN passed the zero-area test, because every
// comparison with NaN is false, and the mesh was accepted). Setup: one triangle (0,0),
// (1e308,1e308), (1e308,2e307) on line 7. Expected: rejected at t.inp:7 naming triangle 1 and
// the overflow.
#[test]
fn inp_triangle_whose_area_overflows_is_rejected_at_its_line() {
    let text = "*Node\n1, 0, 0\n2, 1e308, 1e308\n3, 1e308, 2e307\n*Element, type=CPE3\n\n1, 1, 2, 3\n";
    let e = error_of(parse_inp(text, "t.inp"));
    assert_has(&e, &["t.inp:7", "triangle 1", "overflow", "expected"]);
}

// Source: review of the XML reader behind parse_vtu (element trees are dropped recursively):
// 200 000 nested elements, 1.4 MB, overflowed the stack of a 2 MiB test thread (abort, not an
// error). Setup: `<VTKFile>` then 200 000 nested `<a>` closed again. Expected: rejected with a
// located message naming the nesting depth, without a crash.
#[test]
fn vtu_deeply_nested_xml_is_rejected_not_crashing() {
    let depth = 200_000;
    let text = format!("<VTKFile type=\"UnstructuredGrid\">\n{}{}</VTKFile>\n", "<a>".repeat(depth), "</a>".repeat(depth));
    let e = error_of(parse_vtu(&text, "deep.vtu"));
    assert_has(&e, &["deep.vtu:2", "nested", "expected"]);
}

// Source: review of parse_vtu while writing fuzz_vtu: `NumberOfPoints * 3` overflowed for
// counts above u64::MAX / 3 (a panic with overflow checks; without them the product wraps, here
// to 2). Setup: a one-triangle .vtu with NumberOfPoints =
// 6148914691236517206 on line 3. Expected: rejected at bad.vtu:3 naming NumberOfPoints.
#[test]
fn vtu_point_count_overflow_is_rejected_at_its_line() {
    let text = "<VTKFile type=\"UnstructuredGrid\">\n<UnstructuredGrid>\n<Piece NumberOfPoints=\"6148914691236517206\" NumberOfCells=\"1\">\n<Points><DataArray format=\"ascii\">0 0 0</DataArray></Points>\n</Piece>\n</UnstructuredGrid>\n</VTKFile>\n";
    let e = error_of(parse_vtu(text, "bad.vtu"));
    assert_has(&e, &["bad.vtu:3", "NumberOfPoints=6148914691236517206", "expected"]);
}
