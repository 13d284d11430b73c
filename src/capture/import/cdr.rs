//! A reader of ROS 2's CDR message encoding (OMG XCDR1 plain CDR): a 4-byte
//! encapsulation header (`00 01` little-endian, `00 00` big-endian), then
//! the fields in order, each aligned to its own size counted from the end
//! of the header; strings and sequences are a `u32` length then the items
//! (strings with their terminating NUL).
//!
//! Hand-written rather than the `cdr` crate (0.2.4, unreleased since 2021):
//! that crate allocates whatever length a sequence claims before checking
//! it against the input (a corrupt message can ask for 4 GiB), and copies
//! byte sequences item by item; a bag's image payload is read here as a
//! slice of the message, every length checked first.

/// A failure decoding one field: the field and what is wrong.
#[derive(Debug, Clone, PartialEq)]
pub struct CdrError {
    /// The field, e.g. `header.stamp.sec` or `data`.
    pub field: String,
    /// What is wrong.
    pub message: String,
}

impl std::fmt::Display for CdrError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "field `{}`: {}", self.field, self.message)
    }
}

/// Reads fields in order from one CDR-encoded message.
pub struct CdrReader<'a> {
    body: &'a [u8],
    pos: usize,
    little: bool,
}

fn err(field: &str, message: String) -> CdrError {
    CdrError {
        field: field.into(),
        message,
    }
}

impl<'a> CdrReader<'a> {
    /// A reader of `data`, checking its encapsulation header.
    pub fn new(data: &'a [u8]) -> Result<Self, CdrError> {
        let little = match data {
            [0, 1, _, _, ..] => true,
            [0, 0, _, _, ..] => false,
            [a, b, _, _, ..] => {
                return Err(err(
                    "encapsulation",
                    format!(
                        "kind {a:#04x} {b:#04x} is not plain CDR (only CDR_LE / CDR_BE are read)"
                    ),
                ));
            }
            _ => {
                return Err(err(
                    "encapsulation",
                    format!("message of {} bytes", data.len()),
                ));
            }
        };
        Ok(Self {
            body: &data[4..],
            pos: 0,
            little,
        })
    }

    /// The next `n` bytes after aligning to `align`.
    fn take(&mut self, field: &str, align: usize, n: usize) -> Result<&'a [u8], CdrError> {
        let start = self.pos.div_ceil(align) * align;
        let end = start.checked_add(n).filter(|e| *e <= self.body.len());
        let Some(end) = end else {
            return Err(err(
                field,
                format!(
                    "needs {n} bytes at offset {start}, the message has {}",
                    self.body.len()
                ),
            ));
        };
        self.pos = end;
        Ok(&self.body[start..end])
    }

    fn array<const N: usize>(&mut self, field: &str) -> Result<[u8; N], CdrError> {
        let mut a = [0u8; N];
        a.copy_from_slice(self.take(field, N, N)?);
        if self.little != cfg!(target_endian = "little") {
            a.reverse();
        }
        Ok(a)
    }

    /// An `uint8`.
    pub fn u8(&mut self, field: &str) -> Result<u8, CdrError> {
        Ok(self.take(field, 1, 1)?[0])
    }

    /// An `uint32`.
    pub fn u32(&mut self, field: &str) -> Result<u32, CdrError> {
        Ok(u32::from_ne_bytes(self.array(field)?))
    }

    /// An `int32`.
    pub fn i32(&mut self, field: &str) -> Result<i32, CdrError> {
        Ok(i32::from_ne_bytes(self.array(field)?))
    }

    /// A `float64`.
    pub fn f64(&mut self, field: &str) -> Result<f64, CdrError> {
        Ok(f64::from_ne_bytes(self.array(field)?))
    }

    /// A `sequence<uint8>`, as a slice of the message.
    pub fn bytes(&mut self, field: &str) -> Result<&'a [u8], CdrError> {
        let n = self.u32(field)? as usize;
        self.take(field, 1, n)
    }

    /// A `string` (UTF-8, NUL-terminated on the wire).
    pub fn string(&mut self, field: &str) -> Result<String, CdrError> {
        let raw = self.bytes(field)?;
        let text = raw.strip_suffix(&[0]).unwrap_or(raw);
        String::from_utf8(text.to_vec()).map_err(|e| err(field, format!("not UTF-8: {e}")))
    }

    /// A `sequence<string>`.
    pub fn strings(&mut self, field: &str) -> Result<Vec<String>, CdrError> {
        let n = self.u32(field)? as usize;
        // Each string takes at least its 4-byte length: refuse a count the
        // message cannot hold before allocating for it.
        self.check_count(field, n, 4)?;
        (0..n)
            .map(|i| self.string(&format!("{field}[{i}]")))
            .collect()
    }

    /// A `sequence<float64>`.
    pub fn f64s(&mut self, field: &str) -> Result<Vec<f64>, CdrError> {
        let n = self.u32(field)? as usize;
        self.check_count(field, n, 8)?;
        (0..n).map(|i| self.f64(&format!("{field}[{i}]"))).collect()
    }

    fn check_count(&self, field: &str, n: usize, min_size: usize) -> Result<(), CdrError> {
        let left = self.body.len() - self.pos;
        if n.saturating_mul(min_size) > left {
            return Err(err(
                field,
                format!("{n} items cannot fit in the {left} bytes left"),
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_aligned_fields_and_refuses_short_or_huge_lengths() {
        // LE: u8 7, pad to 4, u32 2, then string "ab\0" (len 3) ending at
        // body offset 15, one pad byte to 16, f64 1.5.
        let mut m = vec![0, 1, 0, 0, 7, 0, 0, 0, 2, 0, 0, 0];
        m.extend([3, 0, 0, 0, b'a', b'b', 0]);
        m.push(0);
        m.extend(1.5f64.to_le_bytes());
        let mut r = CdrReader::new(&m).unwrap();
        assert_eq!(r.u8("a").unwrap(), 7);
        assert_eq!(r.u32("b").unwrap(), 2);
        assert_eq!(r.string("c").unwrap(), "ab");
        assert_eq!(r.f64("d").unwrap(), 1.5);
        let e = r.u8("e").unwrap_err();
        assert_eq!(e.field, "e");
        // Big-endian header.
        let mut r = CdrReader::new(&[0, 0, 0, 0, 0, 0, 1, 2]).unwrap();
        assert_eq!(r.u32("x").unwrap(), 0x102);
        // A sequence claiming 2^32-1 items is refused, not allocated.
        let mut r = CdrReader::new(&[0, 1, 0, 0, 255, 255, 255, 255, 1, 2]).unwrap();
        let e = r.f64s("position").unwrap_err();
        assert!(e.to_string().contains("position"), "{e}");
        assert!(CdrReader::new(&[0, 3, 0, 0]).is_err());
    }
}
