//! Abaqus `.inp`: CPE3/CPS3 triangles, COH2D4 interfaces, `*Nset`/`*Elset` (lists, set names,
//! `generate`). Keywords and parameters are case-insensitive; `**` starts a comment; a keyword
//! line or a node/element record ending with a comma continues on the next line. Assembly
//! structure (`*Part`, `*Instance`, …) is flattened; other keywords are skipped with a warning.
use std::collections::{BTreeMap, HashMap, HashSet};
use std::io::Write;
use std::path::Path;

use super::{check_for_writing, read_text, write_file, writer_error, MeshFile, SourceMap};
use crate::mesh::{Cell, Mesh, MeshError, Warning};
use crate::voigt::Plane;

/// Reads an Abaqus `.inp` file.
pub fn read_inp(path: &Path) -> Result<MeshFile, MeshError> {
    parse_inp(&read_text(path)?, &path.display().to_string())
}

/// Parses `.inp` text; `source_name` is used in messages.
pub fn parse_inp(text: &str, source_name: &str) -> Result<MeshFile, MeshError> {
    let lines: Vec<(usize, &str)> = text.lines().enumerate().map(|(i, l)| (i + 1, l.trim())).filter(|(_, l)| !l.is_empty() && !l.starts_with("**")).collect();
    let mut reader = Reader::new(source_name);
    let mut pos = 0;
    while pos < lines.len() {
        let (line, first) = lines[pos];
        if !first.starts_with('*') {
            return Err(reader.invalid(line, format!("data line '{}' before any keyword", clip(first)), "a keyword line starting with '*'"));
        }
        // A keyword line ending with a comma continues on the next line.
        let mut keyword_text = first.to_string();
        pos += 1;
        while keyword_text.ends_with(',') && pos < lines.len() && !lines[pos].1.starts_with('*') {
            keyword_text.push_str(lines[pos].1);
            pos += 1;
        }
        let end = lines[pos..].iter().position(|(_, l)| l.starts_with('*')).map_or(lines.len(), |k| pos + k);
        let keyword = Keyword::parse(&keyword_text[1..], line, &reader)?;
        reader.block(&keyword, &lines[pos..end])?;
        pos = end;
    }
    reader.finish()
}

/// Writes `mesh` as Abaqus input: triangles as CPE3 (plane strain) or CPS3 (plane stress), one
/// `*Element` block per run of equal cell type (so the cell order survives), then the sets.
pub fn write_inp(mesh: &Mesh, plane: Plane, w: &mut impl Write) -> Result<(), MeshError> {
    check_for_writing(mesh)?;
    write_body(mesh, plane, w).map_err(writer_error)
}

/// [`write_inp`] into a new file at `path`.
pub fn write_inp_file(path: &Path, mesh: &Mesh, plane: Plane) -> Result<(), MeshError> {
    check_for_writing(mesh)?;
    write_file(path, |w| write_body(mesh, plane, w))
}

fn write_body(mesh: &Mesh, plane: Plane, w: &mut impl Write) -> std::io::Result<()> {
    let tri = match plane {
        Plane::Strain => "CPE3",
        Plane::Stress => "CPS3",
    };
    writeln!(w, "*Heading\nmultifrac mesh: {} nodes, {} elements", mesh.num_nodes(), mesh.num_cells())?;
    writeln!(w, "*Node")?;
    for (p, label) in mesh.nodes.iter().zip(&mesh.node_labels) {
        // `{:?}` is the shortest text that parses back to the same f64.
        writeln!(w, "{label}, {:?}, {:?}", p[0], p[1])?;
    }
    let mut current = None;
    for (cell, label) in mesh.cells.iter().zip(&mesh.cell_labels) {
        let kind = match cell {
            Cell::Tri3(_) => tri,
            Cell::Cohesive4(_) => "COH2D4",
        };
        if current != Some(kind) {
            writeln!(w, "*Element, type={kind}")?;
            current = Some(kind);
        }
        write!(w, "{label}")?;
        for &n in cell.nodes() {
            write!(w, ", {}", mesh.node_labels[n])?;
        }
        writeln!(w)?;
    }
    write_sets(w, "Nset", "nset", &mesh.node_sets, &mesh.node_labels)?;
    write_sets(w, "Elset", "elset", &mesh.element_sets, &mesh.cell_labels)
}

