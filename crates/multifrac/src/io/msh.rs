//! Gmsh `.msh` 4.1 ASCII (read and written) and 2.2 ASCII (read).
//!
//! Mapping (chosen so that every mesh round-trips):
//! - node tags = node labels, element tags of triangles (type 2) and quads (type 3) = cell
//!   labels; a quad is a COH2D4 cohesive element with the same node order;
//! - element set = physical group of dimension 2: cells are grouped into one surface entity per
//!   combination of sets they belong to, and the entity carries those physical tags;
//! - node set = physical group of dimension 0, carried by point elements (type 15), one per
//!   node, on one point entity per combination of node sets. Their element tags continue after
//!   the largest cell label and are not kept on reading.
//! - On reading, dimension-1 physical groups (line elements, type 1, as Gmsh writes boundary
//!   curves) also become node sets: the nodes of their lines. Groups without a name are called
//!   `physical_<tag>`.
//! - Gmsh 2.2 (also 2.0, 2.1) ASCII is read to the same mesh as the 4.1 file of the same model:
//!   each element's first tag is its physical group; the copies Gmsh writes of an element in
//!   several groups become one cell in each of them.
//! - Gmsh 2.2 binary (file type 1, little-endian) is read through its ASCII form; binary 4.1 is
//!   refused with a message saying how to save it as ASCII.
use std::collections::{BTreeMap, HashMap};
use std::io::Write;
use std::path::Path;

use super::{check_for_writing, write_file, writer_error, MeshFile, SourceMap};
use crate::mesh::{Cell, Mesh, MeshError};

/// Reads a Gmsh 4.1 or 2.2 ASCII file.
pub fn read_msh(path: &Path) -> Result<MeshFile, MeshError> {
    let bytes = std::fs::read(path).map_err(super::io_error(path))?;
    let name = path.display().to_string();
    if let Some(text) = binary22_as_ascii(&bytes, &name)? {
        return parse_msh(&text, &format!("{name} (binary 2.2; lines of its ASCII form)"));
    }
    match String::from_utf8(bytes) {
        Ok(text) => parse_msh(&text, &name),
        Err(e) => {
            // A binary file of another version: its ASCII header says so; parse that for the
            // error it gives.
            let bytes = e.into_bytes();
            let head = bytes.iter().position(|&b| b == b'\n').and_then(|a| bytes[a + 1..].iter().position(|&b| b == b'\n').map(|b| a + 1 + b)).unwrap_or(0);
            match std::str::from_utf8(&bytes[..head]) {
                Ok(h) if h.trim_start().starts_with("$MeshFormat") => parse_msh(&format!("{h}\n$EndMeshFormat\n"), &name),
                _ => Err(MeshError::Invalid { at: super::Location::whole(&name), found: "a file that is not UTF-8 text".into(), expected: "a Gmsh 4.1 or 2.2 ASCII file".into() }),
            }
        }
    }
}

