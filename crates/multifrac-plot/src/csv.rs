//! Minimal reader for the comma-separated result files (header line + rows, no quoting):
//! exactly what the solver writes, with errors that name the file and the line.

use crate::PlotError;
use std::path::{Path, PathBuf};

/// A CSV file held as text fields, with the header used to look columns up by name.
pub(crate) struct CsvTable {
    path: PathBuf,
    header: Vec<String>,
    /// (1-based line number, fields)
    rows: Vec<(usize, Vec<String>)>,
}

impl CsvTable {
    /// Reads `path`; blank lines are skipped, every row must have as many fields as the header.
    pub(crate) fn read(path: &Path) -> Result<Self, PlotError> {
        let text = std::fs::read_to_string(path).map_err(|e| PlotError::io(path, e))?;
        Self::parse(path, &text)
    }

    fn parse(path: &Path, text: &str) -> Result<Self, PlotError> {
        let mut lines = text.lines().enumerate().map(|(i, l)| (i + 1, l.trim())).filter(|(_, l)| !l.is_empty());
        let (_, head) = lines.next().ok_or_else(|| PlotError::Csv { path: path.to_path_buf(), line: 1, message: "empty file, expected a header line".into() })?;
        let header: Vec<String> = head.split(',').map(|s| s.trim().to_string()).collect();
        let mut rows = Vec::new();
        for (line, l) in lines {
            let fields: Vec<String> = l.split(',').map(|s| s.trim().to_string()).collect();
            if fields.len() != header.len() {
                return Err(PlotError::Csv {
                    path: path.to_path_buf(),
                    line,
                    message: format!("{} fields, expected {} (header: {})", fields.len(), header.len(), header.join(",")),
                });
            }
            rows.push((line, fields));
        }
        Ok(CsvTable { path: path.to_path_buf(), header, rows })
    }

    /// Index of the column `name`, or an error naming the file and the header line.
    pub(crate) fn column(&self, name: &str) -> Result<usize, PlotError> {
        self.header.iter().position(|h| h == name).ok_or_else(|| PlotError::Csv {
            path: self.path.clone(),
            line: 1,
            message: format!("missing column `{name}` (header: {})", self.header.join(",")),
        })
    }

    pub(crate) fn len(&self) -> usize {
        self.rows.len()
    }

    /// The field text at (row, column).
    pub(crate) fn text(&self, row: usize, col: usize) -> &str {
        &self.rows[row].1[col]
    }

    /// The field at (row, column) as a finite-or-not f64 (`NaN`/`inf` are accepted as written).
    pub(crate) fn f64(&self, row: usize, col: usize) -> Result<f64, PlotError> {
        let s = self.text(row, col);
        s.parse::<f64>().map_err(|_| self.bad(row, col, "a number"))
    }

    /// The field at (row, column) as a non-negative integer (step numbers).
    pub(crate) fn usize(&self, row: usize, col: usize) -> Result<usize, PlotError> {
        let s = self.text(row, col);
        s.parse::<usize>().map_err(|_| self.bad(row, col, "a non-negative integer"))
    }

    fn bad(&self, row: usize, col: usize, what: &str) -> PlotError {
        PlotError::Csv { path: self.path.clone(), line: self.rows[row].0, message: format!("column `{}` is `{}`, expected {what}", self.header[col], self.rows[row].1[col]) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    // Setup: a table whose third line has a non-numeric load. Expected: the error names the
    // file, line 3 and the column, because users fix CSVs by line number.
    #[test]
    fn bad_field_names_file_line_and_column() {
        let t = CsvTable::parse(Path::new("ld.csv"), "step,load\n0,1.0\n1,abc\n").unwrap();
        let c = t.column("load").unwrap();
        assert_eq!(t.f64(0, c).unwrap(), 1.0);
        let msg = t.f64(1, c).unwrap_err().to_string();
        assert!(msg.contains("ld.csv") && msg.contains("line 3") && msg.contains("`load`"), "{msg}");
    }

    // Setup: a row with a missing field and a lookup of an absent column. Expected: both errors
    // name the line (3, resp. the header line 1).
    #[test]
    fn ragged_row_and_missing_column_are_errors() {
        let e = CsvTable::parse(Path::new("x.csv"), "a,b\n1,2\n3\n").err().unwrap();
        assert!(e.to_string().contains("line 3"), "{e}");
        let t = CsvTable::parse(Path::new("x.csv"), "a,b\n1,2\n").unwrap();
        assert!(t.column("c").unwrap_err().to_string().contains("line 1"));
    }
}
