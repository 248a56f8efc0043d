//! The one CSV reader behind every CSV limen reads that is not a cloud: stylus paths,
//! positions and angles for `fk`/`ik`, tick logs for plots. Blank lines and lines starting
//! with `#` are skipped; a first row that is not all numbers is the header.

/// A CSV text split into an optional header and rows of cells, with line numbers.
#[derive(Clone, Debug, PartialEq)]
pub struct CsvTable<'a> {
    header: Option<Vec<&'a str>>,
    rows: Vec<(usize, Vec<&'a str>)>,
}

impl<'a> CsvTable<'a> {
    /// Split `text`.
    pub fn parse(text: &'a str) -> CsvTable<'a> {
        let mut lines = text
            .lines()
            .enumerate()
            .map(|(n, l)| (n + 1, l.trim()))
            .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'))
            .map(|(n, l)| (n, l.split(',').map(str::trim).collect::<Vec<_>>()))
            .peekable();
        let header = lines
            .peek()
            .filter(|(_, cells)| cells.iter().any(|c| c.parse::<f64>().is_err()))
            .map(|(_, cells)| cells.clone());
        if header.is_some() {
            lines.next();
        }
        CsvTable {
            header,
            rows: lines.collect(),
        }
    }

    /// The header row, if the text has one.
    pub fn header(&self) -> Option<&[&'a str]> {
        self.header.as_deref()
    }

    /// The rows: line number (from 1) and cells.
    pub fn rows(&self) -> &[(usize, Vec<&'a str>)] {
        &self.rows
    }

    /// The column named any of `names` (case-insensitive), if there is a header with one.
    pub fn column(&self, names: &[&str]) -> Option<usize> {
        self.header
            .as_ref()?
            .iter()
            .position(|c| names.iter().any(|n| c.eq_ignore_ascii_case(n)))
    }

    /// Cell `column` of `row` as a number; the error names the line.
    pub fn number(&self, row: usize, column: usize) -> Result<f64, String> {
        let (line, cells) = &self.rows[row];
        let cell = cells.get(column).ok_or_else(|| {
            format!(
                "line {line}: expected at least {} columns, found {}",
                column + 1,
                cells.len()
            )
        })?;
        cell.parse()
            .map_err(|_| format!("line {line}: `{cell}` is not a number"))
    }

    /// Rows of numbers: the columns named in `wanted` (any name of each group) when there is
    /// a header, else the first `wanted.len()` columns.
    pub fn numbers(&self, wanted: &[&[&str]]) -> Result<Vec<(usize, Vec<f64>)>, String> {
        let columns = match &self.header {
            Some(h) => wanted
                .iter()
                .map(|names| {
                    self.column(names).ok_or_else(|| {
                        format!(
                            "the header `{}` has no `{}` column (expected columns {})",
                            h.join(","),
                            names[0],
                            wanted.iter().map(|n| n[0]).collect::<Vec<_>>().join(",")
                        )
                    })
                })
                .collect::<Result<Vec<_>, _>>()?,
            None => (0..wanted.len()).collect(),
        };
        (0..self.rows.len())
            .map(|r| {
                let values = columns
                    .iter()
                    .map(|&c| self.number(r, c))
                    .collect::<Result<Vec<_>, _>>()?;
                Ok((self.rows[r].0, values))
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::CsvTable;

    #[test]
    fn headers_are_optional_and_errors_name_the_line() {
        let t = CsvTable::parse("# a path\nt,X,y,z\n0,1,2,3\n\n1,4,5,6\n");
        assert_eq!(t.column(&["x"]), Some(1));
        let rows = t.numbers(&[&["z"], &["x"]]).unwrap();
        assert_eq!(rows, vec![(3, vec![3.0, 1.0]), (5, vec![6.0, 4.0])]);
        let bare = CsvTable::parse("1,2\n3,oops\n");
        assert!(bare.header().is_none());
        assert_eq!(
            bare.numbers(&[&["a"], &["b"]]).unwrap_err(),
            "line 2: `oops` is not a number"
        );
        let short = CsvTable::parse("1\n");
        assert!(short
            .numbers(&[&["a"], &["b"]])
            .unwrap_err()
            .contains("line 1: expected at least 2"));
        let missing = CsvTable::parse("x,y\n1,2\n");
        assert!(missing
            .numbers(&[&["x"], &["z"]])
            .unwrap_err()
            .contains("no `z` column"));
    }
}