/// A Gmsh 2.2 *binary* file (`$MeshFormat` `2.2 1 8`, little-endian) rewritten as its ASCII
/// form, which [`parse_msh`] then reads (so both give the same mesh and checks); `None` when the
/// file is not binary 2.x. `$Nodes` holds `tag:i32 x y z:f64` per node, `$Elements` blocks of
/// `type num ntags:i32` then per element `tag:i32`, `ntags × i32`, the nodes (`i32` each).
fn binary22_as_ascii(bytes: &[u8], name: &str) -> Result<Option<String>, MeshError> {
    let bad = |found: String, expected: &str| MeshError::Invalid { at: super::Location::whole(name), found, expected: expected.to_string() };
    let mut r = ByteReader { bytes, pos: 0 };
    if r.line() != Some("$MeshFormat") {
        return Ok(None);
    }
    let Some(format) = r.line() else { return Ok(None) };
    let f: Vec<&str> = format.split_whitespace().collect();
    if !(f.len() == 3 && f[0].starts_with("2") && f[1] == "1") {
        return Ok(None);
    }
    if f[2] != "8" {
        return Err(bad(format!("binary data size {}", f[2]), "8 (doubles)"));
    }
    match r.i32() {
        Some(1) => {}
        Some(v) => return Err(bad(format!("endianness check value {v}"), "1 (a little-endian file)")),
        None => return Err(bad("a file that ends in $MeshFormat".into(), "the binary check value 1")),
    }
    let mut out = format!("$MeshFormat\n{} 0 8\n", f[0]);
    let truncated = |section: &str| bad(format!("binary ${section} data cut short"), &format!("the counts of ${section} matching its data"));
    while let Some(line) = r.line() {
        if line.is_empty() {
            continue;
        }
        out.push_str(line);
        out.push('\n');
        match line {
            "$Nodes" => {
                let n = r.count().ok_or_else(|| truncated("Nodes"))?;
                if n.saturating_mul(28) > r.left() {
                    return Err(truncated("Nodes"));
                }
                out.push_str(&format!("{n}\n"));
                for _ in 0..n {
                    let (tag, x, y, z) = (r.i32(), r.f64(), r.f64(), r.f64());
                    let (Some(tag), Some(x), Some(y), Some(z)) = (tag, x, y, z) else { return Err(truncated("Nodes")) };
                    out.push_str(&format!("{tag} {x:?} {y:?} {z:?}\n"));
                }
            }
            "$Elements" => {
                let n = r.count().ok_or_else(|| truncated("Elements"))?;
                if n.saturating_mul(8) > r.left() {
                    return Err(truncated("Elements"));
                }
                out.push_str(&format!("{n}\n"));
                let mut done = 0usize;
                while done < n {
                    let (ty, m, ntags) = (r.i32(), r.i32(), r.i32());
                    let (Some(ty), Some(m), Some(ntags)) = (ty, m, ntags) else { return Err(truncated("Elements")) };
                    let nodes = match ty {
                        15 => 1,
                        1 => 2,
                        2 => 3,
                        3 => 4,
                        _ => return Err(bad(format!("binary element type {ty}"), "1 (line), 2 (triangle), 3 (quad = COH2D4) or 15 (point)")),
                    };
                    let (Ok(m), Ok(ntags)) = (usize::try_from(m), usize::try_from(ntags)) else {
                        return Err(bad(format!("element block of {m} elements with {ntags} tags"), "non-negative counts"));
                    };
                    if m == 0 || m > n - done || m.saturating_mul(4 * (1 + ntags + nodes)) > r.left() {
                        return Err(truncated("Elements"));
                    }
                    for _ in 0..m {
                        let mut row = vec![];
                        for _ in 0..1 + ntags + nodes {
                            row.push(r.i32().ok_or_else(|| truncated("Elements"))?);
                        }
                        out.push_str(&format!("{} {ty} {ntags}", row[0]));
                        for v in &row[1..] {
                            out.push_str(&format!(" {v}"));
                        }
                        out.push('\n');
                    }
                    done += m;
                }
            }
            _ => {}
        }
    }
    Ok(Some(out))
}

/// Reads a binary Gmsh file: ASCII lines (without their `\n`) and little-endian numbers.
struct ByteReader<'a> {
    bytes: &'a [u8],
    pos: usize,
}

impl<'a> ByteReader<'a> {
    fn left(&self) -> usize {
        self.bytes.len() - self.pos
    }

    /// The next line as text, trimmed; `None` at the end or on bytes that are not UTF-8.
    fn line(&mut self) -> Option<&'a str> {
        if self.pos >= self.bytes.len() {
            return None;
        }
        let rest = &self.bytes[self.pos..];
        let end = rest.iter().position(|&b| b == b'\n').unwrap_or(rest.len());
        self.pos += (end + 1).min(rest.len());
        std::str::from_utf8(&rest[..end]).ok().map(str::trim)
    }

    /// An ASCII count on its own line.
    fn count(&mut self) -> Option<usize> {
        self.line()?.parse().ok()
    }

    fn take<const N: usize>(&mut self) -> Option<[u8; N]> {
        let b = self.bytes.get(self.pos..self.pos + N)?.try_into().ok()?;
        self.pos += N;
        Some(b)
    }

    fn i32(&mut self) -> Option<i32> {
        self.take::<4>().map(i32::from_le_bytes)
    }

    fn f64(&mut self) -> Option<f64> {
        self.take::<8>().map(f64::from_le_bytes)
    }
}

