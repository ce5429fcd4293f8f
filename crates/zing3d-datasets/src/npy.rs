//! A small reader for NumPy `.npy` files (format versions 1-3, C order), as written by habitat-sim's
//! sensor dumps: `uint8` colour (H x W x 3 or 4), `float32` depth (H x W) and `uint32` instance ids.
//!
//! Format: the magic `\x93NUMPY`, a version byte pair, a little-endian header length (`u16` in version 1,
//! `u32` after), then a Python dict literal with `descr`, `fortran_order` and `shape`, then raw data
//! (<https://numpy.org/doc/stable/reference/generated/numpy.lib.format.html>).

use std::path::Path;

use crate::error::{DatasetError, Result, io_err, parse_err};

/// The element data of an array, converted to native endianness.
#[derive(Debug, Clone, PartialEq)]
pub enum NpyData {
    /// `|u1`
    U8(Vec<u8>),
    /// `<u2` / `>u2`
    U16(Vec<u16>),
    /// `<u4` / `>u4`
    U32(Vec<u32>),
    /// `<i4` / `>i4`
    I32(Vec<i32>),
    /// `<f4` / `>f4`
    F32(Vec<f32>),
    /// `<f8` / `>f8`
    F64(Vec<f64>),
}

/// A decoded array: its shape (row-major) and data.
#[derive(Debug, Clone, PartialEq)]
pub struct NpyArray {
    /// Dimensions, outermost first.
    pub shape: Vec<usize>,
    /// Elements in C order.
    pub data: NpyData,
}

/// Reads and decodes an `.npy` file.
pub fn read_npy(path: &Path) -> Result<NpyArray> {
    let bytes = std::fs::read(crate::confine::checked(path)?).map_err(io_err(path))?;
    parse_npy(&bytes).map_err(|m| parse_err(path, None, m))
}

/// Decodes `.npy` bytes; the error is a message (the caller adds the file name).
pub fn parse_npy(bytes: &[u8]) -> std::result::Result<NpyArray, String> {
    if bytes.len() < 10 || &bytes[..6] != b"\x93NUMPY" {
        return Err("not a .npy file (bad magic)".into());
    }
    let major = bytes[6];
    let (header_len, start): (usize, usize) = match major {
        1 => (usize::from(u16::from_le_bytes([bytes[8], bytes[9]])), 10),
        2 | 3 => {
            if bytes.len() < 12 {
                return Err("truncated header".into());
            }
            (u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize, 12)
        }
        v => return Err(format!("unsupported .npy version {v}")),
    };
    let header_end = start.checked_add(header_len).filter(|&e| e <= bytes.len()).ok_or("truncated header")?;
    let header = std::str::from_utf8(&bytes[start..header_end]).map_err(|_| "header is not text")?;
    let descr = dict_value(header, "descr").ok_or("header lacks 'descr'")?;
    let descr = descr.trim_matches(|c| c == '\'' || c == '"');
    let fortran = dict_value(header, "fortran_order").ok_or("header lacks 'fortran_order'")?;
    if fortran.trim() != "False" {
        return Err("Fortran-order arrays are not supported".into());
    }
    let shape_text = dict_value(header, "shape").ok_or("header lacks 'shape'")?;
    let shape: Vec<usize> = shape_text
        .trim_matches(|c| c == '(' || c == ')')
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| s.parse::<usize>().map_err(|_| format!("bad shape {shape_text:?}")))
        .collect::<std::result::Result<_, _>>()?;
    let count = shape.iter().try_fold(1usize, |a, &d| a.checked_mul(d)).ok_or("shape overflows")?;
    let body = &bytes[header_end..];
    // The byte-order character is ASCII in any valid file; a non-ASCII first character is refused.
    let (endian, kind) = descr.split_at(descr.chars().next().map_or(0, char::len_utf8));
    let little = match endian {
        "<" | "|" | "=" => true,
        ">" => false,
        _ => return Err(format!("unsupported dtype {descr:?}")),
    };
    macro_rules! decode {
        ($t:ty, $n:expr, $variant:ident) => {{
            let need = count.checked_mul($n).ok_or("size overflows")?;
            if body.len() < need {
                return Err(format!(
                    "data truncated: {} bytes for {} elements of {}",
                    body.len(),
                    count,
                    descr
                ));
            }
            let v: Vec<$t> = body[..need]
                .chunks_exact($n)
                .map(|c| {
                    let mut a = [0u8; $n];
                    a.copy_from_slice(c);
                    if little { <$t>::from_le_bytes(a) } else { <$t>::from_be_bytes(a) }
                })
                .collect();
            NpyData::$variant(v)
        }};
    }
    let data = match kind {
        "u1" | "b1" => decode!(u8, 1, U8),
        "u2" => decode!(u16, 2, U16),
        "u4" => decode!(u32, 4, U32),
        "i4" => decode!(i32, 4, I32),
        "f4" => decode!(f32, 4, F32),
        "f8" => decode!(f64, 8, F64),
        _ => return Err(format!("unsupported dtype {descr:?}")),
    };
    Ok(NpyArray { shape, data })
}

