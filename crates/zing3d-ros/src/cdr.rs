//! OMG CDR (XCDR1), the serialisation of ROS 2 messages: a 4-byte encapsulation header (big- or
//! little-endian), then fields aligned to their size counted from the end of the header.
//!
//! The reader never panics and never allocates more than the payload it is given: every length is
//! checked against the bytes left before it is used.

/// Reads CDR primitives in order from one message's payload.
#[derive(Debug, Clone)]
pub struct CdrReader<'a> {
    body: &'a [u8],
    pos: usize,
    little: bool,
}

/// What a read can fail with (the caller adds the topic and type).
pub type CdrResult<T> = std::result::Result<T, String>;

impl<'a> CdrReader<'a> {
    /// Starts reading a payload: checks its encapsulation header (plain CDR, either endianness).
    pub fn new(payload: &'a [u8]) -> CdrResult<Self> {
        if payload.len() < 4 {
            return Err(format!("{} bytes, shorter than the 4-byte CDR header", payload.len()));
        }
        let little = match (payload[0], payload[1]) {
            (0x00, 0x00) => false,
            (0x00, 0x01) => true,
            (a, b) => {
                return Err(format!(
                    "unsupported CDR encapsulation 0x{a:02x}{b:02x} (plain CDR, 0x0000 or 0x0001, is what ROS 2 writes)"
                ));
            }
        };
        Ok(Self { body: &payload[4..], pos: 0, little })
    }

    fn align(&mut self, n: usize) -> CdrResult<()> {
        let pad = (n - self.pos % n) % n;
        if self.pos + pad > self.body.len() {
            return Err(self.short(pad));
        }
        self.pos += pad;
        Ok(())
    }

    fn short(&self, wanted: usize) -> String {
        format!(
            "truncated: {wanted} bytes wanted at offset {}, {} left",
            self.pos,
            self.body.len().saturating_sub(self.pos)
        )
    }

    fn take(&mut self, n: usize) -> CdrResult<&'a [u8]> {
        let end = self.pos.checked_add(n).filter(|e| *e <= self.body.len()).ok_or_else(|| self.short(n))?;
        let s = &self.body[self.pos..end];
        self.pos = end;
        Ok(s)
    }

    fn fixed<const N: usize>(&mut self) -> CdrResult<[u8; N]> {
        self.align(N)?;
        let mut out = [0u8; N];
        out.copy_from_slice(self.take(N)?);
        if self.little != cfg!(target_endian = "little") {
            out.reverse();
        }
        Ok(out)
    }

    /// A `uint8` (also `byte`, `char`).
    pub fn u8(&mut self) -> CdrResult<u8> {
        Ok(self.take(1)?[0])
    }
    /// A `bool`.
    pub fn bool(&mut self) -> CdrResult<bool> {
        Ok(self.u8()? != 0)
    }
    /// A `uint32`.
    pub fn u32(&mut self) -> CdrResult<u32> {
        Ok(u32::from_ne_bytes(self.fixed()?))
    }
    /// An `int32`.
    pub fn i32(&mut self) -> CdrResult<i32> {
        Ok(i32::from_ne_bytes(self.fixed()?))
    }
    /// A `float32`.
    pub fn f32(&mut self) -> CdrResult<f32> {
        Ok(f32::from_ne_bytes(self.fixed()?))
    }
    /// A `float64`.
    pub fn f64(&mut self) -> CdrResult<f64> {
        Ok(f64::from_ne_bytes(self.fixed()?))
    }

    /// A sequence's element count, checked against the bytes left (each element takes at least
    /// `min_element_bytes`).
    pub fn count(&mut self, min_element_bytes: usize) -> CdrResult<usize> {
        let n = self.u32()? as usize;
        let left = self.body.len() - self.pos;
        if n.saturating_mul(min_element_bytes.max(1)) > left {
            return Err(format!("a sequence of {n} elements does not fit in the {left} bytes left"));
        }
        Ok(n)
    }

    /// A `string`: length with its terminating NUL, the bytes, the NUL. Invalid UTF-8 is replaced.
    pub fn string(&mut self) -> CdrResult<String> {
        let n = self.count(1)?;
        let bytes = self.take(n)?;
        let text = bytes.strip_suffix(&[0]).unwrap_or(bytes);
        Ok(String::from_utf8_lossy(text).into_owned())
    }

    /// A `uint8[]`, borrowed from the payload.
    pub fn bytes(&mut self) -> CdrResult<&'a [u8]> {
        let n = self.count(1)?;
        self.take(n)
    }

    /// A `float64[]`.
    pub fn f64_seq(&mut self) -> CdrResult<Vec<f64>> {
        let n = self.count(8)?;
        (0..n).map(|_| self.f64()).collect()
    }

    /// A `float64[N]`.
    pub fn f64_array<const N: usize>(&mut self) -> CdrResult<[f64; N]> {
        let mut out = [0.0; N];
        for v in &mut out {
            *v = self.f64()?;
        }
        Ok(out)
    }
}