/// Parses Gmsh 4.1 or 2.2 ASCII text; `source_name` is used in messages.
pub fn parse_msh(text: &str, source_name: &str) -> Result<MeshFile, MeshError> {
    let lines: Vec<(usize, &str)> = text.lines().enumerate().map(|(i, l)| (i + 1, l.trim())).collect();
    let map = SourceMap::new(source_name);
    let mut sections: HashMap<String, Section> = HashMap::new();
    let mut pos = 0;
    while pos < lines.len() {
        let (line, head) = lines[pos];
        pos += 1;
        if head.is_empty() {
            continue;
        }
        let Some(name) = head.strip_prefix('$') else {
            return Err(invalid(&map, line, format!("'{}' outside a section", clip(head)), "a section start such as $Nodes"));
        };
        let end_tag = format!("$End{name}");
        let Some(len) = lines[pos..].iter().position(|(_, l)| *l == end_tag) else {
            return Err(invalid(&map, line, format!("section ${name} without end"), &end_tag));
        };
        let body = lines[pos..pos + len].to_vec();
        let end_line = lines[pos + len].0;
        pos += len + 1;
        if sections.insert(name.to_string(), Section { start: line, end_line, body }).is_some() {
            return Err(invalid(&map, line, format!("second ${name} section"), "each section once"));
        }
    }
    let Some(format) = sections.get("MeshFormat") else {
        return Err(invalid(&map, 1, "no $MeshFormat section".into(), "a Gmsh file starting with $MeshFormat"));
    };
    let mut t = format.tokens(&map);
    let version = t.word("version")?;
    let file_type = t.int("file type")?;
    let legacy = matches!(version, "2" | "2.0" | "2.1" | "2.2");
    if (version != "4.1" && !legacy) || file_type != 0 {
        return Err(invalid(
            &map,
            format.start + 1,
            format!("format version {version}, file type {file_type}"),
            "version 4.1 or 2.2, file type 0 (ASCII; binary files: save with Mesh.Binary = 0, e.g. `gmsh in.msh -save -format msh22 -o out.msh`)",
        ));
    }
    let names = match sections.get("PhysicalNames") {
        Some(s) => physical_names(s, &map)?,
        None => HashMap::new(),
    };
    if legacy {
        let Some(nodes) = sections.get("Nodes") else {
            return Err(invalid(&map, 1, "no $Nodes section".into(), "$Nodes"));
        };
        let Some(elements) = sections.get("Elements") else {
            return Err(invalid(&map, 1, "no $Elements section".into(), "$Elements"));
        };
        let mut reader = Reader { map, mesh: Mesh::default(), node_index: HashMap::new(), cell_index: HashMap::new() };
        reader.nodes_v2(nodes)?;
        reader.elements_v2(elements, &names)?;
        let Reader { map, mesh, .. } = reader;
        return map.finish(mesh, Vec::new(), None);
    }
    let entities = match sections.get("Entities") {
        Some(s) => read_entities(s, &map)?,
        None => HashMap::new(),
    };
    let Some(nodes) = sections.get("Nodes") else {
        return Err(invalid(&map, 1, "no $Nodes section".into(), "$Nodes"));
    };
    let Some(elements) = sections.get("Elements") else {
        return Err(invalid(&map, 1, "no $Elements section".into(), "$Elements"));
    };
    let mut reader = Reader { map, mesh: Mesh::default(), node_index: HashMap::new(), cell_index: HashMap::new() };
    reader.nodes(nodes)?;
    reader.elements(elements, &entities, &names)?;
    let Reader { map, mesh, .. } = reader;
    map.finish(mesh, Vec::new(), None)
}

/// Writes `mesh` as Gmsh 4.1 ASCII (see the module notes for the mapping).
pub fn write_msh(mesh: &Mesh, w: &mut impl Write) -> Result<(), MeshError> {
    check_for_writing(mesh)?;
    write_body(mesh, w).map_err(writer_error)
}

/// [`write_msh`] into a new file at `path`.
pub fn write_msh_file(path: &Path, mesh: &Mesh) -> Result<(), MeshError> {
    check_for_writing(mesh)?;
    write_file(path, |w| write_body(mesh, w))
}

