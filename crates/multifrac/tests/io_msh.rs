//! Gmsh `.msh` 4.1 ASCII reader and writer: a Gmsh-style fixture, round trips, errors with
//! file:line and label, no panics on malformed input. Gmsh 2.2 ASCII reader: the same mesh as
//! the 4.1 twin.
mod common_io;
use std::path::Path;

use multifrac::io::{parse_msh, read_mesh, read_msh, write_mesh, write_msh, Warning};
use multifrac::mesh::{Cell, Mesh};
use multifrac::voigt::Plane;

fn fixture() -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/gmsh_square.msh")).unwrap()
}

fn assert_has(message: &str, parts: &[&str]) {
    for p in parts {
        assert!(message.contains(p), "message {message:?} lacks {p:?}");
    }
}

fn error(text: &str) -> String {
    match parse_msh(text, "t.msh") {
        Ok(m) => panic!("expected an error, got {} cells", m.mesh.num_cells()),
        Err(e) => e.to_string(),
    }
}

// Source: Gmsh 4.1 format reference (entities, node blocks per entity, point/line/triangle
// elements) and meshio 5.3.5, which reads this fixture as 6 points, 1 vertex, 2 lines,
// 5 triangles with sets Corner, Left, Domain. Setup: unit square, centre node, a mid-node on
// the left curve. Expected: nodes in file order with their tags, 5 triangles, Domain = all
// cells, Left = the nodes of the two line elements, Corner = the point element's node.
#[test]
fn reads_gmsh_style_file() {
    let read = read_msh(&Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/gmsh_square.msh")).unwrap();
    let m = &read.mesh;
    assert_eq!(m.node_labels, vec![1, 2, 3, 4, 6, 5]);
    assert_eq!(m.nodes[4], [0.0, 0.5]);
    assert_eq!(m.cell_labels, vec![4, 5, 6, 7, 8]);
    assert_eq!(m.cells[0], Cell::Tri3([0, 1, 5]));
    assert_eq!(m.element_set("Domain"), Some(&[0, 1, 2, 3, 4][..]));
    assert_eq!(m.node_set("Left"), Some(&[0, 3, 4][..]));
    assert_eq!(m.node_set("Corner"), Some(&[0][..]));
    assert_eq!(read.plane, None);
    assert!(read.warnings.is_empty());
}

fn sample_mesh() -> Mesh {
    let mut m = common_io::sample_mesh(12345.678);
    m.node_sets.insert("Left".into(), vec![0, 3]);
    m.node_sets.insert("Top Row".into(), vec![4]);
    m.element_sets.insert("All".into(), vec![0, 1, 2, 3]);
    m
}

// Source: round trips preserve the mesh. Setup: non-contiguous labels, interleaved triangle/cohesive
// cells, overlapping element sets, overlapping node sets, a name with a space, a node in no
// set. Expected: read(write(mesh)) == mesh exactly; the fixture also survives read → write →
// read unchanged.
#[test]
fn round_trip_preserves_everything() {
    let mesh = sample_mesh();
    let mut buf = Vec::new();
    write_msh(&mesh, &mut buf).unwrap();
    let back = parse_msh(&String::from_utf8(buf).unwrap(), "w.msh").unwrap();
    assert_eq!(back.mesh, mesh);
    let first = parse_msh(&fixture(), "f.msh").unwrap().mesh;
    let mut buf = Vec::new();
    write_msh(&first, &mut buf).unwrap();
    assert_eq!(parse_msh(&String::from_utf8(buf).unwrap(), "w.msh").unwrap().mesh, first);
    let path = Path::new(env!("CARGO_TARGET_TMPDIR")).join("io_msh_round_trip.MSH");
    write_mesh(&path, &mesh, Plane::Strain).unwrap();
    assert_eq!(read_mesh(&path).unwrap().mesh, mesh);
}

/// The fixture with `from` replaced by `to` (which must occur exactly once).
fn edited(from: &str, to: &str) -> String {
    let f = fixture();
    assert_eq!(f.matches(from).count(), 1, "{from:?}");
    f.replace(from, to)
}

// Source: docs/method.md §1 (triangles counter-clockwise). Setup: triangle 5 (line 52) written clockwise as 2 5 3.
// Expected: reoriented, warning names t.msh:48 and triangle 5.
#[test]
fn clockwise_triangle_is_reoriented_with_warning() {
    let read = parse_msh(&edited("\n5 2 3 5\n", "\n5 2 5 3\n"), "t.msh").unwrap();
    assert_eq!(read.warnings.len(), 1);
    assert!(matches!(read.warnings[0], Warning::Clockwise { label: 5, reoriented: true, .. }));
    assert_has(&read.warnings[0].to_string(), &["t.msh:52", "triangle 5"]);
    assert!(
        read.mesh.signed_area(match read.mesh.cells[1] {
            Cell::Tri3(t) => t,
            Cell::Cohesive4(_) => unreachable!(),
        }) > 0.0
    );
}

// Validation and format errors: each names file:line, the label or token, and what was expected.
#[test]
fn errors_name_line_label_and_expectation() {
    // Triangle 6 (line 53) made collinear: nodes 3, 5 and 1 lie on the diagonal.
    assert_has(&error(&edited("\n6 3 4 5\n", "\n6 3 5 1\n")), &["t.msh:53", "triangle 6", "zero area", "expected"]);
    assert_has(&error(&edited("\n7 4 6 5\n", "\n7 4 6 9\n")), &["t.msh:54", "element 7", "undefined node 9", "expected"]);
    // Node 6 relabelled 2: duplicate of the node on line 28.
    assert_has(&error(&edited("\n1 4 0 1\n6\n", "\n1 4 0 1\n2\n")), &["t.msh:37", "node label 2", "first at t.msh:28", "expected unique"]);
    assert_has(&error(&edited("\n8 6 1 5\n", "\n4 6 1 5\n")), &["t.msh:55", "element label 4", "first at t.msh:51", "expected unique"]);
    // A line element on the Left curve naming an undefined node.
    assert_has(&error(&edited("\n3 6 1\n", "\n3 6 99\n")), &["t.msh:49", "node set 'Left'", "node 99", "expected"]);
    assert_has(&error(&edited("4.1 0 8", "3.0 0 8")), &["t.msh:2", "version 3.0", "expected version 4.1 or 2.2"]);
    assert_has(&error(&edited("4.1 0 8", "4.1 1 8")), &["t.msh:2", "file type 1", "ASCII"]);
    assert_has(&error(&edited("\n2 1 2 5\n", "\n2 1 4 5\n")), &["t.msh:50", "element type 4", "expected 1 (line), 2 (triangle)"]);
    assert_has(&error(&edited("\n0.5 0.5 0\n", "\n0.5 x 0\n")), &["t.msh:41", "'x' as y coordinate", "expected a finite number"]);
    assert_has(&error(&edited("\n0.5 0.5 0\n", "\n0.5 0.5 3\n")), &["t.msh:41", "node 5 has z = 3", "expected a 2D mesh"]);
    assert_has(&error(&edited("3 8 1 8", "4 8 1 8")), &["t.msh:56", "section ends before", "entity dimension"]);
    assert_has(&error(&edited("2 1 2 5", "2 1 2 50")), &["t.msh:50", "number of elements in block 50", "expected"]);
    assert_has(&error(&edited("$EndNodes\n", "")), &["t.msh:22", "$Nodes without end", "expected $EndNodes"]);
    assert_has(&error(&edited("$MeshFormat\n4.1 0 8\n$EndMeshFormat\n", "")), &["t.msh:1", "no $MeshFormat", "expected"]);
    assert_has(&error("garbage\n"), &["t.msh:1", "'garbage' outside a section", "expected a section start"]);
    assert_has(&error("$MeshFormat\n4.1 0 8\n$EndMeshFormat\n"), &["t.msh:1", "no $Nodes", "expected $Nodes"]);
    assert_has(&error(&edited("2 \"Domain\"", "2 Domain")), &["t.msh:8", "physical name row", "expected dim tag \"name\""]);
}

// Source: COH2D4 convention. Setup: a quad (type 3) whose nodes 1↔4 are 1e-3 apart on a face of
// length 1. Expected: pair-mismatch error naming the line and label 9.
#[test]
fn cohesive_quad_pairs_are_checked() {
    let text = "$MeshFormat\n4.1 0 8\n$EndMeshFormat\n$Nodes\n1 4 1 4\n2 1 0 4\n1\n2\n3\n4\n0 0 0\n1 0 0\n1 0 0\n0 0.001 0\n$EndNodes\n$Elements\n1 1 9 9\n2 1 3 1\n9 1 2 3 4\n$EndElements\n";
    assert_has(&error(text), &["t.msh:19", "cohesive element 9", "nodes 1 and 4", "expected coincident"]);
    let ok = parse_msh(&text.replace("0 0.001 0", "0 0 0"), "t.msh").unwrap();
    assert_eq!(ok.mesh.cells, vec![Cell::Cohesive4([0, 1, 2, 3])]);
}

// Robustness: every prefix of the fixture and of a written file, and each line deleted or
// garbled, gives Ok or Err — never a panic, never a huge allocation.
#[test]
fn malformed_variants_never_panic() {
    let mut buf = Vec::new();
    write_msh(&sample_mesh(), &mut buf).unwrap();
    for full in [fixture(), String::from_utf8(buf).unwrap()] {
        for cut in 0..full.len() {
            let _ = parse_msh(&full[..cut], "p.msh");
        }
        let lines: Vec<&str> = full.lines().collect();
        for k in 0..lines.len() {
            let mut dropped = lines.clone();
            dropped.remove(k);
            let _ = parse_msh(&dropped.join("\n"), "p.msh");
            let mut garbled = lines.clone();
            let g = format!("{} 99999999999999999999 -1 \"", lines[k]);
            garbled[k] = &g;
            let _ = parse_msh(&garbled.join("\n"), "p.msh");
        }
    }
}

/// The Gmsh 2.2 ASCII text of `mesh`, written here independently of the library: nodes as
/// `label x y 0`; every cell once (its label, physical tag = its first element set, or no tags),
/// then — Gmsh's way of writing an element in several physical groups — one copy per further
/// set, either right after it (`interleaved`, every element then renumbered 1, 2, … in file
/// order, as Gmsh does) or at the end with tags after the largest label; each node-set member
/// as a point element (type 15). Physical tags: element sets 1.., node sets after them.
fn gmsh22(mesh: &Mesh, interleaved: bool) -> String {
    let mut out = String::from("$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$PhysicalNames\n");
    let e_names: Vec<&String> = mesh.element_sets.keys().collect();
    let n_names: Vec<&String> = mesh.node_sets.keys().collect();
    out += &format!("{}\n", e_names.len() + n_names.len());
    for (k, n) in e_names.iter().enumerate() {
        out += &format!("2 {} \"{n}\"\n", k + 1);
    }
    for (k, n) in n_names.iter().enumerate() {
        out += &format!("0 {} \"{n}\"\n", e_names.len() + k + 1);
    }
    out += &format!("$EndPhysicalNames\n$Nodes\n{}\n", mesh.num_nodes());
    for (l, p) in mesh.node_labels.iter().zip(&mesh.nodes) {
        out += &format!("{l} {:?} {:?} 0\n", p[0], p[1]);
    }
    out += "$EndNodes\n";
    // (tag, type, physical, node labels)
    let mut rows: Vec<(u64, u8, usize, Vec<u64>)> = Vec::new();
    let mut later = Vec::new();
    for (i, cell) in mesh.cells.iter().enumerate() {
        let ty = if matches!(cell, Cell::Tri3(_)) { 2 } else { 3 };
        let nodes: Vec<u64> = cell.nodes().iter().map(|&n| mesh.node_labels[n]).collect();
        let groups: Vec<usize> = e_names.iter().enumerate().filter(|(_, n)| mesh.element_sets[**n].contains(&i)).map(|(k, _)| k + 1).collect();
        rows.push((mesh.cell_labels[i], ty, groups.first().copied().unwrap_or(0), nodes.clone()));
        for &g in groups.iter().skip(1) {
            if interleaved {
                rows.push((0, ty, g, nodes.clone()));
            } else {
                later.push((0, ty, g, nodes.clone()));
            }
        }
    }
    rows.extend(later);
    for (k, name) in n_names.iter().enumerate() {
        for &n in &mesh.node_sets[*name] {
            rows.push((0, 15, e_names.len() + k + 1, vec![mesh.node_labels[n]]));
        }
    }
    let mut next = mesh.cell_labels.iter().max().copied().unwrap_or(0);
    out += &format!("$Elements\n{}\n", rows.len());
    for (k, (tag, ty, phys, nodes)) in rows.iter().enumerate() {
        let tag = if interleaved {
            k as u64 + 1
        } else if *tag == 0 {
            next += 1;
            next
        } else {
            *tag
        };
        let tags = if *phys == 0 { "0".to_string() } else { format!("2 {phys} {}", phys + 100) };
        let nodes: Vec<String> = nodes.iter().map(u64::to_string).collect();
        out += &format!("{tag} {ty} {tags} {}\n", nodes.join(" "));
    }
    out + "$EndElements\n"
}

// Source: the Gmsh 2.2 format (elements `tag type ntags physical elementary nodes`, one copy of
// an element per physical group it is in) and its 4.1 twin written by `write_msh`. Setup: the
// sample mesh (non-contiguous labels, a cohesive quad, a cell in two element sets, overlapping
// node sets, a cell in no set) written as 2.2 with the copies at the end. Expected: exactly
// the mesh the 4.1 twin gives (and the original): nodes, labels, cells in order, every set.
// With the copies interleaved and every element renumbered (Gmsh's numbering), the same mesh
// except the cell labels, which are the 2.2 file's first copies (1, 4, 6, 7).
#[test]
fn gmsh22_reads_as_its_41_twin() {
    let mut mesh = sample_mesh();
    mesh.element_sets.insert("Band".into(), vec![0, 3]);
    mesh.element_sets.get_mut("Phase1").unwrap().retain(|&c| c != 2);
    let mut buf = Vec::new();
    write_msh(&mesh, &mut buf).unwrap();
    let twin = parse_msh(std::str::from_utf8(&buf).unwrap(), "t41.msh").unwrap().mesh;
    let read = parse_msh(&gmsh22(&mesh, false), "t22.msh").unwrap();
    assert_eq!(read.mesh, twin);
    assert_eq!(read.mesh, mesh);
    assert!(read.warnings.is_empty(), "{:?}", read.warnings);
    let renumbered = parse_msh(&gmsh22(&mesh, true), "t22.msh").unwrap().mesh;
    // Rows: cell 0 (sets All, Band, Phase1: tag 1, copies 2, 3), cell 1 (All, Cohesive: 4, 5),
    // cell 2 (All: 6), cell 3 (All, Band, Phase1: 7, 8, 9).
    assert_eq!(renumbered.cell_labels, vec![1, 4, 6, 7]);
    assert_eq!(Mesh { cell_labels: twin.cell_labels.clone(), ..renumbered }, twin);
    // Through the file reader, by extension, as every command reads meshes.
    let path = Path::new(env!("CARGO_TARGET_TMPDIR")).join("io_msh_twin22.msh");
    std::fs::write(&path, gmsh22(&mesh, false)).unwrap();
    assert_eq!(read_mesh(&path).unwrap().mesh, twin);
}

// Errors of the 2.2 reader name file:line and what was expected; a binary 4.1 file is refused
// with the way to save it as ASCII; malformed variants never panic.
#[test]
fn gmsh22_errors_and_binary() {
    let text = gmsh22(&sample_mesh(), false);
    let lines: Vec<&str> = text.lines().collect();
    let at = |needle: &str| lines.iter().position(|l| l.starts_with(needle)).unwrap() + 1;
    // Element 40 (a triangle) names node 9999.
    let bad_node = text.replacen(" 3 77 900\n", " 3 77 9999\n", 1);
    assert_has(&error(&bad_node), &[&format!("t.msh:{}", at("40 2")), "element 40", "undefined node 9999"]);
    let bad_type = text.replacen("\n40 2 ", "\n40 9 ", 1);
    assert_has(&error(&bad_type), &[&format!("t.msh:{}", at("40 2")), "element type 9", "expected 1 (line)"]);
    // Element 2 (the cohesive one) relabelled 40: a duplicate label, not a copy.
    let dup = text.replacen("\n2 3 2 1 101 ", "\n40 3 2 1 101 ", 1);
    assert_has(&error(&dup), &["element label 40", "expected unique"]);
    let bad_z = text.replacen("\n5 1.0 0.0 0\n", "\n5 1.0 0.0 2\n", 1);
    assert_has(&error(&bad_z), &[&format!("t.msh:{}", at("5 1.0")), "node 5 has z = 2"]);
    // A binary 4.1 file is refused, naming the way to save it as ASCII.
    let path = Path::new(env!("CARGO_TARGET_TMPDIR")).join("io_msh_binary41.msh");
    let mut bin = b"$MeshFormat\n4.1 1 8\n".to_vec();
    bin.extend_from_slice(&1i32.to_le_bytes());
    bin.extend_from_slice(b"\n$EndMeshFormat\n$Nodes\n1\n");
    bin.extend_from_slice(&[0xff, 0xfe, 0x00, 0x80]);
    std::fs::write(&path, &bin).unwrap();
    let e = read_msh(&path).unwrap_err().to_string();
    assert_has(&e, &["io_msh_binary41.msh:2", "file type 1", "ASCII", "Mesh.Binary = 0"]);
    for cut in 0..text.len() {
        let _ = parse_msh(&text[..cut], "p.msh");
    }
    for k in 0..lines.len() {
        let mut garbled = lines.clone();
        let g = format!("{} 99999999999999999999 -1 \"", lines[k]);
        garbled[k] = &g;
        let _ = parse_msh(&garbled.join("\n"), "p.msh");
    }
}

/// The Gmsh 2.2 *binary* form of the ASCII 2.2 text `ascii` (as `gmsh22` writes it): the same
/// sections, `2.2 1 8` and the check value 1, nodes as `i32 tag, 3 × f64`, elements in blocks of
/// consecutive rows with the same type and tag count (`i32 type, count, ntags`, then per element
/// `i32` tag, tags, nodes), little-endian.
fn binary22(ascii: &str) -> Vec<u8> {
    let mut out = Vec::new();
    let mut lines = ascii.lines();
    while let Some(line) = lines.next() {
        match line {
            "2.2 0 8" => {
                out.extend_from_slice(b"2.2 1 8\n");
                out.extend_from_slice(&1i32.to_le_bytes());
                out.push(b'\n');
            }
            "$Nodes" | "$Elements" => {
                out.extend_from_slice(format!("{line}\n").as_bytes());
                let n: usize = lines.next().unwrap().parse().unwrap();
                out.extend_from_slice(format!("{n}\n").as_bytes());
                let rows: Vec<Vec<&str>> = (0..n).map(|_| lines.next().unwrap().split(' ').collect()).collect();
                if line == "$Nodes" {
                    for r in &rows {
                        out.extend_from_slice(&r[0].parse::<i32>().unwrap().to_le_bytes());
                        for v in &r[1..4] {
                            out.extend_from_slice(&v.parse::<f64>().unwrap().to_le_bytes());
                        }
                    }
                } else {
                    let mut k = 0;
                    while k < rows.len() {
                        let key = (rows[k][1], rows[k][2]);
                        let m = rows[k..].iter().take_while(|r| (r[1], r[2]) == key).count();
                        for v in [key.0.parse::<i32>().unwrap(), m as i32, key.1.parse::<i32>().unwrap()] {
                            out.extend_from_slice(&v.to_le_bytes());
                        }
                        for r in &rows[k..k + m] {
                            // Row: tag type ntags tags… nodes…; type and ntags are the block's.
                            for v in std::iter::once(r[0]).chain(r[3..].iter().copied()) {
                                out.extend_from_slice(&v.parse::<i32>().unwrap().to_le_bytes());
                            }
                        }
                        k += m;
                    }
                }
                out.push(b'\n');
            }
            _ => out.extend_from_slice(format!("{line}\n").as_bytes()),
        }
    }
    out
}

// Source: the Gmsh 2.2 binary format (as Gmsh documents it: ASCII section headers and counts,
// little-endian i32 tags and f64 coordinates, element blocks of one type and tag count).
// Setup: the sample mesh's 2.2 text (copies of multi-set cells at the end) turned into binary
// here. Expected: read_msh gives exactly the mesh of the ASCII text (and of the 4.1 twin); a
// file whose check value is big-endian (16777216), and every prefix of the file, give errors or
// meshes, never a panic.
#[test]
fn gmsh22_binary_reads_as_its_ascii_twin() {
    let mesh = sample_mesh();
    let ascii = gmsh22(&mesh, false);
    let bin = binary22(&ascii);
    let path = Path::new(env!("CARGO_TARGET_TMPDIR")).join("io_msh_binary22_twin.msh");
    std::fs::write(&path, &bin).unwrap();
    let read = read_msh(&path).unwrap();
    assert_eq!(read.mesh, parse_msh(&ascii, "t22.msh").unwrap().mesh);
    assert_eq!(read.mesh, mesh);
    let mut big = bin.clone();
    let at = big.windows(8).position(|w| w == b"2.2 1 8\n").unwrap() + 8;
    big[at..at + 4].copy_from_slice(&1i32.to_be_bytes());
    std::fs::write(&path, &big).unwrap();
    assert_has(&read_msh(&path).unwrap_err().to_string(), &["endianness check value 16777216", "little-endian"]);
    for cut in (0..bin.len()).step_by(3) {
        std::fs::write(&path, &bin[..cut]).unwrap();
        let _ = read_msh(&path);
    }
}
