//! Bad-input errors (exit code 2) that name the file, the line or key, and what was expected.
use std::fmt;
use std::path::Path;

/// Input the user must fix. The binary maps it to exit code 2.
#[derive(Debug, Clone, PartialEq)]
pub struct BadInput(pub String);

impl fmt::Display for BadInput {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for BadInput {}

/// A TOML document with its path, to locate keys for messages.
pub struct Source {
    pub path: String,
    pub text: String,
}

impl Source {
    /// Reads a file; a missing file is bad input.
    pub fn read(path: &Path) -> Result<Source, BadInput> {
        let text = std::fs::read_to_string(path).map_err(|e| BadInput(format!("{}: cannot read the file ({e})", path.display())))?;
        Ok(Source { path: path.display().to_string(), text })
    }

    /// Parses the document into `T`; syntax errors, unknown keys and values outside a choice
    /// (serde enums) carry toml's line, column and snippet, prefixed `file:line: `table.key`:`
    /// like every other message when the error points at a key's line.
    pub fn parse<T: serde::de::DeserializeOwned>(&self) -> Result<T, BadInput> {
        toml::from_str(&self.text).map_err(|e| self.toml_error(e))
    }

    /// A toml error on this document (its input set, for the snippet) as [`Source::parse`]
    /// reports it.
    pub fn toml_error(&self, e: toml::de::Error) -> BadInput {
        let text = e.to_string();
        let text = text.trim_end();
        match e.span().and_then(|span| self.key_at(span.start)) {
            Some((line, key)) => BadInput(format!("{}:{line}: `{key}`: {text}", self.path)),
            None => BadInput(format!("{}: {text}", self.path)),
        }
    }

    /// The 1-based line holding byte `offset` and the dotted key written on it (`table.key`,
    /// `bc.2.ux` for the third `[[bc]]`), if that line is a `key = value` line.
    fn key_at(&self, offset: usize) -> Option<(usize, String)> {
        let offset = offset.min(self.text.len());
        let line = self.text[..offset].matches('\n').count() + 1;
        let mut table = String::new();
        let mut arrays: std::collections::BTreeMap<String, usize> = std::collections::BTreeMap::new();
        for raw in self.text.lines().take(line - 1) {
            let l = raw.trim();
            if l.starts_with('[') {
                let name = l.trim_start_matches('[').split(']').next().unwrap_or("").trim().to_string();
                table = if l.starts_with("[[") {
                    let n = arrays.entry(name.clone()).or_insert(0);
                    *n += 1;
                    format!("{name}.{}", *n - 1)
                } else {
                    name
                };
            }
        }
        let here = self.text.lines().nth(line - 1)?.trim();
        let (key, _) = here.split_once('=').filter(|_| !here.starts_with('[') && !here.starts_with('#'))?;
        let key = key.trim().trim_matches('"');
        // A bare (or simply quoted) key; anything else is not a `key = value` line.
        if key.is_empty() || !key.chars().all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.')) {
            return None;
        }
        Some((line, if table.is_empty() { key.to_string() } else { format!("{table}.{key}") }))
    }

    /// `file:line: key: message`, with the line of `key` inside table `table` when found.
    pub fn error(&self, table: &str, key: &str, message: impl fmt::Display) -> BadInput {
        let full = if table.is_empty() {
            key.to_string()
        } else if key.is_empty() {
            table.to_string()
        } else {
            format!("{table}.{key}")
        };
        match self.locate(table, key) {
            Some(line) => BadInput(format!("{}:{line}: `{full}`: {message}", self.path)),
            None => BadInput(format!("{}: `{full}`: {message}", self.path)),
        }
    }

    /// 1-based line of `key` in `[table]` (dotted; `bc.2` is the third `[[bc]]`), or of the
    /// table header when `key` is empty.
    pub fn locate(&self, table: &str, key: &str) -> Option<usize> {
        let (name, index) = match table.rsplit_once('.') {
            Some((head, idx)) if idx.chars().all(|c| c.is_ascii_digit()) && !idx.is_empty() => (head.to_string(), idx.parse::<usize>().ok()),
            _ => (table.to_string(), None),
        };
        let mut seen = 0usize;
        let mut in_target = table.is_empty();
        for (i, raw) in self.text.lines().enumerate() {
            let line = raw.trim();
            if line.starts_with('[') {
                let header = line.trim_start_matches('[').split(']').next().unwrap_or("").trim().to_string();
                let is_array = line.starts_with("[[");
                in_target = false;
                if header == name {
                    if is_array {
                        if index == Some(seen) {
                            in_target = true;
                        }
                        seen += 1;
                    } else {
                        in_target = true;
                    }
                    if in_target && key.is_empty() {
                        return Some(i + 1);
                    }
                }
                continue;
            }
            if in_target && !key.is_empty() {
                let k = line.split('=').next().unwrap_or("").trim().trim_matches('"');
                if line.contains('=') && k == key {
                    return Some(i + 1);
                }
            }
        }
        None
    }
}
