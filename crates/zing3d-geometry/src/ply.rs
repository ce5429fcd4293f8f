//! PLY: the one writer (binary little-endian or ASCII) and a reader of binary (either endianness) and
//! ASCII files.
//!
//! Clouds are written as one `vertex` element with `float x, y, z` and, when the cloud has colour,
//! `uchar red, green, blue`: the layout MeshLab, CloudCompare and Open3D read ([`write_ply`]). The
//! graph's export adds `int` vertex properties and an `edge` element ([`write_ply_content`]). The
//! reader takes the vertex element of any PLY (other properties and elements are skipped), so meshes
//! load as their vertices.
use std::io::{BufRead, Read, Write};

use nalgebra::Point3;

use crate::cloud::PointCloud;
use crate::error::{GeometryError, Result};

/// How a written PLY file encodes its elements.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum PlyEncoding {
    /// `format ascii 1.0`: one line per element row.
    Ascii,
    /// `format binary_little_endian 1.0`.
    #[default]
    BinaryLittleEndian,
}

/// What [`write_ply_content`] writes: a `vertex` element (`float x y z`, optionally `uchar red green
/// blue`, then any `int` properties, in that order) and optionally an `edge` element (`int vertex1
/// vertex2`).
#[derive(Debug, Clone, Copy, Default)]
pub struct PlyContent<'a> {
    /// Vertex positions.
    pub points: &'a [Point3<f32>],
    /// Vertex colours, one per point, when the file has colour properties.
    pub colors: Option<&'a [[u8; 3]]>,
    /// More `int` vertex properties: a name and one value per point each.
    pub int_properties: &'a [(&'a str, &'a [i32])],
    /// An `edge` element, written when given (even with no rows).
    pub edges: Option<&'a [[i32; 2]]>,
}

/// Writes a cloud as binary little-endian PLY. `comment` lines go into the header (no newlines allowed).
pub fn write_ply<W: Write>(out: W, cloud: &PointCloud, comments: &[&str]) -> Result<()> {
    let content = PlyContent {
        points: &cloud.points,
        colors: cloud.has_colors().then_some(&cloud.colors[..]),
        ..PlyContent::default()
    };
    write_ply_content(out, &content, PlyEncoding::BinaryLittleEndian, comments)
}