fn write_body(mesh: &Mesh, w: &mut impl Write) -> std::io::Result<()> {
    writeln!(w, "$MeshFormat\n4.1 0 8\n$EndMeshFormat")?;
    // Physical tags: element sets 1..=E (dim 2), node sets E+1.. (dim 0).
    let e_count = mesh.element_sets.len();
    let groups: Vec<(usize, &String)> = mesh.element_sets.keys().map(|n| (2, n)).chain(mesh.node_sets.keys().map(|n| (0, n))).collect();
    if !groups.is_empty() {
        writeln!(w, "$PhysicalNames\n{}", groups.len())?;
        for (k, (dim, name)) in groups.iter().enumerate() {
            writeln!(w, "{dim} {} \"{name}\"", k + 1)?;
        }
        writeln!(w, "$EndPhysicalNames")?;
    }
    let cell_tags = memberships(mesh.num_cells(), mesh.element_sets.values(), 1);
    let node_tags = memberships(mesh.num_nodes(), mesh.node_sets.values(), e_count + 1);
    // One surface per set combination (at least one, to hold the nodes); one point entity per
    // non-empty node-set combination.
    let (surface_of, mut surfaces) = entities_of(&cell_tags);
    if surfaces.is_empty() {
        surfaces.push(Vec::new());
    }
    let (point_of, points) = entities_of(&node_tags);
    // Entity tags only for non-empty combinations (nodes in no node set get no point element).
    let mut point_tag = vec![0usize; points.len()];
    let mut point_count = 0;
    for (p, tags) in points.iter().enumerate() {
        if !tags.is_empty() {
            point_count += 1;
            point_tag[p] = point_count;
        }
    }
    let (lo, hi) = bounds(mesh);
    writeln!(w, "$Entities\n{point_count} 0 {} 0", surfaces.len())?;
    let mut first_node = vec![None; points.len()];
    for (i, &p) in point_of.iter().enumerate() {
        first_node[p].get_or_insert(i);
    }
    for (p, tags) in points.iter().enumerate().filter(|(_, t)| !t.is_empty()) {
        let x = first_node[p].map_or([0.0; 2], |i| mesh.nodes[i]);
        writeln!(w, "{} {:?} {:?} 0 {}", point_tag[p], x[0], x[1], tag_list(tags))?;
    }
    for (s, tags) in surfaces.iter().enumerate() {
        writeln!(w, "{} {:?} {:?} 0 {:?} {:?} 0 {} 0", s + 1, lo[0], lo[1], hi[0], hi[1], tag_list(tags))?;
    }
    writeln!(w, "$EndEntities")?;
    let (min_node, max_node) = min_max(&mesh.node_labels);
    writeln!(w, "$Nodes\n{} {} {min_node} {max_node}", usize::from(mesh.num_nodes() > 0), mesh.num_nodes())?;
    if mesh.num_nodes() > 0 {
        writeln!(w, "2 1 0 {}", mesh.num_nodes())?;
        for label in &mesh.node_labels {
            writeln!(w, "{label}")?;
        }
        for p in &mesh.nodes {
            writeln!(w, "{:?} {:?} 0", p[0], p[1])?;
        }
    }
    writeln!(w, "$EndNodes")?;
    // Cell blocks: consecutive runs of equal (surface, type), so the cell order survives.
    let mut blocks: Vec<(usize, u8, Vec<usize>)> = Vec::new();
    for (i, cell) in mesh.cells.iter().enumerate() {
        let ty = match cell {
            Cell::Tri3(_) => 2,
            Cell::Cohesive4(_) => 3,
        };
        match blocks.last_mut() {
            Some((s, t, members)) if *s == surface_of[i] && *t == ty => members.push(i),
            _ => blocks.push((surface_of[i], ty, vec![i])),
        }
    }
    let mut point_blocks: Vec<Vec<usize>> = vec![Vec::new(); points.len()];
    for (i, &p) in point_of.iter().enumerate() {
        if point_tag[p] > 0 {
            point_blocks[p].push(i);
        }
    }
    let point_elements: usize = point_blocks.iter().map(Vec::len).sum();
    let point_tags = point_element_tags(&mesh.cell_labels, point_elements);
    let min_tag = mesh.cell_labels.iter().chain(&point_tags).min().copied().unwrap_or(1);
    let max_tag = mesh.cell_labels.iter().chain(&point_tags).max().copied().unwrap_or(0);
    writeln!(w, "$Elements\n{} {} {min_tag} {max_tag}", blocks.len() + point_count, mesh.num_cells() + point_elements)?;
    for (s, ty, members) in &blocks {
        writeln!(w, "2 {} {ty} {}", s + 1, members.len())?;
        for &i in members {
            write!(w, "{}", mesh.cell_labels[i])?;
            for &n in mesh.cells[i].nodes() {
                write!(w, " {}", mesh.node_labels[n])?;
            }
            writeln!(w)?;
        }
    }
    let mut tags = point_tags.iter();
    for (p, members) in point_blocks.iter().enumerate().filter(|(_, b)| !b.is_empty()) {
        writeln!(w, "0 {} 15 {}", point_tag[p], members.len())?;
        for (&i, tag) in members.iter().zip(&mut tags) {
            writeln!(w, "{tag} {}", mesh.node_labels[i])?;
        }
    }
    writeln!(w, "$EndElements")
}

/// Element tags for `n` point elements: after the largest cell label, or, when that would
/// pass `u64::MAX` (labels are user data), the smallest tags no cell uses.
fn point_element_tags(cell_labels: &[u64], n: usize) -> Vec<u64> {
    let max = cell_labels.iter().copied().max().unwrap_or(0);
    if max.checked_add(n as u64).is_some() {
        return (1..=n as u64).map(|k| max + k).collect();
    }
    let used: std::collections::HashSet<u64> = cell_labels.iter().copied().collect();
    (1..).filter(|t| !used.contains(t)).take(n).collect()
}

