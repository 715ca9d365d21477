//! The XML tree of the VTK files (.vtu, .pvd), read with quick-xml: elements, attributes and
//! text (CDATA, the five named entities and character references resolved). Not validating;
//! every malformation is an error with its line, never a panic.
use super::SourceMap;
use crate::mesh::MeshError;
use quick_xml::events::{BytesStart, Event};
use quick_xml::Reader;

/// An element with its attributes, children, concatenated text and start line.
#[derive(Debug, Default)]
pub(crate) struct Element {
    pub name: String,
    pub attrs: Vec<(String, String)>,
    pub children: Vec<Element>,
    pub text: String,
    pub line: usize,
}

impl Element {
    pub fn attr(&self, key: &str) -> Option<&str> {
        self.attrs.iter().find(|(k, _)| k == key).map(|(_, v)| v.as_str())
    }

    pub fn child(&self, name: &str) -> Option<&Element> {
        self.children.iter().find(|c| c.name == name)
    }

    pub fn children_named<'a>(&'a self, name: &'a str) -> impl Iterator<Item = &'a Element> + 'a {
        self.children.iter().filter(move |c| c.name == name)
    }
}

/// Deepest element nesting accepted. Element trees are dropped recursively, so an unbounded
/// depth (`<a><a>…`) would overflow the stack instead of returning an error.
const MAX_DEPTH: usize = 64;

/// Parses `text` into its root element with quick-xml (end tags checked against their start
/// tags; comments, declarations, processing instructions and the DOCTYPE skipped; CDATA and
/// resolved entity and character references kept as text). Errors carry the line.
pub(crate) fn parse(text: &str, map: &SourceMap) -> Result<Element, MeshError> {
    let mut reader = Reader::from_str(text);
    let mut lines = LineCounter { text, pos: 0, line: 1 };
    let mut stack: Vec<Element> = Vec::new();
    let mut root = None;
    let error = |line: usize, found: String, expected: &str| MeshError::Invalid { at: map.at(line), found, expected: expected.to_string() };
    loop {
        let at = lines.line_at(reader.buffer_position());
        let event = match reader.read_event() {
            Ok(e) => e,
            Err(e) => return Err(error(lines.line_at(reader.error_position()), format!("malformed XML ({e})"), "well-formed XML")),
        };
        match event {
            Event::Start(tag) | Event::Empty(tag) if stack.len() >= MAX_DEPTH => {
                let name = String::from_utf8_lossy(tag.name().as_ref()).into_owned();
                return Err(error(at, format!("<{name}> nested {} levels deep", stack.len() + 1), &format!("at most {MAX_DEPTH} levels (a .vtu uses 5)")));
            }
            Event::Start(tag) => stack.push(element(&tag, at, &error)?),
            Event::Empty(tag) => close(element(&tag, at, &error)?, &mut stack, &mut root, at, &error)?,
            Event::End(_) => {
                let done = stack.pop().ok_or_else(|| error(at, "a closing tag without an open element".into(), "a matching start tag"))?;
                close(done, &mut stack, &mut root, at, &error)?;
            }
            Event::Text(t) => {
                let raw = t.decode().map_err(|e| error(at, format!("text that is not UTF-8 ({e})"), "UTF-8 text"))?;
                push_text(&mut stack, &raw, at, &error)?;
            }
            Event::CData(t) => {
                let raw = t.decode().map_err(|e| error(at, format!("CDATA that is not UTF-8 ({e})"), "UTF-8 text"))?;
                push_text(&mut stack, &raw, at, &error)?;
            }
            Event::GeneralRef(r) => {
                let name = r.decode().map_err(|e| error(at, format!("a reference that is not UTF-8 ({e})"), "UTF-8 text"))?;
                let reference = format!("&{name};");
                let resolved = quick_xml::escape::unescape(&reference)
                    .map_err(|_| error(at, format!("unknown entity &{};", name.chars().take(20).collect::<String>()), "&lt; &gt; &amp; &quot; &apos; or &#N;"))?;
                push_text(&mut stack, &resolved, at, &error)?;
            }
            Event::Comment(_) | Event::Decl(_) | Event::PI(_) | Event::DocType(_) => {}
            Event::Eof => break,
        }
    }
    if let Some(open) = stack.last() {
        return Err(error(open.line, format!("<{}> is never closed", open.name), &format!("</{}>", open.name)));
    }
    root.ok_or_else(|| error(1, "no root element".into(), "an XML document"))
}

/// Line numbers of byte offsets, counted forwards (offsets come in increasing order).
struct LineCounter<'a> {
    text: &'a str,
    pos: usize,
    line: usize,
}

impl LineCounter<'_> {
    fn line_at(&mut self, offset: u64) -> usize {
        let offset = usize::try_from(offset).unwrap_or(usize::MAX).min(self.text.len());
        if offset >= self.pos {
            self.line += self.text.as_bytes()[self.pos..offset].iter().filter(|&&b| b == b'\n').count();
            self.pos = offset;
        }
        self.line
    }
}

type ErrorAt<'a> = dyn Fn(usize, String, &str) -> MeshError + 'a;

/// An element from its start tag: name and unescaped attribute values.
fn element(tag: &BytesStart, line: usize, error: &ErrorAt) -> Result<Element, MeshError> {
    let utf8 = |b: &[u8]| String::from_utf8(b.to_vec()).map_err(|_| error(line, "a name that is not UTF-8".into(), "UTF-8 names"));
    let name = utf8(tag.name().as_ref())?;
    let mut attrs = Vec::new();
    for a in tag.attributes() {
        let a = a.map_err(|e| error(line, format!("a malformed attribute in <{name}> ({e})"), "name=\"value\""))?;
        let key = utf8(a.key.as_ref())?;
        let value = a.unescape_value().map_err(|e| error(line, format!("the value of attribute '{key}' in <{name}> ({e})"), "&lt; &gt; &amp; &quot; &apos; or &#N;"))?;
        attrs.push((key, value.into_owned()));
    }
    Ok(Element { name, attrs, line, ..Element::default() })
}

fn push_text(stack: &mut [Element], text: &str, line: usize, error: &ErrorAt) -> Result<(), MeshError> {
    match stack.last_mut() {
        Some(top) => top.text.push_str(text),
        None if text.trim().is_empty() => {}
        None => return Err(error(line, "text outside the root element".into(), "only whitespace around the root")),
    }
    Ok(())
}

fn close(done: Element, stack: &mut [Element], root: &mut Option<Element>, line: usize, error: &ErrorAt) -> Result<(), MeshError> {
    match stack.last_mut() {
        Some(parent) => parent.children.push(done),
        None if root.is_none() => *root = Some(done),
        None => return Err(error(line, format!("second root element <{}>", done.name), "one root element")),
    }
    Ok(())
}

/// Escapes text for an attribute value or element content.
pub(crate) fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '&' => out.push_str("&amp;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            _ => out.push(c),
        }
    }
    out
}
