//! A small reader for the numeric CSV tables ecotraj takes (cycles, roads, engine maps):
//! named columns, every error naming the file and line.

use std::collections::HashMap;
use std::path::Path;

use crate::error::{EcoError, Result};
use crate::limits::MAX_TABLE_ROWS;

/// Numeric columns read from a CSV text with a header row.
#[derive(Debug)]
pub(crate) struct Columns {
    columns: HashMap<String, Vec<f64>>,
    /// The file line (1-based) of each data row.
    lines: Vec<usize>,
}

impl Columns {
    pub(crate) fn column(&self, name: &str) -> &[f64] {
        &self.columns[name]
    }
    pub(crate) fn has(&self, name: &str) -> bool {
        self.columns.contains_key(name)
    }
    /// The file line of data row `row` (0-based).
    pub(crate) fn line_of(&self, row: usize) -> usize {
        self.lines.get(row).copied().unwrap_or(0)
    }
    pub(crate) fn rows(&self) -> usize {
        self.lines.len()
    }
}

/// Reads `required` columns, and from each group of `one_of` the first present (at least one
/// of each group must be present). Every value must parse as a finite number.
pub(crate) fn read_columns(text: &str, origin: &Path, required: &[&str], one_of: &[&[&str]]) -> Result<Columns> {
    let mut reader = csv::ReaderBuilder::new().trim(csv::Trim::All).flexible(false).from_reader(text.as_bytes());
    let headers =
        reader.headers().map_err(|e| EcoError::data(origin, Some(1), format!("cannot read the header: {e}")))?.clone();
    let find = |name: &str| headers.iter().position(|h| h == name);
    let mut wanted: Vec<(String, usize)> = Vec::new();
    for name in required {
        match find(name) {
            Some(i) => wanted.push((name.to_string(), i)),
            None => {
                return Err(EcoError::data(
                    origin,
                    Some(1),
                    format!("missing column `{name}` (header: {})", headers.iter().collect::<Vec<_>>().join(",")),
                ))
            }
        }
    }
    for group in one_of {
        let present: Vec<&str> = group.iter().copied().filter(|n| find(n).is_some()).collect();
        if present.len() > 1 {
            return Err(EcoError::data(
                origin,
                Some(1),
                format!("columns `{}` are alternatives: give only one of them", present.join("` and `")),
            ));
        }
        match group.iter().find_map(|n| find(n).map(|i| (n.to_string(), i))) {
            Some(found) => wanted.push(found),
            None => {
                return Err(EcoError::data(
                    origin,
                    Some(1),
                    format!(
                        "missing column: one of `{}` is needed (header: {})",
                        group.join("`, `"),
                        headers.iter().collect::<Vec<_>>().join(",")
                    ),
                ))
            }
        }
    }
    let mut columns: HashMap<String, Vec<f64>> = wanted.iter().map(|(n, _)| (n.clone(), Vec::new())).collect();
    let mut lines = Vec::new();
    for record in reader.records() {
        let record = record.map_err(|e| {
            let line = e.position().map(|p| p.line() as usize);
            EcoError::data(origin, line, format!("malformed row: {e}"))
        })?;
        let line = record.position().map(|p| p.line() as usize).unwrap_or(0);
        if record.iter().all(|f| f.is_empty()) {
            continue;
        }
        if lines.len() == MAX_TABLE_ROWS {
            return Err(EcoError::data(
                origin,
                Some(line),
                format!("more than {MAX_TABLE_ROWS} data rows (README: Limits and failure behaviour)"),
            ));
        }
        for (name, i) in &wanted {
            let field = record.get(*i).unwrap_or("");
            let value: f64 = field
                .parse()
                .map_err(|_| EcoError::data(origin, Some(line), format!("`{name}` is not a number: {field:?}")))?;
            if !value.is_finite() {
                return Err(EcoError::data(origin, Some(line), format!("`{name}` is not finite: {field}")));
            }
            columns.get_mut(name).expect("column registered above").push(value);
        }
        lines.push(line);
    }
    if lines.is_empty() {
        return Err(EcoError::data(origin, None, "no data rows"));
    }
    Ok(Columns { columns, lines })
}