/// Physical tags (starting at `first`) of each of `n` items, from the sets' member lists.
fn memberships<'a>(n: usize, sets: impl Iterator<Item = &'a Vec<usize>>, first: usize) -> Vec<Vec<usize>> {
    let mut tags = vec![Vec::new(); n];
    for (k, members) in sets.enumerate() {
        for &i in members {
            tags[i].push(first + k);
        }
    }
    tags
}

/// Entity index of each item (one entity per distinct tag list, in order of first use) and
/// the tag list of each entity.
fn entities_of(tags: &[Vec<usize>]) -> (Vec<usize>, Vec<Vec<usize>>) {
    let mut ids: HashMap<&[usize], usize> = HashMap::new();
    let mut lists = Vec::new();
    let of = tags
        .iter()
        .map(|t| {
            *ids.entry(t.as_slice()).or_insert_with(|| {
                lists.push(t.clone());
                lists.len() - 1
            })
        })
        .collect();
    (of, lists)
}

fn tag_list(tags: &[usize]) -> String {
    let mut s = tags.len().to_string();
    for t in tags {
        s.push_str(&format!(" {t}"));
    }
    s
}

fn bounds(mesh: &Mesh) -> ([f64; 2], [f64; 2]) {
    if mesh.nodes.is_empty() {
        return ([0.0; 2], [0.0; 2]);
    }
    let mut lo = [f64::INFINITY; 2];
    let mut hi = [f64::NEG_INFINITY; 2];
    for p in &mesh.nodes {
        for k in 0..2 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    (lo, hi)
}

fn min_max(labels: &[u64]) -> (u64, u64) {
    (labels.iter().copied().min().unwrap_or(0), labels.iter().copied().max().unwrap_or(0))
}

fn invalid(map: &SourceMap, line: usize, found: String, expected: &str) -> MeshError {
    MeshError::Invalid { at: map.at(line), found, expected: expected.to_string() }
}

fn clip(s: &str) -> String {
    s.chars().take(60).collect()
}

struct Section<'a> {
    start: usize,
    end_line: usize,
    body: Vec<(usize, &'a str)>,
}

impl<'a> Section<'a> {
    fn tokens<'m>(&self, map: &'m SourceMap) -> Tokens<'a, 'm> {
        let toks = self.body.iter().flat_map(|&(line, text)| text.split_whitespace().map(move |t| (line, t))).collect();
        Tokens { toks, pos: 0, end_line: self.end_line, map }
    }
}

/// Whitespace-separated tokens of a section with their lines.
struct Tokens<'a, 'm> {
    toks: Vec<(usize, &'a str)>,
    pos: usize,
    end_line: usize,
    map: &'m SourceMap,
}

impl<'a> Tokens<'a, '_> {
    fn remaining(&self) -> usize {
        self.toks.len() - self.pos
    }

    fn line(&self) -> usize {
        self.toks.get(self.pos.saturating_sub(1)).map_or(self.end_line, |t| t.0)
    }

    fn word(&mut self, what: &str) -> Result<&'a str, MeshError> {
        let Some(&(_, tok)) = self.toks.get(self.pos) else {
            return Err(invalid(self.map, self.end_line, format!("section ends before the {what}"), what));
        };
        self.pos += 1;
        Ok(tok)
    }

    fn int(&mut self, what: &str) -> Result<i64, MeshError> {
        let tok = self.word(what)?;
        tok.parse().map_err(|_| invalid(self.map, self.line(), format!("'{}' as {what}", clip(tok)), "an integer"))
    }

    fn count(&mut self, what: &str) -> Result<usize, MeshError> {
        let tok = self.word(what)?;
        tok.parse().map_err(|_| invalid(self.map, self.line(), format!("'{}' as {what}", clip(tok)), "a non-negative integer"))
    }

    fn tag(&mut self, what: &str) -> Result<u64, MeshError> {
        let tok = self.word(what)?;
        match tok.parse::<u64>() {
            Ok(v) if v > 0 => Ok(v),
            _ => Err(invalid(self.map, self.line(), format!("'{}' as {what}", clip(tok)), "a positive integer tag")),
        }
    }

    fn number(&mut self, what: &str) -> Result<f64, MeshError> {
        let tok = self.word(what)?;
        match tok.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            _ => Err(invalid(self.map, self.line(), format!("'{}' as {what}", clip(tok)), "a finite number")),
        }
    }

    /// A count of items that each take at least `per_item` tokens, checked against what is
    /// left so that a garbage count cannot allocate or loop beyond the file's size.
    fn bounded_count(&mut self, what: &str, per_item: usize) -> Result<usize, MeshError> {
        let n = self.count(what)?;
        if n.saturating_mul(per_item) > self.remaining() {
            return Err(invalid(self.map, self.line(), format!("{what} {n} with only {} values left in the section", self.remaining()), &format!("{what} matching the data")));
        }
        Ok(n)
    }
}

