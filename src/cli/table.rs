//! CSV input for the kinematics commands: numbers by column, with an optional header.

use anyhow::{bail, Result};

/// Rows of numbers from CSV text. When the first line is not numeric it is a header and
/// the columns are picked by the names in `wanted` (any of each group); otherwise the
/// first `wanted.len()` columns are used.
pub fn read_rows(text: &str, wanted: &[&[&str]]) -> Result<Vec<(usize, Vec<f64>)>> {
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(n, l)| (n + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'))
        .peekable();
    let mut columns: Vec<usize> = (0..wanted.len()).collect();
    if let Some((_, first)) = lines.peek() {
        let cells: Vec<&str> = first.split(',').map(str::trim).collect();
        if cells.iter().any(|c| c.parse::<f64>().is_err()) {
            for (k, names) in wanted.iter().enumerate() {
                columns[k] = cells
                    .iter()
                    .position(|c| names.iter().any(|n| c.eq_ignore_ascii_case(n)))
                    .ok_or_else(|| {
                        anyhow::anyhow!(
                            "the header `{first}` has no `{}` column (expected columns {})",
                            names[0],
                            wanted.iter().map(|n| n[0]).collect::<Vec<_>>().join(",")
                        )
                    })?;
            }
            lines.next();
        }
    }
    let mut rows = Vec::new();
    for (line_no, line) in lines {
        let cells: Vec<&str> = line.split(',').map(str::trim).collect();
        let mut values = Vec::with_capacity(columns.len());
        for &c in &columns {
            let Some(cell) = cells.get(c) else {
                bail!(
                    "line {line_no}: expected at least {} columns, found {}",
                    c + 1,
                    cells.len()
                );
            };
            match cell.parse::<f64>() {
                Ok(v) => values.push(v),
                Err(_) => bail!("line {line_no}: `{cell}` is not a number"),
            }
        }
        rows.push((line_no, values));
    }
    Ok(rows)
}