/// Writes vertices (and edges) as PLY, the one PLY writer of zing3d: clouds ([`write_ply`]) and the
/// graph's export (object ids, box edges) both go through it.
///
/// Fails, writing nothing, when a colour or property list does not have one value per point, a
/// property name is not a single word, or a comment holds a newline.
pub fn write_ply_content<W: Write>(
    out: W,
    content: &PlyContent<'_>,
    encoding: PlyEncoding,
    comments: &[&str],
) -> Result<()> {
    let n = content.points.len();
    if content.colors.is_some_and(|c| c.len() != n) {
        return Err(GeometryError::Ply(format!(
            "{} colours for {n} points",
            content.colors.map_or(0, <[_]>::len)
        )));
    }
    for (name, values) in content.int_properties {
        if values.len() != n {
            return Err(GeometryError::Ply(format!("{} values of {name} for {n} points", values.len())));
        }
        if name.is_empty() || name.chars().any(|c| c.is_whitespace() || c.is_control()) {
            return Err(GeometryError::Ply(format!("property name {name:?} is not one word")));
        }
    }
    let format = match encoding {
        PlyEncoding::Ascii => "ascii",
        PlyEncoding::BinaryLittleEndian => "binary_little_endian",
    };
    let mut header = format!("ply\nformat {format} 1.0\n");
    for c in comments {
        if c.contains('\n') || c.contains('\r') {
            return Err(GeometryError::Ply("comment contains a newline".into()));
        }
        header.push_str(&format!("comment {c}\n"));
    }
    header.push_str(&format!("element vertex {n}\nproperty float x\nproperty float y\nproperty float z\n"));
    if content.colors.is_some() {
        header.push_str("property uchar red\nproperty uchar green\nproperty uchar blue\n");
    }
    for (name, _) in content.int_properties {
        header.push_str(&format!("property int {name}\n"));
    }
    if let Some(edges) = content.edges {
        header
            .push_str(&format!("element edge {}\nproperty int vertex1\nproperty int vertex2\n", edges.len()));
    }
    header.push_str("end_header\n");
    let mut out = std::io::BufWriter::new(out);
    out.write_all(header.as_bytes())?;
    let edges = content.edges.unwrap_or_default();
    match encoding {
        PlyEncoding::Ascii => {
            for (i, p) in content.points.iter().enumerate() {
                write!(out, "{} {} {}", p.x, p.y, p.z)?;
                if let Some(c) = content.colors {
                    write!(out, " {} {} {}", c[i][0], c[i][1], c[i][2])?;
                }
                for (_, values) in content.int_properties {
                    write!(out, " {}", values[i])?;
                }
                writeln!(out)?;
            }
            for [a, b] in edges {
                writeln!(out, "{a} {b}")?;
            }
        }
        PlyEncoding::BinaryLittleEndian => {
            let stride = 12 + if content.colors.is_some() { 3 } else { 0 } + 4 * content.int_properties.len();
            let mut buf = Vec::with_capacity(stride * n + 8 * edges.len());
            for (i, p) in content.points.iter().enumerate() {
                buf.extend_from_slice(&p.x.to_le_bytes());
                buf.extend_from_slice(&p.y.to_le_bytes());
                buf.extend_from_slice(&p.z.to_le_bytes());
                if let Some(c) = content.colors {
                    buf.extend_from_slice(&c[i]);
                }
                for (_, values) in content.int_properties {
                    buf.extend_from_slice(&values[i].to_le_bytes());
                }
            }
            for [a, b] in edges {
                buf.extend_from_slice(&a.to_le_bytes());
                buf.extend_from_slice(&b.to_le_bytes());
            }
            out.write_all(&buf)?;
        }
    }
    out.flush()?;
    Ok(())
}

#[derive(Debug, Clone, Copy, PartialEq)]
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
    fn parse(s: &str) -> Result<Self> {
        Ok(match s {
            "char" | "int8" => Self::I8,
            "uchar" | "uint8" => Self::U8,
            "short" | "int16" => Self::I16,
            "ushort" | "uint16" => Self::U16,
            "int" | "int32" => Self::I32,
            "uint" | "uint32" => Self::U32,
            "float" | "float32" => Self::F32,
            "double" | "float64" => Self::F64,
            other => return Err(GeometryError::Ply(format!("unknown scalar type {other:?}"))),
        })
    }
    fn size(self) -> usize {
        match self {
            Self::I8 | Self::U8 => 1,
            Self::I16 | Self::U16 => 2,
            Self::I32 | Self::U32 | Self::F32 => 4,
            Self::F64 => 8,
        }
    }
    fn read(self, b: &[u8], le: bool) -> f64 {
        macro_rules! num {
            ($t:ty, $n:expr) => {{
                let mut a = [0u8; $n];
                a.copy_from_slice(&b[..$n]);
                (if le { <$t>::from_le_bytes(a) } else { <$t>::from_be_bytes(a) }) as f64
            }};
        }
        match self {
            Self::I8 => f64::from(b[0] as i8),
            Self::U8 => f64::from(b[0]),
            Self::I16 => num!(i16, 2),
            Self::U16 => num!(u16, 2),
            Self::I32 => num!(i32, 4),
            Self::U32 => num!(u32, 4),
            Self::F32 => num!(f32, 4),
            Self::F64 => num!(f64, 8),
        }
    }
}

#[derive(Debug)]
enum Property {
    Scalar { name: String, ty: Scalar },
    List { count: Scalar, item: Scalar },
}

#[derive(Debug)]
struct Element {
    name: String,
    count: usize,
    properties: Vec<Property>,
}

#[derive(Debug, PartialEq)]
enum Encoding {
    Ascii,
    BinaryLe,
    BinaryBe,
}