fn physical_names(section: &Section, map: &SourceMap) -> Result<HashMap<(i64, i64), String>, MeshError> {
    let mut names = HashMap::new();
    let mut rows = section.body.iter().filter(|(_, l)| !l.is_empty());
    let Some(&(line, count)) = rows.next() else { return Ok(names) };
    let count: usize = count.parse().map_err(|_| invalid(map, line, format!("'{}' as number of physical names", clip(count)), "a non-negative integer"))?;
    for _ in 0..count {
        let Some(&(line, row)) = rows.next() else {
            return Err(invalid(map, section.end_line, format!("fewer than {count} physical names"), &format!("{count} rows: dim tag \"name\"")));
        };
        let mut parts = row.splitn(3, char::is_whitespace);
        let dim = parts.next().and_then(|d| d.parse::<i64>().ok());
        let tag = parts.next().and_then(|t| t.parse::<i64>().ok());
        let name = parts.next().map(str::trim).and_then(|n| n.strip_prefix('"')).and_then(|n| n.strip_suffix('"'));
        match (dim, tag, name) {
            (Some(d), Some(t), Some(n)) => {
                names.insert((d, t), n.to_string());
            }
            _ => return Err(invalid(map, line, format!("physical name row '{}'", clip(row)), "dim tag \"name\"")),
        }
    }
    Ok(names)
}

fn read_entities(section: &Section, map: &SourceMap) -> Result<HashMap<(i64, i64), Vec<i64>>, MeshError> {
    let mut t = section.tokens(map);
    let mut counts = [0usize; 4];
    for (d, c) in counts.iter_mut().enumerate() {
        *c = t.bounded_count(&format!("number of dimension-{d} entities"), 5)?;
    }
    let mut physicals = HashMap::new();
    for (dim, &count) in counts.iter().enumerate() {
        for _ in 0..count {
            let tag = t.int("entity tag")?;
            for _ in 0..if dim == 0 { 3 } else { 6 } {
                t.number("entity coordinate")?;
            }
            let n = t.bounded_count("number of physical tags", 1)?;
            let tags = (0..n).map(|_| t.int("physical tag")).collect::<Result<Vec<_>, _>>()?;
            if dim > 0 {
                let b = t.bounded_count("number of bounding entities", 1)?;
                for _ in 0..b {
                    t.int("bounding entity tag")?;
                }
            }
            physicals.insert((dim as i64, tag), tags);
        }
    }
    Ok(physicals)
}

/// Element sets being read: name → (line of first member, cell positions).
type ElementSets = BTreeMap<String, (usize, Vec<usize>)>;
/// Node sets being read: name → (line of first member, (node tag, line) of each member).
type NodeSets = BTreeMap<String, (usize, Vec<(u64, usize)>)>;

struct Reader {
    map: SourceMap,
    mesh: Mesh,
    node_index: HashMap<u64, usize>,
    cell_index: HashMap<u64, usize>,
}

impl Reader {
    fn nodes(&mut self, section: &Section) -> Result<(), MeshError> {
        let mut t = section.tokens(&self.map);
        let blocks = t.bounded_count("number of node blocks", 4)?;
        t.count("number of nodes")?;
        t.count("minimum node tag")?;
        t.count("maximum node tag")?;
        let mut new_nodes = Vec::new();
        for _ in 0..blocks {
            let dim = t.count("entity dimension")?;
            t.int("entity tag")?;
            let parametric = t.count("parametric flag")? != 0;
            let n = t.bounded_count("number of nodes in block", 4)?;
            let mut tags = Vec::with_capacity(n);
            for _ in 0..n {
                tags.push((t.tag("node tag")?, t.line()));
            }
            for (tag, tag_line) in tags {
                let x = t.number("x coordinate")?;
                let y = t.number("y coordinate")?;
                let z = t.number("z coordinate")?;
                for _ in 0..if parametric { dim } else { 0 } {
                    t.number("parametric coordinate")?;
                }
                if z != 0.0 {
                    return Err(invalid(&self.map, t.line(), format!("node {tag} has z = {z}"), "a 2D mesh (z = 0)"));
                }
                new_nodes.push((tag, tag_line, [x, y]));
            }
        }
        self.add_nodes(new_nodes)
    }

