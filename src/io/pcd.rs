//! PCD v0.7: `x y z` float (PCL's point types store float32, and PCL maps a field only
//! when its type matches), `label` uint32 (as in `pcl::PointXYZL`), then every joint
//! column (`q_<joint>`, and the youBot's `theta1..theta4`) double. Binary or ASCII. The PLY and CSV files keep positions in double precision.

use std::io::Write;

use super::fields::{find_subslice, read_ascii, write_ascii_row, Columns};
use super::CloudFile;
use super::{column_names, header_comments, Encoding};
use crate::sampling::JointLimitCloud;

pub(super) fn write(
    out: &mut dyn Write,
    cloud: &JointLimitCloud,
    encoding: Encoding,
) -> std::io::Result<()> {
    writeln!(out, "# .PCD v0.7 - Point Cloud Data file format")?;
    for c in header_comments(cloud) {
        writeln!(out, "# {c}")?;
    }
    let n = cloud.len();
    writeln!(out, "VERSION 0.7")?;
    let names = column_names(cloud);
    let m = names.len();
    writeln!(out, "FIELDS x y z label {}", names.join(" "))?;
    writeln!(out, "SIZE 4 4 4 4{}", " 8".repeat(m))?;
    writeln!(out, "TYPE F F F U{}", " F".repeat(m))?;
    writeln!(out, "COUNT 1 1 1 1{}", " 1".repeat(m))?;
    writeln!(
        out,
        "WIDTH {n}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}"
    )?;
    let (pos, srf) = (cloud.positions(), cloud.surfaces());
    writeln!(
        out,
        "DATA {}",
        match encoding {
            Encoding::Binary => "binary",
            Encoding::Ascii => "ascii",
        }
    )?;
    let mut values = vec![0.0; m];
    let mut record = vec![0u8; 16 + 8 * m];
    for i in 0..n {
        for (k, v) in values.iter_mut().enumerate() {
            *v = cloud.column_value(i, k);
        }
        match encoding {
            Encoding::Binary => {
                for k in 0..3 {
                    record[4 * k..4 * k + 4].copy_from_slice(&(pos[i][k] as f32).to_le_bytes());
                }
                record[12..16].copy_from_slice(&u32::from(srf[i].code()).to_le_bytes());
                for (k, v) in values.iter().enumerate() {
                    record[16 + 8 * k..24 + 8 * k].copy_from_slice(&v.to_le_bytes());
                }
                out.write_all(&record)?;
            }
            Encoding::Ascii => {
                let p = pos[i];
                write_ascii_row(
                    out,
                    [p[0] as f32, p[1] as f32, p[2] as f32],
                    srf[i].code(),
                    &values,
                )?;
            }
        }
    }
    Ok(())
}

pub(super) fn read(bytes: &[u8]) -> Result<CloudFile, String> {
    let data_at = find_subslice(bytes, b"\nDATA ").ok_or("not a PCD file: no DATA line")? + 1;
    let line_end = bytes[data_at..]
        .iter()
        .position(|&b| b == b'\n')
        .map(|p| data_at + p)
        .ok_or("PCD DATA line has no end")?;
    let header = std::str::from_utf8(&bytes[..line_end]).map_err(|_| "PCD header is not text")?;
    let (mut fields, mut sizes, mut types, mut counts) = (vec![], vec![], vec![], vec![]);
    let (mut points, mut data) = (None, None);
    for line in header.lines() {
        let mut words = line.split_whitespace();
        let Some(key) = words.next() else { continue };
        let rest: Vec<String> = words.map(str::to_string).collect();
        match key {
            k if k.starts_with('#') => {}
            "FIELDS" => fields = rest,
            "SIZE" => sizes = parse_all(&rest, "SIZE")?,
            "TYPE" => types = rest,
            "COUNT" => counts = parse_all(&rest, "COUNT")?,
            "POINTS" => points = Some(parse_all(&rest, "POINTS")?.first().copied().unwrap_or(0)),
            "DATA" => data = rest.first().cloned(),
            "VERSION" | "WIDTH" | "HEIGHT" | "VIEWPOINT" => {}
            other => return Err(format!("unknown PCD header key `{other}`")),
        }
    }
    if counts.is_empty() {
        counts = vec![1; fields.len()];
    }
    if sizes.len() != fields.len() || types.len() != fields.len() || counts.len() != fields.len() {
        return Err("PCD FIELDS, SIZE, TYPE and COUNT have different lengths".into());
    }
    if counts.iter().any(|&c| c != 1) {
        return Err("PCD fields with COUNT other than 1 are not supported".into());
    }
    // Every field's type and size before any arithmetic on the sizes: a SIZE of 2^64 - 1
    // once overflowed their sum and sliced out of range.
    for (k, (t, &size)) in types.iter().zip(&sizes).enumerate() {
        if !matches!(
            (t.as_str(), size),
            ("F", 4) | ("F", 8) | ("U", 1) | ("U", 2) | ("U", 4) | ("I", 1) | ("I", 2) | ("I", 4)
        ) {
            return Err(format!(
                "PCD field `{}` has TYPE {t} and SIZE {size}, which is not supported: use F 4 or 8, U or I 1, 2 or 4",
                fields[k]
            ));
        }
    }
    let count = points.ok_or("PCD header has no POINTS")?;
    let columns = Columns::find(&fields)?;
    let body = &bytes[line_end + 1..];
    let mut values = vec![0.0; fields.len()];
    let mut out = columns.file(count.min(body.len() / 4 + 1));
    match data.as_deref() {
        Some("binary") => {
            let stride: usize = sizes.iter().sum();
            if stride.checked_mul(count).is_none_or(|n| body.len() < n) {
                return Err(format!(
                    "truncated: {count} points of {stride} bytes expected"
                ));
            }
            for row in 0..count {
                let mut at = row * stride;
                for (k, v) in values.iter_mut().enumerate() {
                    let b = &body[at..at + sizes[k]];
                    *v = match (types[k].as_str(), sizes[k]) {
                        ("F", 4) => f32::from_le_bytes(b.try_into().expect("4")) as f64,
                        ("F", 8) => f64::from_le_bytes(b.try_into().expect("8")),
                        ("U", 1) => b[0] as f64,
                        ("U", 2) => u16::from_le_bytes(b.try_into().expect("2")) as f64,
                        ("U", 4) => u32::from_le_bytes(b.try_into().expect("4")) as f64,
                        ("I", 1) => b[0] as i8 as f64,
                        ("I", 2) => i16::from_le_bytes(b.try_into().expect("2")) as f64,
                        ("I", 4) => i32::from_le_bytes(b.try_into().expect("4")) as f64,
                        (t, s) => {
                            return Err(format!("PCD field type {t} of size {s} is not supported"))
                        }
                    };
                    at += sizes[k];
                }
                columns.push(&mut out, &values, row)?;
            }
        }
        Some("ascii") => {
            return read_ascii(body, count, fields.len(), &columns, "PCD");
        }
        other => {
            return Err(format!(
                "PCD DATA `{}` is not supported; use binary or ascii",
                other.unwrap_or("")
            ))
        }
    }
    Ok(out)
}

fn parse_all(words: &[String], key: &str) -> Result<Vec<usize>, String> {
    words
        .iter()
        .map(|w| {
            w.parse()
                .map_err(|_| format!("PCD {key}: `{w}` is not a whole number"))
        })
        .collect()
}
