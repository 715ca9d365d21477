//! Bad-input errors (exit code 2) that name the file, the line or key, and what was expected;
//! the keys' lines come from toml's own parser (`toml::Spanned`), not from scanning lines.
use multifrac::mesh::MeshError;
use std::fmt;
use std::ops::Range;
use std::path::Path;
use std::sync::OnceLock;
use toml::de::{DeTable, DeValue};

/// Input the user must fix: where, and what is wrong with it. The binary maps it to exit code 2.
#[derive(Debug, Clone, PartialEq)]
pub struct BadInput {
    pub at: InputLocation,
    /// What is wrong and what was expected.
    pub problem: String,
}

impl fmt::Display for BadInput {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.at {
            InputLocation::Arguments => f.write_str(&self.problem),
            _ => write!(f, "{}: {}", self.at, self.problem),
        }
    }
}

impl std::error::Error for BadInput {}

/// Where bad input is.
#[derive(Debug, Clone, PartialEq)]
pub enum InputLocation {
    /// A file; the 1-based line and the dotted key (`solver.max_iterations`, `bc.2.ux` in the
    /// third `[[bc]]`) when the problem is a key's.
    File { path: String, line: Option<usize>, key: Option<String> },
    /// A command-line flag with its value as given (`--dt -1`).
    Flag(String),
    /// An environment variable with its value (`MULTIFRAC_REBALANCE_EVERY="often"`).
    Environment(String),
    /// The command line as a whole (flags that contradict each other).
    Arguments,
}

impl fmt::Display for InputLocation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            InputLocation::File { path, line, key } => {
                f.write_str(path)?;
                if let Some(line) = line {
                    write!(f, ":{line}")?;
                }
                match key {
                    Some(key) => write!(f, ": `{key}`"),
                    None => Ok(()),
                }
            }
            InputLocation::Flag(flag) | InputLocation::Environment(flag) => f.write_str(flag),
            InputLocation::Arguments => Ok(()),
        }
    }
}

impl BadInput {
    /// A problem with file `path` as a whole.
    pub fn in_file(path: impl fmt::Display, problem: impl fmt::Display) -> BadInput {
        BadInput { at: InputLocation::File { path: path.to_string(), line: None, key: None }, problem: problem.to_string() }
    }

    /// A problem at `line` of file `path`.
    pub fn at_line(path: impl fmt::Display, line: usize, problem: impl fmt::Display) -> BadInput {
        BadInput { at: InputLocation::File { path: path.to_string(), line: Some(line), key: None }, problem: problem.to_string() }
    }

    /// A problem with command-line flag `flag` (with its value).
    pub fn flag(flag: impl fmt::Display, problem: impl fmt::Display) -> BadInput {
        BadInput { at: InputLocation::Flag(flag.to_string()), problem: problem.to_string() }
    }

    /// A problem with the command line as a whole.
    pub fn arguments(problem: impl fmt::Display) -> BadInput {
        BadInput { at: InputLocation::Arguments, problem: problem.to_string() }
    }
}

/// A mesh file that does not read: the file and line its error names, and the rest of its
/// message (every [`MeshError`] prints as `location: problem`).
impl From<MeshError> for BadInput {
    fn from(e: MeshError) -> BadInput {
        let location = e.location();
        let text = e.to_string();
        let problem = text.strip_prefix(&format!("{location}: ")).unwrap_or(&text).to_string();
        BadInput { at: InputLocation::File { path: location.file, line: location.line, key: None }, problem }
    }
}

/// A TOML document with its path, to locate keys for messages.
pub struct Source {
    pub path: String,
    pub text: String,
    /// Every key of the document with its spans, read on the first message that needs them.
    keys: OnceLock<Vec<KeySpan>>,
}

/// A key of the document: its dotted path, the span of its name and of its value (for an
/// element of an array of tables, both are the span of its `[[…]]` header).
struct KeySpan {
    path: String,
    key: Range<usize>,
    value: Range<usize>,
}

impl KeySpan {
    fn holds(&self, offset: usize) -> bool {
        let within = |r: &Range<usize>| r.contains(&offset) || (r.is_empty() && r.start == offset);
        within(&self.key) || within(&self.value)
    }
}