fn write_sets(w: &mut impl Write, keyword: &str, param: &str, sets: &BTreeMap<String, Vec<usize>>, labels: &[u64]) -> std::io::Result<()> {
    for (name, members) in sets {
        if name.contains(char::is_whitespace) {
            writeln!(w, "*{keyword}, {param}=\"{name}\"")?;
        } else {
            writeln!(w, "*{keyword}, {param}={name}")?;
        }
        for chunk in members.chunks(16) {
            let row: Vec<String> = chunk.iter().map(|&i| labels[i].to_string()).collect();
            writeln!(w, "{}", row.join(", "))?;
        }
    }
    Ok(())
}

/// A keyword line: lower-case name (inner spaces collapsed) and parameters.
struct Keyword {
    name: String,
    line: usize,
    params: Vec<(String, Option<String>)>,
}

impl Keyword {
    fn parse(text: &str, line: usize, reader: &Reader) -> Result<Keyword, MeshError> {
        let mut fields = split_quoted(text).into_iter();
        let name = fields.next().unwrap_or_default().split_whitespace().collect::<Vec<_>>().join(" ").to_ascii_lowercase();
        let mut params = Vec::new();
        for field in fields.filter(|f| !f.trim().is_empty()) {
            let (key, value) = match field.split_once('=') {
                Some((k, v)) => (k, Some(unquote(v.trim()).to_string())),
                None => (field.as_str(), None),
            };
            params.push((key.trim().to_ascii_lowercase(), value));
        }
        if name.is_empty() {
            return Err(reader.invalid(line, "a keyword line without a keyword".into(), "a keyword such as *Node"));
        }
        Ok(Keyword { name, line, params })
    }

    /// Value of parameter `key`, if given with a value.
    fn value(&self, key: &str) -> Option<&str> {
        self.params.iter().find(|(k, _)| k == key).and_then(|(_, v)| v.as_deref())
    }

    fn flag(&self, key: &str) -> bool {
        self.params.iter().any(|(k, _)| k == key)
    }
}

/// Splits on commas outside double quotes.
fn split_quoted(text: &str) -> Vec<String> {
    let mut out = vec![String::new()];
    let mut quoted = false;
    for c in text.chars() {
        match c {
            ',' if !quoted => out.push(String::new()),
            _ => {
                quoted ^= c == '"';
                if let Some(f) = out.last_mut() {
                    f.push(c);
                }
            }
        }
    }
    out
}

fn unquote(v: &str) -> &str {
    v.strip_prefix('"').and_then(|s| s.strip_suffix('"')).unwrap_or(v)
}

fn clip(s: &str) -> String {
    s.chars().take(60).collect()
}

#[derive(Clone, Copy)]
enum Entry {
    Label(u64, usize),
    Range { start: u64, end: u64, step: u64, line: usize },
}

impl Entry {
    /// The members it stands for (a label is the range from it to itself).
    fn key(self) -> (u64, u64, u64) {
        match self {
            Entry::Label(l, _) => (l, l, 1),
            Entry::Range { start, end, step, .. } => (start, end, step),
        }
    }
}

/// A set as read: each distinct label or range once, at its first line. Naming a set inside
/// another (or inside itself) copies its entries; without the deduplication `A, A, A, …` in
/// the definition of `A` doubled the set per name (memory exhaustion from a few bytes).
struct SetDef {
    name: String,
    line: usize,
    entries: Vec<Entry>,
    seen: HashSet<(u64, u64, u64)>,
    /// Source set → its entry count when last copied in (sets only grow, so only the entries
    /// after that count can be new).
    copied: HashMap<usize, usize>,
}

impl SetDef {
    fn new(name: &str, line: usize) -> SetDef {
        SetDef { name: name.to_string(), line, entries: Vec::new(), seen: HashSet::new(), copied: HashMap::new() }
    }

    fn add(&mut self, entry: Entry) {
        if self.seen.insert(entry.key()) {
            self.entries.push(entry);
        }
    }
}

#[derive(Clone, Copy, PartialEq)]
enum Kind {
    Tri(Plane),
    Coh,
}