/// Extracts the raw text of `key`'s value from a Python dict literal.
fn dict_value<'a>(header: &'a str, key: &str) -> Option<&'a str> {
    let needle_a = format!("'{key}':");
    let needle_b = format!("\"{key}\":");
    let at = header
        .find(&needle_a)
        .map(|i| i + needle_a.len())
        .or_else(|| header.find(&needle_b).map(|i| i + needle_b.len()))?;
    let rest = header[at..].trim_start();
    let end = if rest.starts_with('(') {
        rest.find(')').map(|i| i + 1)?
    } else {
        rest.find([',', '}']).unwrap_or(rest.len())
    };
    Some(&rest[..end])
}

impl NpyArray {
    /// The array as `f32`, converting integer types; used for depth.
    pub fn to_f32(&self) -> Vec<f32> {
        match &self.data {
            NpyData::U8(v) => v.iter().map(|&x| f32::from(x)).collect(),
            NpyData::U16(v) => v.iter().map(|&x| f32::from(x)).collect(),
            NpyData::U32(v) => v.iter().map(|&x| x as f32).collect(),
            NpyData::I32(v) => v.iter().map(|&x| x as f32).collect(),
            NpyData::F32(v) => v.clone(),
            NpyData::F64(v) => v.iter().map(|&x| x as f32).collect(),
        }
    }

    pub(crate) fn expect_2d(&self, path: &Path) -> Result<(u32, u32)> {
        let (w, h) = self.shape_2d().map_err(|message| DatasetError::Parse {
            path: path.into(),
            line: None,
            message,
        })?;
        match (u32::try_from(w), u32::try_from(h)) {
            (Ok(w), Ok(h)) => Ok((w, h)),
            _ => Err(parse_err(path, None, format!("array of {w}x{h} is too large for an image"))),
        }
    }

    /// Width and height of an H x W (or H x W x 1) array.
    pub(crate) fn shape_2d(&self) -> std::result::Result<(usize, usize), String> {
        match self.shape.as_slice() {
            [h, w] | [h, w, 1] => Ok((*w, *h)),
            s => Err(format!("expected an H x W array, got shape {s:?}")),
        }
    }
}

#[cfg(test)]
pub(crate) fn encode_npy(descr: &str, shape: &[usize], data: &[u8]) -> Vec<u8> {
    let dims: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
    let shape_text =
        if dims.len() == 1 { format!("({},)", dims[0]) } else { format!("({})", dims.join(", ")) };
    let mut header = format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {shape_text}, }}");
    while (10 + header.len() + 1) % 64 != 0 {
        header.push(' ');
    }
    header.push('\n');
    let mut out = b"\x93NUMPY\x01\x00".to_vec();
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    out.extend_from_slice(data);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_f32_and_u8() {
        let data: Vec<u8> = [1.5f32, -2.0, 0.0, 7.25].iter().flat_map(|v| v.to_le_bytes()).collect();
        let a = parse_npy(&encode_npy("<f4", &[2, 2], &data)).unwrap();
        assert_eq!(a.shape, vec![2, 2]);
        assert_eq!(a.data, NpyData::F32(vec![1.5, -2.0, 0.0, 7.25]));
        let b = parse_npy(&encode_npy("|u1", &[1, 2, 3], &[1, 2, 3, 4, 5, 6])).unwrap();
        assert_eq!(b.shape, vec![1, 2, 3]);
        let big: Vec<u8> = [1u32, 70000].iter().flat_map(|v| v.to_be_bytes()).collect();
        assert_eq!(parse_npy(&encode_npy(">u4", &[2], &big)).unwrap().data, NpyData::U32(vec![1, 70000]));
    }

    #[test]
    fn corrupt_files_are_errors() {
        assert!(parse_npy(b"hello").is_err());
        let data: Vec<u8> = [1.5f32].iter().flat_map(|v| v.to_le_bytes()).collect();
        assert!(parse_npy(&encode_npy("<f4", &[2, 2], &data)).unwrap_err().contains("truncated"));
        assert!(parse_npy(&encode_npy("<c16", &[1], &[0; 16])).is_err());
        let mut bad = encode_npy("<f4", &[1], &data);
        bad[8] = 0xff; // header length past the end
        assert!(parse_npy(&bad).is_err());
    }

    #[test]
    fn a_dtype_starting_with_a_multibyte_character_is_an_error_not_a_panic() {
        // Found by the npy fuzz target: the byte-order split landed inside a two-byte character.
        let err = parse_npy(&encode_npy("\u{642}u1", &[1], &[0])).unwrap_err();
        assert!(err.contains("unsupported dtype"), "{err}");
    }
}