/// Appends the keys of `table` under `prefix`, depth first.
fn collect_keys(table: &DeTable<'_>, prefix: &str, out: &mut Vec<KeySpan>) {
    for (key, value) in table.iter() {
        let path = if prefix.is_empty() { key.get_ref().to_string() } else { format!("{prefix}.{}", key.get_ref()) };
        out.push(KeySpan { path: path.clone(), key: key.span(), value: value.span() });
        match value.get_ref() {
            DeValue::Table(t) => collect_keys(t, &path, out),
            DeValue::Array(items) => {
                for (i, item) in items.iter().enumerate() {
                    let item_path = format!("{path}.{i}");
                    out.push(KeySpan { path: item_path.clone(), key: item.span(), value: item.span() });
                    if let DeValue::Table(t) = item.get_ref() {
                        collect_keys(t, &item_path, out);
                    }
                }
            }
            _ => {}
        }
    }
}

impl Source {
    /// A document read from somewhere else (`path` names it in messages).
    pub fn new(path: impl Into<String>, text: impl Into<String>) -> Source {
        Source { path: path.into(), text: text.into(), keys: OnceLock::new() }
    }

    /// Reads a file; a missing file is bad input.
    pub fn read(path: &Path) -> Result<Source, BadInput> {
        let bytes = std::fs::read(path).map_err(|e| BadInput::in_file(path.display(), format!("cannot read the file ({e})")))?;
        let text = String::from_utf8(bytes).map_err(|e| {
            let (line, column, byte) = multifrac::io::utf8_error_position(e.as_bytes(), &e.utf8_error());
            BadInput::at_line(
                path.display(),
                line,
                format!("byte 0x{byte:02x} at byte offset {} (column {column}) is not UTF-8: expected UTF-8 text (re-save a Latin-1 file as UTF-8)", e.utf8_error().valid_up_to()),
            )
        })?;
        Ok(Source::new(path.display().to_string(), text))
    }

    /// Parses the document into `T`; syntax errors, unknown keys and values outside a choice
    /// (serde enums) carry toml's line, column and snippet, prefixed `file:line: `table.key`:`
    /// like every other message when the error points at a key.
    pub fn parse<T: serde::de::DeserializeOwned>(&self) -> Result<T, BadInput> {
        let parsed = toml::from_str(&self.text).map_err(|e| self.toml_error(e));
        // `inf` and `nan` are valid TOML floats but no value of ours: refused at their key.
        crate::schema::check_finite(self)?;
        parsed
    }

    /// A toml error on this document (its input set, for the snippet) as [`Source::parse`]
    /// reports it.
    pub fn toml_error(&self, e: toml::de::Error) -> BadInput {
        let text = e.to_string();
        let problem = text.trim_end().to_string();
        match e.span() {
            Some(span) => {
                let key = self.key_at(span.start);
                BadInput { at: InputLocation::File { path: self.path.clone(), line: key.is_some().then(|| self.line_of(span.start)), key }, problem }
            }
            None => BadInput::in_file(&self.path, problem),
        }
    }

    /// The error `problem` at byte `offset`, under `key` (a dotted path).
    pub fn at_offset(&self, offset: usize, key: &str, problem: impl fmt::Display) -> BadInput {
        BadInput { at: InputLocation::File { path: self.path.clone(), line: Some(self.line_of(offset)), key: Some(key.to_string()) }, problem: problem.to_string() }
    }

    /// The 1-based line holding byte `offset`.
    fn line_of(&self, offset: usize) -> usize {
        self.text.as_bytes()[..offset.min(self.text.len())].iter().filter(|&&b| b == b'\n').count() + 1
    }

    /// The keys of the document with their spans. A document with syntax errors gives the keys
    /// toml could still read (its recovering parse).
    fn keys(&self) -> &[KeySpan] {
        self.keys.get_or_init(|| {
            let (doc, _errors) = DeTable::parse_recoverable(&self.text);
            let mut keys = Vec::new();
            collect_keys(doc.get_ref(), "", &mut keys);
            keys
        })
    }