/// Hard cap on a header's vertex count, to refuse absurd allocations from corrupt files.
const MAX_PLY_VERTICES: usize = 500_000_000;
/// Most points reserved before any arrives: a header's count is not trusted for memory, so a cloud
/// larger than this grows as its vertices are actually read.
const MAX_UP_FRONT_POINTS: usize = 1 << 20;

impl Element {
    /// Fewest bytes one binary row of this element takes (lists count their length field only).
    fn min_binary_row_bytes(&self) -> usize {
        self.properties
            .iter()
            .map(|p| match p {
                Property::Scalar { ty, .. } => ty.size(),
                Property::List { count, .. } => count.size(),
            })
            .sum()
    }
}

/// Reads the vertices (and colours, when present as `red green blue`) of a PLY stream.
///
/// Header counts are checked, not trusted: a vertex count over 500 million, or binary rows adding up to
/// more bytes than can be addressed, is an error before the body is read; at most 2^20 points are
/// reserved ahead of the data, the cloud growing as vertices actually arrive, so a body shorter than its
/// header claims is a "truncated" error (naming the vertex) rather than a huge allocation. Lists are
/// skipped without allocating from their length fields, and elements of zero-byte rows cost no reads.
pub fn read_ply<R: BufRead>(mut input: R) -> Result<PointCloud> {
    let (encoding, elements) = read_header(&mut input)?;
    let Some(vertex_at) = elements.iter().position(|e| e.name == "vertex") else {
        return Ok(PointCloud::new());
    };
    let mut declared_bytes = 0usize;
    for element in &elements[..=vertex_at] {
        if element.name == "vertex" && element.count > MAX_PLY_VERTICES {
            return Err(GeometryError::Ply(format!(
                "{} vertices is beyond the supported maximum of {MAX_PLY_VERTICES}",
                element.count
            )));
        }
        if encoding != Encoding::Ascii {
            declared_bytes = element
                .count
                .checked_mul(element.min_binary_row_bytes())
                .and_then(|bytes| declared_bytes.checked_add(bytes))
                .ok_or_else(|| {
                    GeometryError::Ply(format!(
                        "the header declares more data than can be addressed (at element {} of {} rows)",
                        element.name, element.count
                    ))
                })?;
        }
    }
    let mut cloud = PointCloud::new();
    for element in &elements[..=vertex_at] {
        let is_vertex = element.name == "vertex";
        if !is_vertex {
            skip_element(&mut input, &encoding, element)?;
            continue;
        }
        let find = |n: &str| {
            element.properties.iter().position(|p| matches!(p, Property::Scalar { name, .. } if name == n))
        };
        let xyz = [find("x"), find("y"), find("z")];
        let rgb = [find("red"), find("green"), find("blue")];
        let has_rgb = rgb.iter().all(Option::is_some);
        if xyz.iter().any(Option::is_none) {
            return Err(GeometryError::Ply("vertex element lacks x, y or z".into()));
        }
        let up_front = element.count.min(MAX_UP_FRONT_POINTS);
        cloud.points.reserve(up_front);
        if has_rgb {
            cloud.colors.reserve(up_front);
        }
        let mut values = vec![0.0f64; element.properties.len()];
        for row in 0..element.count {
            read_row(&mut input, &encoding, element, &mut values).map_err(|e| match e {
                GeometryError::Ply(m) => GeometryError::Ply(format!(
                    "vertex {row} of the {} the header declares: {m}",
                    element.count
                )),
                other => other,
            })?;
            let g = |i: Option<usize>| i.map_or(0.0, |i| values[i]);
            cloud.points.push(Point3::new(g(xyz[0]) as f32, g(xyz[1]) as f32, g(xyz[2]) as f32));
            if has_rgb {
                cloud.colors.push([g(rgb[0]) as u8, g(rgb[1]) as u8, g(rgb[2]) as u8]);
            }
        }
    }
    Ok(cloud)
}