struct Reader {
    map: SourceMap,
    nodes: Vec<[f64; 2]>,
    node_labels: Vec<u64>,
    node_index: HashMap<u64, usize>,
    cells: Vec<(Kind, [u64; 4])>,
    cell_labels: Vec<u64>,
    cell_index: HashMap<u64, usize>,
    node_sets: Vec<SetDef>,
    element_sets: Vec<SetDef>,
    warnings: Vec<Warning>,
}

impl Reader {
    fn new(file: &str) -> Reader {
        Reader {
            map: SourceMap::new(file),
            nodes: Vec::new(),
            node_labels: Vec::new(),
            node_index: HashMap::new(),
            cells: Vec::new(),
            cell_labels: Vec::new(),
            cell_index: HashMap::new(),
            node_sets: Vec::new(),
            element_sets: Vec::new(),
            warnings: Vec::new(),
        }
    }

    fn invalid(&self, line: usize, found: String, expected: &str) -> MeshError {
        MeshError::Invalid { at: self.map.at(line), found, expected: expected.to_string() }
    }

    fn block(&mut self, kw: &Keyword, data: &[(usize, &str)]) -> Result<(), MeshError> {
        match kw.name.as_str() {
            "node" => self.node_block(kw, data),
            "element" => self.element_block(kw, data),
            "nset" | "elset" => self.set_block(kw, data),
            // Structure and titles carry no mesh data of ours: skipped silently.
            "heading" | "part" | "end part" | "assembly" | "end assembly" | "instance" | "end instance" => Ok(()),
            other => {
                self.warnings.push(Warning::Skipped { at: self.map.at(kw.line), what: format!("keyword *{other} and its {} data line(s)", data.len()) });
                Ok(())
            }
        }
    }

    fn node_block(&mut self, kw: &Keyword, data: &[(usize, &str)]) -> Result<(), MeshError> {
        let set = self.set_for(kw, "nset", true)?;
        for (line, fields) in records(data, 3) {
            if fields.len() != 3 && fields.len() != 4 {
                return Err(self.invalid(line, format!("node record with {} field(s)", fields.len()), "label, x, y[, z]"));
            }
            let label = self.label(fields[0], line, "node label")?;
            let x = self.number(fields[1], line, "x coordinate")?;
            let y = self.number(fields[2], line, "y coordinate")?;
            if let Some(z) = fields.get(3) {
                let z = self.number(z, line, "z coordinate")?;
                if z != 0.0 {
                    return Err(self.invalid(line, format!("node {label} has z = {z}"), "a 2D mesh (z = 0 or omitted)"));
                }
            }
            if let Some(&first) = self.node_index.get(&label) {
                return Err(MeshError::DuplicateLabel { at: self.map.at(line), kind: "node", label, first: self.map.at(self.map.nodes[first]) });
            }
            self.node_index.insert(label, self.nodes.len());
            self.nodes.push([x, y]);
            self.node_labels.push(label);
            self.map.nodes.push(line);
            if let Some(s) = set {
                self.node_sets[s].add(Entry::Label(label, line));
            }
        }
        Ok(())
    }

    fn element_block(&mut self, kw: &Keyword, data: &[(usize, &str)]) -> Result<(), MeshError> {
        let Some(ty) = kw.value("type") else {
            return Err(self.invalid(kw.line, "*Element without type=".into(), "type=CPE3, type=CPS3 or type=COH2D4"));
        };
        let (kind, n) = match ty.to_ascii_uppercase().as_str() {
            "CPE3" => (Kind::Tri(Plane::Strain), 3),
            "CPS3" => (Kind::Tri(Plane::Stress), 3),
            "COH2D4" => (Kind::Coh, 4),
            _ => return Err(self.invalid(kw.line, format!("element type {ty}"), "CPE3, CPS3 or COH2D4")),
        };
        let set = self.set_for(kw, "elset", false)?;
        for (line, fields) in records(data, n + 1) {
            if fields.len() != n + 1 {
                return Err(self.invalid(line, format!("{ty} record with {} node(s)", fields.len().saturating_sub(1)), &format!("an element label and {n} node labels")));
            }
            let label = self.label(fields[0], line, "element label")?;
            let mut nodes = [0u64; 4];
            for k in 0..n {
                nodes[k] = self.label(fields[k + 1], line, "node label")?;
            }
            if let Some(&first) = self.cell_index.get(&label) {
                return Err(MeshError::DuplicateLabel { at: self.map.at(line), kind: "element", label, first: self.map.at(self.map.cells[first]) });
            }
            self.cell_index.insert(label, self.cells.len());
            self.cells.push((kind, nodes));
            self.cell_labels.push(label);
            self.map.cells.push(line);
            if let Some(s) = set {
                self.element_sets[s].add(Entry::Label(label, line));
            }
        }
        Ok(())
    }