/// Writes CDR little-endian, the encoding ROS 2 publishes.
#[derive(Debug, Clone)]
pub struct CdrWriter {
    buf: Vec<u8>,
}

impl Default for CdrWriter {
    fn default() -> Self {
        Self::new()
    }
}

impl CdrWriter {
    /// A payload with its CDR_LE header.
    pub fn new() -> Self {
        Self { buf: vec![0x00, 0x01, 0x00, 0x00] }
    }

    fn align(&mut self, n: usize) {
        let pos = self.buf.len() - 4;
        let pad = (n - pos % n) % n;
        self.buf.resize(self.buf.len() + pad, 0);
    }

    /// A `uint8`.
    pub fn u8(&mut self, v: u8) {
        self.buf.push(v);
    }
    /// A `bool`.
    pub fn bool(&mut self, v: bool) {
        self.buf.push(u8::from(v));
    }
    /// A `uint32`.
    pub fn u32(&mut self, v: u32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    /// An `int32`.
    pub fn i32(&mut self, v: i32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    /// A `float32`.
    pub fn f32(&mut self, v: f32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    /// A `float64`.
    pub fn f64(&mut self, v: f64) {
        self.align(8);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    /// A sequence's element count.
    pub fn count(&mut self, n: usize) {
        self.u32(u32::try_from(n).unwrap_or(u32::MAX));
    }
    /// A `string`.
    pub fn string(&mut self, s: &str) {
        self.count(s.len() + 1);
        self.buf.extend_from_slice(s.as_bytes());
        self.buf.push(0);
    }
    /// A `uint8[]`.
    pub fn bytes(&mut self, b: &[u8]) {
        self.count(b.len());
        self.buf.extend_from_slice(b);
    }
    /// The payload.
    pub fn finish(self) -> Vec<u8> {
        self.buf
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn what_the_writer_writes_the_reader_reads_with_alignment_counted_after_the_header() {
        let mut w = CdrWriter::new();
        w.u8(7);
        w.f64(1.5);
        w.string("map");
        w.u32(42);
        w.bytes(&[1, 2, 3]);
        w.f32(-2.0);
        let payload = w.finish();
        // u8 at 0, f64 aligned to 8, string length at 16.
        assert_eq!(&payload[4..5], &[7]);
        assert_eq!(&payload[12..20], &1.5f64.to_le_bytes());
        let mut r = CdrReader::new(&payload).expect("header");
        assert_eq!(r.u8(), Ok(7));
        assert_eq!(r.f64(), Ok(1.5));
        assert_eq!(r.string().as_deref(), Ok("map"));
        assert_eq!(r.u32(), Ok(42));
        assert_eq!(r.bytes(), Ok(&[1u8, 2, 3][..]));
        assert_eq!(r.f32(), Ok(-2.0));
        assert!(r.u8().is_err(), "nothing is left");
    }

    #[test]
    fn big_endian_payloads_read_the_same_values() {
        let mut payload = vec![0x00, 0x00, 0x00, 0x00];
        payload.extend_from_slice(&7u32.to_be_bytes());
        payload.extend_from_slice(&[0; 4]);
        payload.extend_from_slice(&2.5f64.to_be_bytes());
        let mut r = CdrReader::new(&payload).expect("header");
        assert_eq!(r.u32(), Ok(7));
        assert_eq!(r.f64(), Ok(2.5));
    }

    #[test]
    fn a_huge_count_or_a_short_payload_is_an_error_not_an_allocation() {
        let mut w = CdrWriter::new();
        w.u32(u32::MAX);
        let payload = w.finish();
        assert!(CdrReader::new(&payload).expect("header").bytes().is_err());
        assert!(CdrReader::new(&payload).expect("header").f64_seq().is_err());
        assert!(CdrReader::new(&[0, 1]).is_err());
        assert!(CdrReader::new(&[9, 9, 0, 0]).is_err());
        assert!(CdrReader::new(&[0, 3, 0, 0]).is_err(), "a parameter list is not read as plain CDR");
    }
}