    /// The dotted path of the innermost key whose name or value holds byte `offset`.
    fn key_at(&self, offset: usize) -> Option<String> {
        self.keys().iter().filter(|k| k.holds(offset)).max_by_key(|k| k.path.matches('.').count()).map(|k| k.path.clone())
    }

    /// `file:line: `table.key`: problem`, with the line of `key` inside table `table` when the
    /// document has it (`bc.2` is the third `[[bc]]`; an empty `key` names the table itself).
    pub fn error(&self, table: &str, key: &str, problem: impl fmt::Display) -> BadInput {
        let full = match (table.is_empty(), key.is_empty()) {
            (true, _) => key.to_string(),
            (false, true) => table.to_string(),
            (false, false) => format!("{table}.{key}"),
        };
        let line = self.locate(&full);
        BadInput { at: InputLocation::File { path: self.path.clone(), line, key: Some(full) }, problem: problem.to_string() }
    }

    /// 1-based line of the key (or table header) at dotted `path`.
    fn locate(&self, path: &str) -> Option<usize> {
        self.keys().iter().find(|k| k.path == path).map(|k| self.line_of(k.key.start))
    }
}

#[cfg(test)]
mod tests {
    //! Expected lines are counted by hand in the documents below.
    use super::*;

    const DOC: &str = "title = 1\n[a]\nx = 2\nb.c = 3\ninl = { p = 1, q = [1, 2] }\n[[bc]]\nux = 1\n[[bc]]\nuy = 2\n[a.d]\ne = 5\n[rve.\"my rve\"]\nfile = 'x'\n";

    #[test]
    fn locates_plain_dotted_inline_and_array_keys() {
        let src = Source::new("t.toml", DOC);
        assert_eq!(src.locate("title"), Some(1));
        assert_eq!(src.locate("a"), Some(2));
        assert_eq!(src.locate("a.x"), Some(3));
        // A dotted key, which a scan for `c =` misses.
        assert_eq!(src.locate("a.b.c"), Some(4));
        assert_eq!(src.locate("a.inl.q"), Some(5));
        assert_eq!(src.locate("bc.0"), Some(6));
        assert_eq!(src.locate("bc.1.uy"), Some(9));
        // A sub-table opened after its parent's keys.
        assert_eq!(src.locate("a.d.e"), Some(11));
        assert_eq!(src.locate("rve.my rve.file"), Some(13));
        assert_eq!(src.locate("a.nope"), None);
    }

    #[test]
    fn messages_name_file_line_and_key() {
        let src = Source::new("t.toml", DOC);
        assert_eq!(src.error("bc.1", "uy", "expected a number").to_string(), "t.toml:9: `bc.1.uy`: expected a number");
        assert_eq!(src.error("solver", "max_iterations", "expected ≥ 1").to_string(), "t.toml: `solver.max_iterations`: expected ≥ 1");
        assert_eq!(BadInput::flag("--dt -1", "expected a finite time step > 0").to_string(), "--dt -1: expected a finite time step > 0");
        assert_eq!(BadInput::arguments("give one of them").to_string(), "give one of them");
    }

    #[test]
    fn toml_errors_point_at_the_innermost_key() {
        #[derive(Debug, serde::Deserialize)]
        #[serde(deny_unknown_fields)]
        #[allow(dead_code)]
        struct Inner {
            p: i64,
        }
        #[derive(Debug, serde::Deserialize)]
        #[serde(deny_unknown_fields)]
        #[allow(dead_code)]
        struct Doc {
            t: std::collections::BTreeMap<String, Inner>,
        }
        // An unknown key under a dotted key, on line 3: the key's own path.
        let src = Source::new("d.toml", "[t]\n\n  one.inner = 1\n");
        let e = src.parse::<Doc>().unwrap_err();
        assert!(matches!(&e.at, InputLocation::File { line: Some(3), key: Some(k), .. } if k == "t.one.inner"), "{e:?}");
        assert!(e.problem.contains("inner"), "{e}");
        // A wrong type inside an inline table, on line 2.
        let src = Source::new("d.toml", "[t]\nk = { p = \"x\" }\n");
        let e = src.parse::<Doc>().unwrap_err();
        assert!(matches!(&e.at, InputLocation::File { line: Some(2), key: Some(k), .. } if k == "t.k.p"), "{e:?}");
    }
}