    fn set_block(&mut self, kw: &Keyword, data: &[(usize, &str)]) -> Result<(), MeshError> {
        let nodes = kw.name == "nset";
        let Some(s) = self.set_for(kw, &kw.name, nodes)? else {
            return Err(self.invalid(kw.line, format!("*{} without {}=", kw.name, kw.name), &format!("{}=NAME", kw.name)));
        };
        let generate = kw.flag("generate");
        for &(line, text) in data {
            let fields: Vec<&str> = text.split(',').map(str::trim).filter(|f| !f.is_empty()).collect();
            if generate {
                if fields.len() != 2 && fields.len() != 3 {
                    return Err(self.invalid(line, format!("generate line with {} value(s)", fields.len()), "start, end[, step]"));
                }
                let start = self.label(fields[0], line, "generate start")?;
                let end = self.label(fields[1], line, "generate end")?;
                let step = match fields.get(2) {
                    Some(f) => self.label(f, line, "generate step")?,
                    None => 1,
                };
                if end < start {
                    return Err(self.invalid(line, format!("generate range {start} to {end}"), "start <= end"));
                }
                self.sets(nodes)[s].add(Entry::Range { start, end, step, line });
                continue;
            }
            for field in fields {
                match field.parse::<u64>() {
                    Ok(label) if label > 0 => self.sets(nodes)[s].add(Entry::Label(label, line)),
                    _ => {
                        // Not a label: the name of a set defined earlier.
                        let name = unquote(field);
                        let Some(other) = find_set(self.sets(nodes), name) else {
                            let kind = if nodes { "node" } else { "element" };
                            let set = self.sets(nodes)[s].name.clone();
                            return Err(self.invalid(
                                line,
                                format!("'{}' in {kind} set '{set}'", clip(field)),
                                &format!("a positive {kind} label or the name of a {kind} set defined above"),
                            ));
                        };
                        let sets = self.sets(nodes);
                        let from = sets[s].copied.get(&other).copied().unwrap_or(0);
                        let new = sets[other].entries[from..].to_vec();
                        let len = sets[other].entries.len();
                        sets[s].copied.insert(other, len);
                        new.into_iter().for_each(|e| sets[s].add(e));
                    }
                }
            }
        }
        Ok(())
    }

    fn sets(&mut self, nodes: bool) -> &mut Vec<SetDef> {
        if nodes {
            &mut self.node_sets
        } else {
            &mut self.element_sets
        }
    }

    /// The set named by parameter `param` (created on first use; names are case-insensitive).
    fn set_for(&mut self, kw: &Keyword, param: &str, nodes: bool) -> Result<Option<usize>, MeshError> {
        let Some(name) = kw.value(param) else { return Ok(None) };
        if name.is_empty() {
            return Err(self.invalid(kw.line, format!("empty {param}= name"), "a set name"));
        }
        let line = kw.line;
        let sets = self.sets(nodes);
        Ok(Some(find_set(sets, name).unwrap_or_else(|| {
            sets.push(SetDef::new(name, line));
            sets.len() - 1
        })))
    }

    fn label(&self, field: &str, line: usize, what: &str) -> Result<u64, MeshError> {
        match field.trim().parse::<u64>() {
            Ok(v) if v > 0 => Ok(v),
            _ => Err(self.invalid(line, format!("'{}' as {what}", clip(field)), "a positive integer")),
        }
    }

    fn number(&self, field: &str, line: usize, what: &str) -> Result<f64, MeshError> {
        let field = field.trim();
        // Fortran-style exponents (1.0D+02) appear in files from older tools.
        let value = field.parse::<f64>().ok().or_else(|| field.replace(['d', 'D'], "e").parse::<f64>().ok());
        match value {
            Some(v) if v.is_finite() => Ok(v),
            _ => Err(self.invalid(line, format!("'{}' as {what}", clip(field)), "a finite number")),
        }
    }

