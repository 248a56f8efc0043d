//! PLY: `x y z` double, `surface` uchar, then every joint column (`q_<joint>`, and the
//! youBot's `theta1..theta4`) double; binary little-endian or ASCII.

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
    let format = match encoding {
        Encoding::Binary => "binary_little_endian",
        Encoding::Ascii => "ascii",
    };
    writeln!(out, "ply\nformat {format} 1.0")?;
    for c in header_comments(cloud) {
        writeln!(out, "comment {c}")?;
    }
    writeln!(out, "element vertex {}", cloud.len())?;
    for p in ["x", "y", "z"] {
        writeln!(out, "property double {p}")?;
    }
    writeln!(out, "property uchar surface")?;
    for p in column_names(cloud) {
        writeln!(out, "property double {p}")?;
    }
    writeln!(out, "end_header")?;
    let (pos, srf) = (cloud.positions(), cloud.surfaces());
    let columns = cloud.joint_columns().len();
    let mut values = vec![0.0; columns];
    let mut record = vec![0u8; 25 + 8 * columns];
    for i in 0..cloud.len() {
        for (k, v) in values.iter_mut().enumerate() {
            *v = cloud.column_value(i, k);
        }
        match encoding {
            Encoding::Binary => {
                for k in 0..3 {
                    record[8 * k..8 * k + 8].copy_from_slice(&pos[i][k].to_le_bytes());
                }
                record[24] = srf[i].code();
                for (k, v) in values.iter().enumerate() {
                    record[25 + 8 * k..33 + 8 * k].copy_from_slice(&v.to_le_bytes());
                }
                out.write_all(&record)?;
            }
            Encoding::Ascii => {
                let p = pos[i];
                write_ascii_row(out, [p[0], p[1], p[2]], srf[i].code(), &values)?;
            }
        }
    }
    Ok(())
}

#[derive(Copy, Clone, Debug)]
enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl Scalar {
    fn parse(name: &str) -> Option<Scalar> {
        Some(match name {
            "char" | "int8" => Scalar::I8,
            "uchar" | "uint8" => Scalar::U8,
            "short" | "int16" => Scalar::I16,
            "ushort" | "uint16" => Scalar::U16,
            "int" | "int32" => Scalar::I32,
            "uint" | "uint32" => Scalar::U32,
            "float" | "float32" => Scalar::F32,
            "double" | "float64" => Scalar::F64,
            _ => return None,
        })
    }

    fn size(self) -> usize {
        match self {
            Scalar::I8 | Scalar::U8 => 1,
            Scalar::I16 | Scalar::U16 => 2,
            Scalar::I32 | Scalar::U32 | Scalar::F32 => 4,
            Scalar::F64 => 8,
        }
    }

    fn read_le(self, b: &[u8]) -> f64 {
        match self {
            Scalar::I8 => b[0] as i8 as f64,
            Scalar::U8 => b[0] as f64,
            Scalar::I16 => i16::from_le_bytes([b[0], b[1]]) as f64,
            Scalar::U16 => u16::from_le_bytes([b[0], b[1]]) as f64,
            Scalar::I32 => i32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
            Scalar::U32 => u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
            Scalar::F32 => f32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
            Scalar::F64 => f64::from_le_bytes(b[..8].try_into().expect("8 bytes")),
        }
    }
}

pub(super) fn read(bytes: &[u8]) -> Result<CloudFile, String> {
    let end = find_subslice(bytes, b"end_header").ok_or("not a PLY file: no `end_header`")?;
    let mut body = end + "end_header".len();
    if bytes.get(body) == Some(&b'\r') {
        body += 1;
    }
    if bytes.get(body) != Some(&b'\n') {
        return Err("malformed PLY header: `end_header` not followed by a newline".into());
    }
    body += 1;
    let header = std::str::from_utf8(&bytes[..end]).map_err(|_| "PLY header is not text")?;
    let mut lines = header.lines();
    if lines.next().map(str::trim) != Some("ply") {
        return Err("not a PLY file: it does not start with `ply`".into());
    }
    let mut binary = None;
    let mut vertices = None;
    let mut props: Vec<(String, Scalar)> = Vec::new();
    let mut in_vertex = false;
    let mut element_before_vertex = false;
    for line in lines {
        let words: Vec<&str> = line.split_whitespace().collect();
        match words.as_slice() {
            ["format", "ascii", _] => binary = Some(false),
            ["format", "binary_little_endian", _] => binary = Some(true),
            ["format", other, _] => {
                return Err(format!(
                    "PLY format `{other}` is not supported; write binary_little_endian or ascii"
                ))
            }
            ["comment", ..] | ["obj_info", ..] | [] => {}
            ["element", "vertex", count] => {
                if vertices.is_some() {
                    return Err("two vertex elements".into());
                }
                if element_before_vertex {
                    return Err("vertex must be the first element".into());
                }
                vertices = Some(
                    count
                        .parse::<usize>()
                        .map_err(|_| format!("bad vertex count `{count}`"))?,
                );
                in_vertex = true;
            }
            ["element", _, count] => {
                if count.parse::<usize>().ok() != Some(0) && vertices.is_none() {
                    element_before_vertex = true;
                }
                in_vertex = false;
            }
            ["property", "list", ..] if in_vertex => {
                return Err("list properties on vertices are not supported".into())
            }
            ["property", ty, name] if in_vertex => {
                let ty = Scalar::parse(ty).ok_or_else(|| format!("unknown PLY type `{ty}`"))?;
                props.push((name.to_string(), ty));
            }
            ["property", ..] => {}
            _ => return Err(format!("unexpected PLY header line `{line}`")),
        }
    }
    let binary = binary.ok_or("PLY header has no format line")?;
    let count = vertices.ok_or("PLY header has no vertex element")?;
    let names: Vec<String> = props.iter().map(|(n, _)| n.clone()).collect();
    let columns = Columns::find(&names)?;
    let data = &bytes[body..];
    let mut out = columns.file(count.min(data.len() / 8 + 1));
    let mut values = vec![0.0; props.len()];
    if binary {
        let stride: usize = props.iter().map(|(_, t)| t.size()).sum();
        if data.len() < stride.saturating_mul(count) {
            return Err(format!(
                "truncated: header says {count} points of {stride} bytes, the file has {} bytes of data",
                data.len()
            ));
        }
        for row in 0..count {
            let mut at = row * stride;
            for (v, (_, t)) in values.iter_mut().zip(&props) {
                *v = t.read_le(&data[at..]);
                at += t.size();
            }
            columns.push(&mut out, &values, row)?;
        }
    } else {
        return read_ascii(data, count, props.len(), &columns, "PLY");
    }
    Ok(out)
}