    /// Adds nodes (tag, line, position) in order; a tag seen before is an error.
    fn add_nodes(&mut self, new_nodes: Vec<(u64, usize, [f64; 2])>) -> Result<(), MeshError> {
        for (tag, line, x) in new_nodes {
            if let Some(&first) = self.node_index.get(&tag) {
                let first = self.map.at(self.map.nodes[first]);
                return Err(MeshError::DuplicateLabel { at: self.map.at(line), kind: "node", label: tag, first });
            }
            self.node_index.insert(tag, self.mesh.nodes.len());
            self.mesh.nodes.push(x);
            self.mesh.node_labels.push(tag);
            self.map.nodes.push(line);
        }
        Ok(())
    }

    fn elements(&mut self, section: &Section, entities: &HashMap<(i64, i64), Vec<i64>>, names: &HashMap<(i64, i64), String>) -> Result<(), MeshError> {
        let map = &self.map;
        let mut t = section.tokens(map);
        let blocks = t.bounded_count("number of element blocks", 4)?;
        t.count("number of elements")?;
        t.count("minimum element tag")?;
        t.count("maximum element tag")?;
        // A physical tag's sign is ignored; `unsigned_abs` because `i64::MIN.abs()` overflows.
        let group_name = |dim: i64, tag: i64| {
            let tag = tag.unsigned_abs();
            i64::try_from(tag).ok().and_then(|t| names.get(&(dim, t))).cloned().unwrap_or_else(|| format!("physical_{tag}"))
        };
        let mut element_sets = ElementSets::new();
        let mut node_sets = NodeSets::new();
        let mut cells = Vec::new();
        for _ in 0..blocks {
            let dim = t.int("entity dimension")?;
            let entity = t.int("entity tag")?;
            let block_line = t.line();
            let ty = t.int("element type")?;
            let nodes_per = match ty {
                15 => 1,
                1 => 2,
                2 => 3,
                3 => 4,
                _ => return Err(invalid(map, block_line, format!("element type {ty}"), "1 (line), 2 (triangle), 3 (quad = COH2D4) or 15 (point)")),
            };
            let n = t.bounded_count("number of elements in block", nodes_per + 1)?;
            let physicals = entities.get(&(dim, entity)).map_or(&[][..], Vec::as_slice);
            for _ in 0..n {
                let tag = t.tag("element tag")?;
                let line = t.line();
                let mut nodes = [0u64; 4];
                for node in nodes.iter_mut().take(nodes_per) {
                    *node = t.tag("node tag")?;
                }
                if ty == 2 || ty == 3 {
                    let cell = cells.len();
                    cells.push((tag, line, ty, nodes));
                    for &p in physicals {
                        element_sets.entry(group_name(dim, p)).or_insert((line, Vec::new())).1.push(cell);
                    }
                } else {
                    for &p in physicals {
                        let set = node_sets.entry(group_name(dim, p)).or_insert((line, Vec::new()));
                        set.1.extend(nodes[..nodes_per].iter().map(|&n| (n, line)));
                    }
                }
            }
        }
        self.install(cells, element_sets, node_sets)
    }

    /// Adds the cells read (tag, line, type, nodes) and the sets: element sets by cell
    /// position in `cells`, node sets by node tag with the line that named it.
    fn install(&mut self, cells: Vec<(u64, usize, i64, [u64; 4])>, element_sets: ElementSets, node_sets: NodeSets) -> Result<(), MeshError> {
        for (tag, line, ty, nodes) in cells {
            if let Some(&first) = self.cell_index.get(&tag) {
                let first = self.map.at(self.map.cells[first]);
                return Err(MeshError::DuplicateLabel { at: self.map.at(line), kind: "element", label: tag, first });
            }
            let mut idx = [0usize; 4];
            for (k, node) in nodes.iter().enumerate().take(if ty == 2 { 3 } else { 4 }) {
                idx[k] = *self.node_index.get(node).ok_or_else(|| MeshError::UndefinedNode { at: self.map.at(line), element: tag, node: *node })?;
            }
            self.cell_index.insert(tag, self.mesh.cells.len());
            self.mesh.cells.push(if ty == 2 { Cell::Tri3([idx[0], idx[1], idx[2]]) } else { Cell::Cohesive4(idx) });
            self.mesh.cell_labels.push(tag);
            self.map.cells.push(line);
        }
        for (name, (line, mut members)) in element_sets {
            members.sort_unstable();
            members.dedup();
            self.map.element_sets.insert(name.clone(), line);
            self.mesh.element_sets.insert(name, members);
        }
        for (name, (line, tags)) in node_sets {
            let mut members = Vec::with_capacity(tags.len());
            for (tag, tag_line) in tags {
                let Some(&i) = self.node_index.get(&tag) else {
                    return Err(MeshError::UnknownSetMember { at: self.map.at(tag_line), kind: "node", name, member: format!("node {tag}") });
                };
                members.push(i);
            }
            members.sort_unstable();
            members.dedup();
            self.map.node_sets.insert(name.clone(), line);
            self.mesh.node_sets.insert(name, members);
        }
        Ok(())
    }

