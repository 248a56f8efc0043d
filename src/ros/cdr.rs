//! OMG CDR, as ROS 2 serializes its messages (XCDR1, little-endian on write): a 4-byte
//! encapsulation header, then every primitive aligned to its size from the end of that
//! header; strings as a `u32` length counting a closing NUL, then the bytes and the NUL;
//! sequences as a `u32` count, then the elements.

/// Writes one message.
#[derive(Debug, Clone)]
pub struct CdrWriter {
    buf: Vec<u8>,
}

impl Default for CdrWriter {
    fn default() -> Self {
        CdrWriter::new()
    }
}

impl CdrWriter {
    /// An empty little-endian message (`CDR_LE` encapsulation).
    pub fn new() -> CdrWriter {
        CdrWriter {
            buf: vec![0x00, 0x01, 0x00, 0x00],
        }
    }

    fn align(&mut self, n: usize) {
        while (self.buf.len() - 4) % n != 0 {
            self.buf.push(0);
        }
    }

    /// A `uint8` (or `byte`, `char`).
    pub fn u8(&mut self, v: u8) {
        self.buf.push(v);
    }

    /// A `bool`.
    pub fn bool(&mut self, v: bool) {
        self.buf.push(u8::from(v));
    }

    /// An `int32`.
    pub fn i32(&mut self, v: i32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    /// A `uint32`.
    pub fn u32(&mut self, v: u32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    /// A `float64`.
    pub fn f64(&mut self, v: f64) {
        self.align(8);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    /// A `string`.
    pub fn string(&mut self, s: &str) {
        self.u32(s.len() as u32 + 1);
        self.buf.extend_from_slice(s.as_bytes());
        self.buf.push(0);
    }

    /// The length of a sequence that follows.
    pub fn len(&mut self, n: usize) {
        self.u32(n as u32);
    }

    /// A `uint8[]` (its length, then the bytes).
    pub fn bytes(&mut self, b: &[u8]) {
        self.len(b.len());
        self.buf.extend_from_slice(b);
    }

    /// The serialized message.
    pub fn finish(self) -> Vec<u8> {
        self.buf
    }
}

/// Reads one message; every read checks the bounds.
#[derive(Debug, Clone)]
pub struct CdrReader<'a> {
    data: &'a [u8],
    at: usize,
    little: bool,
}

impl<'a> CdrReader<'a> {
    /// A reader over a serialized message (`CDR_LE` or `CDR_BE` encapsulation).
    pub fn new(data: &'a [u8]) -> Result<CdrReader<'a>, String> {
        let little = match data.get(..2) {
            Some([0x00, 0x01]) => true,
            Some([0x00, 0x00]) => false,
            Some(other) => {
                return Err(format!(
                    "not a CDR message: encapsulation {:02x} {:02x} (expected 00 01, little-endian CDR)",
                    other[0], other[1]
                ))
            }
            None => return Err("empty message".into()),
        };
        if data.len() < 4 {
            return Err("message shorter than its CDR header".into());
        }
        Ok(CdrReader {
            data,
            at: 4,
            little,
        })
    }

    fn take(&mut self, n: usize, align: usize) -> Result<&'a [u8], String> {
        while (self.at - 4) % align != 0 {
            self.at += 1;
        }
        let end = self.at.checked_add(n).filter(|&e| e <= self.data.len());
        let Some(end) = end else {
            return Err(format!(
                "message ends early: {} bytes, a field wanted {} more at byte {}",
                self.data.len(),
                n,
                self.at
            ));
        };
        let out = &self.data[self.at..end];
        self.at = end;
        Ok(out)
    }

    /// The next `N` bytes, aligned to `N`, in little-endian order whatever the message's.
    fn word<const N: usize>(&mut self) -> Result<[u8; N], String> {
        let mut b = [0u8; N];
        b.copy_from_slice(self.take(N, N)?);
        if !self.little {
            b.reverse();
        }
        Ok(b)
    }

    /// A `uint32`.
    pub fn u32(&mut self) -> Result<u32, String> {
        Ok(u32::from_le_bytes(self.word()?))
    }

    /// An `int32`.
    pub fn i32(&mut self) -> Result<i32, String> {
        Ok(i32::from_le_bytes(self.word()?))
    }

    /// A `float64`.
    pub fn f64(&mut self) -> Result<f64, String> {
        Ok(f64::from_le_bytes(self.word()?))
    }

    /// A `bool` (one byte, 0 or 1).
    pub fn bool(&mut self) -> Result<bool, String> {
        match self.take(1, 1)?[0] {
            0 => Ok(false),
            1 => Ok(true),
            other => Err(format!("a bool is {other}, not 0 or 1")),
        }
    }

    /// A `string`.
    pub fn string(&mut self) -> Result<String, String> {
        let n = self.u32()? as usize;
        let b = self.take(n, 1)?;
        let text = b.strip_suffix(&[0]).unwrap_or(b);
        String::from_utf8(text.to_vec()).map_err(|_| "a string is not UTF-8".to_string())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn alignment_counts_from_after_the_header() {
        // A std_msgs/Header then a float64, as ROS 2 lays out geometry_msgs/PointStamped:
        // sec, nanosec, frame_id "ab" (length 3 with the NUL), then padding to 8.
        let mut w = CdrWriter::new();
        w.i32(7);
        w.u32(9);
        w.string("ab");
        w.f64(1.5);
        let bytes = w.finish();
        let mut expected = vec![
            0, 1, 0, 0, 7, 0, 0, 0, 9, 0, 0, 0, 3, 0, 0, 0, b'a', b'b', 0,
        ];
        expected.push(0); // 15 bytes after the header: one of padding to 8-align the float64
        expected.extend(1.5f64.to_le_bytes());
        assert_eq!(bytes, expected);
        let mut r = CdrReader::new(&bytes).unwrap();
        assert_eq!(
            (r.i32().unwrap(), r.u32().unwrap(), r.string().unwrap()),
            (7, 9, "ab".to_string())
        );
        assert_eq!(r.f64().unwrap(), 1.5);
        assert!(r.f64().is_err(), "reading past the end is an error");
    }

    #[test]
    fn a_big_endian_message_reads_the_same_values() {
        // Header 00 00 (big-endian CDR): an int32, a uint32, then a float64 aligned to 8.
        let mut bytes = vec![0, 0, 0, 0];
        bytes.extend((-7i32).to_be_bytes());
        bytes.extend(9u32.to_be_bytes());
        bytes.extend((-1.25f64).to_be_bytes());
        let mut r = CdrReader::new(&bytes).unwrap();
        assert_eq!((r.i32().unwrap(), r.u32().unwrap()), (-7, 9));
        assert_eq!(r.f64().unwrap(), -1.25);
        assert!(r.u32().is_err(), "reading past the end is an error");
    }

    #[test]
    fn any_bytes_give_an_error_or_values_never_a_panic() {
        for len in 0..24 {
            let bytes: Vec<u8> = (0..len).map(|i| if i == 1 { 1 } else { 0xff }).collect();
            if let Ok(mut r) = CdrReader::new(&bytes) {
                let _ = r.string();
                let _ = r.f64();
            }
        }
    }
}