fn read_header<R: BufRead>(input: &mut R) -> Result<(Encoding, Vec<Element>)> {
    let mut line = String::new();
    let next_line = |input: &mut R, line: &mut String| -> Result<()> {
        line.clear();
        if input.read_line(line)? == 0 {
            return Err(GeometryError::Ply("unexpected end of header".into()));
        }
        Ok(())
    };
    next_line(input, &mut line)?;
    if line.trim_end() != "ply" {
        return Err(GeometryError::Ply("missing 'ply' magic".into()));
    }
    let mut encoding = None;
    let mut elements: Vec<Element> = Vec::new();
    loop {
        next_line(input, &mut line)?;
        let t: Vec<&str> = line.split_whitespace().collect();
        match t.as_slice() {
            ["format", f, _] => {
                encoding = Some(match *f {
                    "ascii" => Encoding::Ascii,
                    "binary_little_endian" => Encoding::BinaryLe,
                    "binary_big_endian" => Encoding::BinaryBe,
                    other => return Err(GeometryError::Ply(format!("unknown format {other:?}"))),
                })
            }
            ["element", name, count] => elements.push(Element {
                name: (*name).to_string(),
                count: count
                    .parse()
                    .map_err(|_| GeometryError::Ply(format!("bad element count {count:?}")))?,
                properties: Vec::new(),
            }),
            ["property", "list", c, i, _name] => elements
                .last_mut()
                .ok_or_else(|| GeometryError::Ply("property before element".into()))?
                .properties
                .push(Property::List { count: Scalar::parse(c)?, item: Scalar::parse(i)? }),
            ["property", ty, name] => elements
                .last_mut()
                .ok_or_else(|| GeometryError::Ply("property before element".into()))?
                .properties
                .push(Property::Scalar { name: (*name).to_string(), ty: Scalar::parse(ty)? }),
            ["end_header"] => break,
            ["comment", ..] | ["obj_info", ..] | [] => {}
            _ => return Err(GeometryError::Ply(format!("unexpected header line {:?}", line.trim_end()))),
        }
    }
    let encoding = encoding.ok_or_else(|| GeometryError::Ply("missing format line".into()))?;
    Ok((encoding, elements))
}

/// Reads past every row of an element that is not needed.
fn skip_element<R: BufRead>(input: &mut R, encoding: &Encoding, element: &Element) -> Result<()> {
    if element.properties.is_empty() && *encoding != Encoding::Ascii {
        return Ok(()); // rows of no bytes: nothing to read, however many the header claims
    }
    let mut values = vec![0.0f64; element.properties.len()];
    for _ in 0..element.count {
        read_row(input, encoding, element, &mut values)?;
    }
    Ok(())
}

/// Reads one row of `element` into `values` (one slot per property; lists are skipped).
fn read_row<R: BufRead>(
    input: &mut R,
    encoding: &Encoding,
    element: &Element,
    values: &mut [f64],
) -> Result<()> {
    match encoding {
        Encoding::Ascii => {
            let mut l = String::new();
            if input.read_line(&mut l)? == 0 {
                return Err(GeometryError::Ply("truncated ASCII body".into()));
            }
            let mut tok = l.split_whitespace();
            let mut parse = || -> Result<f64> {
                tok.next()
                    .and_then(|s| s.parse::<f64>().ok())
                    .ok_or_else(|| GeometryError::Ply("bad ASCII value".into()))
            };
            for (slot, p) in values.iter_mut().zip(&element.properties) {
                match p {
                    Property::Scalar { .. } => *slot = parse()?,
                    Property::List { .. } => {
                        let n = list_len(parse()?)?;
                        for _ in 0..n {
                            parse()?;
                        }
                    }
                }
            }
        }
        Encoding::BinaryLe | Encoding::BinaryBe => {
            let le = *encoding == Encoding::BinaryLe;
            let mut b = [0u8; 8];
            for (slot, p) in values.iter_mut().zip(&element.properties) {
                match p {
                    Property::Scalar { ty, .. } => {
                        input.read_exact(&mut b[..ty.size()]).map_err(truncated)?;
                        *slot = ty.read(&b, le);
                    }
                    Property::List { count, item } => {
                        input.read_exact(&mut b[..count.size()]).map_err(truncated)?;
                        let n = list_len(count.read(&b, le))?;
                        // At most 4G items of at most 8 bytes: fits u64.
                        let bytes = n as u64 * item.size() as u64;
                        let skipped =
                            std::io::copy(&mut Read::take(&mut *input, bytes), &mut std::io::sink())?;
                        if skipped < bytes {
                            return Err(GeometryError::Ply("truncated binary body".into()));
                        }
                    }
                }
            }
        }
    }
    Ok(())
}

