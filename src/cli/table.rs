//! CSV input for the commands: the library's one reader ([`limen::io::CsvTable`]).

use anyhow::Result;

/// Rows of numbers from CSV text: by header names (any of each group) when the text has a
/// header, else the first `wanted.len()` columns.
pub fn read_rows(text: &str, wanted: &[&[&str]]) -> Result<Vec<(usize, Vec<f64>)>> {
    limen::io::CsvTable::parse(text)
        .numbers(wanted)
        .map_err(anyhow::Error::msg)
}