    /// Gmsh 2.x `$Nodes`: the count, then `tag x y z` per node.
    fn nodes_v2(&mut self, section: &Section) -> Result<(), MeshError> {
        let mut t = section.tokens(&self.map);
        let n = t.bounded_count("number of nodes", 4)?;
        let mut new_nodes = Vec::with_capacity(n);
        for _ in 0..n {
            let tag = t.tag("node tag")?;
            let line = t.line();
            let x = t.number("x coordinate")?;
            let y = t.number("y coordinate")?;
            let z = t.number("z coordinate")?;
            if z != 0.0 {
                return Err(invalid(&self.map, t.line(), format!("node {tag} has z = {z}"), "a 2D mesh (z = 0)"));
            }
            new_nodes.push((tag, line, [x, y]));
        }
        self.add_nodes(new_nodes)
    }

    /// Gmsh 2.x `$Elements`: the count, then `tag type ntags tags… nodes…` per element, the
    /// first tag the physical group (0: none). An element in several physical groups is
    /// written once per group (Gmsh gives each copy a new tag): a triangle or quad with the
    /// type and nodes of an earlier one is that cell, added to the copy's group, so the cells
    /// and sets are those of the 4.1 file of the same model; the cell keeps its first tag.
    fn elements_v2(&mut self, section: &Section, names: &HashMap<(i64, i64), String>) -> Result<(), MeshError> {
        let map = &self.map;
        let mut t = section.tokens(map);
        let n = t.bounded_count("number of elements", 4)?;
        let mut element_sets = ElementSets::new();
        let mut node_sets = NodeSets::new();
        let mut cells: Vec<(u64, usize, i64, [u64; 4])> = Vec::new();
        let mut seen: HashMap<(i64, [u64; 4]), usize> = HashMap::new();
        let mut tag_of: HashMap<u64, usize> = HashMap::new();
        for _ in 0..n {
            let tag = t.tag("element tag")?;
            let line = t.line();
            let ty = t.int("element type")?;
            let (dim, nodes_per) = match ty {
                15 => (0, 1),
                1 => (1, 2),
                2 => (2, 3),
                3 => (2, 4),
                _ => return Err(invalid(map, line, format!("element type {ty}"), "1 (line), 2 (triangle), 3 (quad = COH2D4) or 15 (point)")),
            };
            let ntags = t.bounded_count("number of tags", 1)?;
            let mut physical = 0i64;
            for k in 0..ntags {
                let v = t.int("element tag value")?;
                if k == 0 {
                    physical = v;
                }
            }
            let mut nodes = [0u64; 4];
            for node in nodes.iter_mut().take(nodes_per) {
                *node = t.tag("node tag")?;
            }
            let group = (physical != 0).then(|| {
                let p = physical.unsigned_abs();
                i64::try_from(p).ok().and_then(|p| names.get(&(dim, p))).cloned().unwrap_or_else(|| format!("physical_{p}"))
            });
            if dim == 2 {
                let cell = match seen.get(&(ty, nodes)) {
                    Some(&c) => c,
                    None => {
                        if let Some(&c) = tag_of.get(&tag) {
                            let first = map.at(cells[c].1);
                            return Err(MeshError::DuplicateLabel { at: map.at(line), kind: "element", label: tag, first });
                        }
                        cells.push((tag, line, ty, nodes));
                        seen.insert((ty, nodes), cells.len() - 1);
                        tag_of.insert(tag, cells.len() - 1);
                        cells.len() - 1
                    }
                };
                if let Some(g) = group {
                    let set = element_sets.entry(g).or_insert((line, Vec::new()));
                    set.1.push(cell);
                }
            } else if let Some(g) = group {
                let set = node_sets.entry(g).or_insert((line, Vec::new()));
                set.1.extend(nodes[..nodes_per].iter().map(|&n| (n, line)));
            }
        }
        self.install(cells, element_sets, node_sets)
    }
}