/// A list's length field as a count: a whole number in `0..=u32::MAX`.
fn list_len(v: f64) -> Result<u64> {
    if v.fract() == 0.0 && (0.0..=f64::from(u32::MAX)).contains(&v) {
        Ok(v as u64)
    } else {
        Err(GeometryError::Ply(format!("bad list length {v}")))
    }
}

fn truncated(e: std::io::Error) -> GeometryError {
    if e.kind() == std::io::ErrorKind::UnexpectedEof {
        GeometryError::Ply("truncated binary body".into())
    } else {
        GeometryError::Io(e)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn binary_round_trip_with_nan_and_colour() {
        let cloud = PointCloud {
            points: vec![Point3::new(1.5, -2.0, 3.25), Point3::new(f32::NAN, 0.0, f32::INFINITY)],
            colors: vec![[255, 0, 7], [1, 2, 3]],
        };
        let mut buf = Vec::new();
        write_ply(&mut buf, &cloud, &["zing3d test"]).unwrap();
        let back = read_ply(&buf[..]).unwrap();
        assert_eq!(back.colors, cloud.colors);
        assert_eq!(back.points[0], cloud.points[0]);
        assert!(back.points[1].x.is_nan() && back.points[1].z.is_infinite());
        let no_color = PointCloud::from_points(vec![Point3::new(0.0, 1.0, 2.0)]);
        let mut buf = Vec::new();
        write_ply(&mut buf, &no_color, &[]).unwrap();
        assert_eq!(read_ply(&buf[..]).unwrap(), no_color);
    }

    #[test]
    fn ascii_mesh_with_faces_and_extra_properties() {
        let text = "ply\nformat ascii 1.0\nelement vertex 2\nproperty double x\nproperty double y\nproperty double z\nproperty float nx\nproperty uchar red\nproperty uchar green\nproperty uchar blue\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n1 2 3 0.5 10 20 30\n4 5 6 0.5 40 50 60\n3 0 1 1\n";
        let c = read_ply(text.as_bytes()).unwrap();
        assert_eq!(c.points, vec![Point3::new(1.0, 2.0, 3.0), Point3::new(4.0, 5.0, 6.0)]);
        assert_eq!(c.colors, vec![[10, 20, 30], [40, 50, 60]]);
    }

    #[test]
    fn corrupt_inputs_are_errors() {
        assert!(read_ply(&b"nope\n"[..]).is_err());
        assert!(read_ply(&b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nend_header\n\x00\x00"[..]).is_err());
        assert!(
            read_ply(&b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nend_header\n1\n"[..])
                .is_err()
        );
        assert!(read_ply(&b"ply\nformat ascii 1.0\nelement vertex 1\n"[..]).is_err());
    }

    fn binary_header(vertices: &str, extra: &str) -> Vec<u8> {
        format!(
            "ply\nformat binary_little_endian 1.0\n{extra}element vertex {vertices}\nproperty float x\n\
             property float y\nproperty float z\nend_header\n"
        )
        .into_bytes()
    }

    fn message(r: Result<PointCloud>) -> String {
        match r {
            Err(GeometryError::Ply(m)) => m,
            other => panic!("expected a PLY error, got {other:?}"),
        }
    }

    #[test]
    fn ply_header_counts_are_checked_not_trusted_for_allocation() {
        // 400 million vertices declared (4.8 GB of points if reserved from the header), two present.
        let mut file = binary_header("400000000", "");
        file.extend_from_slice(&[0u8; 24]);
        assert_eq!(
            message(read_ply(&file[..])),
            "vertex 2 of the 400000000 the header declares: truncated binary body"
        );
        // Counts beyond the maximum, or beyond any address space, are refused before reading.
        let m = message(read_ply(&binary_header("4000000000", "")[..]));
        assert!(m.contains("4000000000 vertices is beyond the supported maximum"), "{m}");
        let m = message(read_ply(&binary_header("18446744073709551615", "")[..]));
        assert!(m.contains("beyond the supported maximum"), "{m}");
        let faces_first = "element face 18446744073709551615\nproperty list ushort int vertex_indices\n";
        let m = message(read_ply(&binary_header("1", faces_first)[..]));
        assert_eq!(
            m,
            "the header declares more data than can be addressed (at element face of 18446744073709551615 \
             rows)"
        );
        assert!(
            read_ply(&b"ply\nformat ascii 1.0\nelement vertex 99999999999999999999\nend_header\n"[..])
                .is_err()
        );
        // Rows of no bytes are not looped over, however many the header claims.
        let mut file = binary_header("1", "element nothing 18446744073709551615\n");
        file.extend_from_slice(&[0u8; 12]);
        assert_eq!(read_ply(&file[..]).expect("reads").points, [Point3::new(0.0, 0.0, 0.0)]);
        // A list claiming 4G doubles (32 GB) is skipped, not allocated: here it is simply truncated.
        let mut file = b"ply\nformat binary_little_endian 1.0\nelement vertex 1\nproperty float x\n\
            property float y\nproperty float z\nproperty list uint double junk\nend_header\n"
            .to_vec();
        file.extend_from_slice(&[0u8; 12]);
        file.extend_from_slice(&u32::MAX.to_le_bytes());
        file.extend_from_slice(&[0u8; 64]);
        let m = message(read_ply(&file[..]));
        assert_eq!(m, "vertex 0 of the 1 the header declares: truncated binary body");
        // List lengths must be whole and non-negative.
        for bad in ["-1", "2.5", "nan", "1e30"] {
            let text = format!(
                "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n\
                 property float z\nproperty list int int idx\nend_header\n0 0 0 {bad} 1 2\n"
            );
            let m = message(read_ply(text.as_bytes()));
            assert!(m.contains("bad list length"), "{bad}: {m}");
        }
        // A cloud larger than the up-front reservation still reads whole.
        let n = MAX_UP_FRONT_POINTS + 5;
        let mut file = binary_header(&n.to_string(), "");
        for i in 0..n {
            for v in [i as f32, 0.0, 1.0] {
                file.extend_from_slice(&v.to_le_bytes());
            }
        }
        let cloud = read_ply(&file[..]).expect("reads");
        assert_eq!(cloud.len(), n);
        assert_eq!(cloud.points[n - 1], Point3::new((n - 1) as f32, 0.0, 1.0));
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(300))]
        /// Any header count and any body length, mutated bytes included: an error or a cloud, no panic.
        #[test]
        fn read_ply_never_panics(
            count in proptest::prop_oneof![0u64..10, proptest::prelude::any::<u64>()],
            list in 0u32..3,
            body in proptest::collection::vec(proptest::prelude::any::<u8>(), 0..200),
            ascii in proptest::prelude::any::<bool>(),
            flip in proptest::option::of((0usize..400, proptest::prelude::any::<u8>())),
        ) {
            let format = if ascii { "ascii" } else { "binary_big_endian" };
            let list = ["", "property list uchar int f\n", "property list int double g\n"][list as usize];
            let mut file = format!(
                "ply\nformat {format} 1.0\nelement vertex {count}\nproperty double x\nproperty float y\n\
                 property float z\n{list}property uchar red\nproperty uchar green\nproperty uchar blue\n\
                 element face {count}\nproperty list uchar int vertex_indices\nend_header\n"
            )
            .into_bytes();
            file.extend_from_slice(&body);
            if let Some((at, byte)) = flip {
                let at = at % file.len();
                file[at] = byte;
            }
            let _ = read_ply(&file[..]);
        }
    }
}