    fn finish(mut self) -> Result<MeshFile, MeshError> {
        let mut cells = Vec::with_capacity(self.cells.len());
        let mut planes = (false, false);
        for (i, &(kind, labels)) in self.cells.iter().enumerate() {
            let n = if kind == Kind::Coh { 4 } else { 3 };
            let mut idx = [0usize; 4];
            for k in 0..n {
                idx[k] = *self.node_index.get(&labels[k]).ok_or_else(|| MeshError::UndefinedNode {
                    at: self.map.at(self.map.cells[i]),
                    element: self.cell_labels[i],
                    node: labels[k],
                })?;
            }
            cells.push(match kind {
                Kind::Tri(plane) => {
                    if plane == Plane::Strain {
                        planes.0 = true;
                    } else {
                        planes.1 = true;
                    }
                    Cell::Tri3([idx[0], idx[1], idx[2]])
                }
                Kind::Coh => Cell::Cohesive4(idx),
            });
        }
        let plane = match planes {
            (true, false) => Some(Plane::Strain),
            (false, true) => Some(Plane::Stress),
            _ => None,
        };
        let mut node_lines = BTreeMap::new();
        let node_sets = resolve(&self.node_sets, &self.node_index, "node", &self.map, &mut node_lines)?;
        let mut element_lines = BTreeMap::new();
        let element_sets = resolve(&self.element_sets, &self.cell_index, "element", &self.map, &mut element_lines)?;
        self.map.node_sets = node_lines;
        self.map.element_sets = element_lines;
        let mesh = Mesh { nodes: self.nodes, node_labels: self.node_labels, cells, cell_labels: self.cell_labels, node_sets, element_sets };
        self.map.finish(mesh, self.warnings, plane)
    }
}

fn find_set(sets: &[SetDef], name: &str) -> Option<usize> {
    sets.iter().position(|s| s.name.eq_ignore_ascii_case(name))
}

/// Groups data lines into records of at least `needed` fields: a line ending with a comma
/// continues the record while it is short. Returns (first line, fields).
fn records<'a>(data: &[(usize, &'a str)], needed: usize) -> Vec<(usize, Vec<&'a str>)> {
    let mut out = Vec::new();
    let mut current: Vec<&str> = Vec::new();
    let mut start = 0;
    for &(line, text) in data {
        if current.is_empty() {
            start = line;
        }
        let continued = text.ends_with(',');
        let body = text.strip_suffix(',').unwrap_or(text);
        current.extend(body.split(',').map(str::trim));
        if !(continued && current.len() < needed) {
            out.push((start, std::mem::take(&mut current)));
        }
    }
    if !current.is_empty() {
        out.push((start, current));
    }
    out
}

/// Set definitions → sorted unique indices; records each set's keyword line in `lines`.
fn resolve(
    defs: &[SetDef],
    index: &HashMap<u64, usize>,
    kind: &'static str,
    map: &SourceMap,
    lines: &mut BTreeMap<String, usize>,
) -> Result<BTreeMap<String, Vec<usize>>, MeshError> {
    let mut out = BTreeMap::new();
    for def in defs {
        let unknown = |label: u64, line: usize| MeshError::UnknownSetMember { at: map.at(line), kind, name: def.name.clone(), member: format!("{kind} {label}") };
        let mut members = Vec::new();
        for &entry in &def.entries {
            match entry {
                Entry::Label(label, line) => members.push(*index.get(&label).ok_or_else(|| unknown(label, line))?),
                Entry::Range { start, end, step, line } => {
                    // Stops at the first undefined label, so a huge range costs at most one
                    // lookup per defined label.
                    let mut label = Some(start);
                    while let Some(l) = label.filter(|&l| l <= end) {
                        members.push(*index.get(&l).ok_or_else(|| unknown(l, line))?);
                        label = l.checked_add(step);
                    }
                }
            }
        }
        members.sort_unstable();
        members.dedup();
        if members.is_empty() {
            return Err(MeshError::EmptySet { at: map.at(def.line), kind, name: def.name.clone() });
        }
        lines.insert(def.name.clone(), def.line);
        out.insert(def.name.clone(), members);
    }
    Ok(out)
}
