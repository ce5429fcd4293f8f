//! The MCAP container, walked record by record from any `Read + Seek`: one chunk in memory at a time,
//! so a bag larger than memory is scanned in one pass; each message is remembered by where it lies
//! (a chunk's file offset and its place in the chunk), and read again on demand.
//!
//! A bag cut short (a recorder killed, a copy interrupted) is read up to the last whole record, with
//! a warning. The four records a reader needs (schema, channel, message, chunk) are parsed here with
//! every length checked against the bytes present, so a crafted count never becomes an allocation.

use std::collections::{BTreeMap, VecDeque};
use std::io::{Read, Seek, SeekFrom};

use mcap::records::op;

use crate::error::{Result, RosError};

/// Largest record accepted (a chunk, compressed or not, or one message), bytes: above a raw 8192 x 8192
/// colour image, and checked before anything of that size is allocated.
pub const MAX_RECORD_BYTES: u64 = 256 << 20;

/// Decompressed chunks kept for reading messages again (colour and depth of a frame, and the next).
const CHUNK_CACHE: usize = 4;

/// A channel: a topic with its message type.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Channel {
    /// The channel's id in its file.
    pub id: u16,
    /// The topic, e.g. `/camera/color/image_raw`.
    pub topic: String,
    /// The schema's name, e.g. `sensor_msgs/msg/Image` (empty for schemaless channels).
    pub type_name: String,
    /// The schema's encoding, `ros2msg` for rosbag2.
    pub schema_encoding: String,
    /// The messages' encoding, `cdr` for rosbag2.
    pub message_encoding: String,
}

/// Where a message lies in its file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Location {
    /// The `index`-th message record of the chunk record at file offset `chunk_offset`.
    Chunk {
        /// The chunk record's offset.
        chunk_offset: u64,
        /// The message's place among the chunk's message records.
        index: u32,
    },
    /// A message record outside any chunk, at this file offset.
    Direct(u64),
}

/// A message, by where it lies.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MessageRef {
    /// Its channel.
    pub channel_id: u16,
    /// When it was recorded, nanoseconds.
    pub log_time_ns: u64,
    /// Where it lies.
    pub location: Location,
}

/// What one pass over a file found besides the messages it handed to its visitor.
#[derive(Debug, Clone, Default)]
pub struct ScanSummary {
    /// The channels, by id.
    pub channels: BTreeMap<u16, Channel>,
    /// Messages read.
    pub messages: u64,
    /// Whether the file ended before its footer (its last record cut short, or no footer).
    pub truncated: bool,
    /// What was wrong but did not stop the scan (a damaged chunk, the cut).
    pub warnings: Vec<String>,
}

/// One record's head: its opcode and body length.
fn record_head<R: Read>(r: &mut R) -> std::io::Result<Option<(u8, u64)>> {
    let mut head = [0u8; 9];
    let mut got = 0;
    while got < head.len() {
        let n = r.read(&mut head[got..])?;
        if n == 0 {
            return if got == 0 { Ok(None) } else { Err(std::io::ErrorKind::UnexpectedEof.into()) };
        }
        got += n;
    }
    let mut len = [0u8; 8];
    len.copy_from_slice(&head[1..]);
    Ok(Some((head[0], u64::from_le_bytes(len))))
}

fn read_body<R: Read + Seek>(r: &mut R, len: u64, file_len: u64) -> std::io::Result<Vec<u8>> {
    let here = r.stream_position()?;
    if len > MAX_RECORD_BYTES || here.saturating_add(len) > file_len {
        return Err(std::io::ErrorKind::UnexpectedEof.into());
    }
    let mut body = vec![0u8; usize::try_from(len).map_err(|_| std::io::ErrorKind::OutOfMemory)?];
    r.read_exact(&mut body)?;
    Ok(body)
}

fn checked_magic<R: Read>(r: &mut R) -> Result<()> {
    let mut magic = [0u8; 8];
    r.read_exact(&mut magic).map_err(|_| RosError::Container("shorter than the MCAP magic".into()))?;
    if magic != mcap::MAGIC {
        return Err(RosError::Container(
            "the file does not start with the MCAP magic (is it a ROS 1 .bag or a rosbag2 SQLite .db3? zing3d reads rosbag2 MCAP: convert with `ros2 bag convert` (rosbag2 SQLite) or `mcap convert` (ROS 1))".into(),
        ));
    }
    Ok(())
}

/// Walks a file's records in order, handing every message (with its channel, where it lies and its
/// payload) to `visit`; returns the channels and what went wrong on the way.
///
/// # Errors
/// [`RosError::Container`] when the file is not MCAP, and [`RosError::Io`] when reading fails for a
/// reason other than the file ending early.
pub fn scan<R: Read + Seek>(
    mut r: R,
    mut visit: impl FnMut(&Channel, MessageRef, &[u8]),
) -> Result<ScanSummary> {
    let file_len = r.seek(SeekFrom::End(0))?;
    r.seek(SeekFrom::Start(0))?;
    checked_magic(&mut r)?;
    let mut summary = ScanSummary::default();
    let mut schemas: BTreeMap<u16, (String, String)> = BTreeMap::new();
    let mut ended = false;
    loop {
        let offset = r.stream_position()?;
        let (opcode, len) = match record_head(&mut r) {
            Ok(Some(h)) => h,
            Ok(None) => break,
            Err(e) if e.kind() == std::io::ErrorKind::UnexpectedEof => break,
            Err(e) => return Err(e.into()),
        };
        let wanted = matches!(opcode, op::SCHEMA | op::CHANNEL | op::MESSAGE | op::CHUNK);
        if !wanted {
            if matches!(opcode, op::DATA_END | op::FOOTER) {
                ended = true;
                break;
            }
            if offset.saturating_add(9).saturating_add(len) > file_len {
                break;
            }
            r.seek(SeekFrom::Current(i64::try_from(len).unwrap_or(i64::MAX)))?;
            continue;
        }
        if len > MAX_RECORD_BYTES && offset.saturating_add(9).saturating_add(len) <= file_len {
            summary.warnings.push(format!(
                "a record of {len} bytes at byte {offset} was skipped: over the limit of {MAX_RECORD_BYTES}"
            ));
            r.seek(SeekFrom::Current(i64::try_from(len).unwrap_or(i64::MAX)))?;
            continue;
        }
        let body = match read_body(&mut r, len, file_len) {
            Ok(b) => b,
            Err(e) if e.kind() == std::io::ErrorKind::UnexpectedEof => break,
            Err(e) => return Err(e.into()),
        };
        let record = match parse(opcode, &body) {
            Ok(rec) => rec,
            Err(e) => {
                summary.warnings.push(format!("a malformed record at byte {offset} was skipped: {e}"));
                continue;
            }
        };
        match record {
            Rec::Chunk(chunk) => {
                let records = match unpack_chunk(&chunk) {
                    Ok(records) => records,
                    Err(e) => {
                        summary.warnings.push(format!("the chunk at byte {offset} was skipped: {e}"));
                        continue;
                    }
                };
                let mut index = 0u32;
                for inner in ChunkRecords::new(&records) {
                    match inner {
                        Ok(Rec::Message { channel_id, log_time_ns, data }) => {
                            let at = MessageRef {
                                channel_id,
                                log_time_ns,
                                location: Location::Chunk { chunk_offset: offset, index },
                            };
                            index += 1;
                            deliver(&mut summary, at, data, &mut visit);
                        }
                        Ok(other) => register(&mut summary, &mut schemas, other),
                        Err(e) => {
                            summary.warnings.push(format!("the chunk at byte {offset} is damaged: {e}"));
                            break;
                        }
                    }
                }
            }
            Rec::Message { channel_id, log_time_ns, data } => {
                deliver(
                    &mut summary,
                    MessageRef { channel_id, log_time_ns, location: Location::Direct(offset) },
                    data,
                    &mut visit,
                );
            }
            other => register(&mut summary, &mut schemas, other),
        }
    }
    if !ended {
        summary.truncated = true;
        summary.warnings.push(format!(
            "the bag is truncated (it ends at byte {file_len} without its data-end record): {} messages read before the cut",
            summary.messages
        ));
    }
    Ok(summary)
}

/// A chunk's records, unpacked: never more than the header's `uncompressed_size` (itself at most
/// [`MAX_RECORD_BYTES`]), and the buffer grows only as the data really decompresses.
fn unpack_chunk(chunk: &Chunk<'_>) -> std::result::Result<Vec<u8>, String> {
    let (size, data) = (chunk.uncompressed_size, chunk.data);
    if size > MAX_RECORD_BYTES {
        return Err(format!("it unpacks to {size} bytes, over the limit of {MAX_RECORD_BYTES}"));
    }
    let mut out = Vec::new();
    let read =
        |r: &mut dyn Read, out: &mut Vec<u8>| r.take(size + 1).read_to_end(out).map_err(|e| e.to_string());
    match chunk.compression {
        "" => out.extend_from_slice(data),
        "zstd" => {
            read(&mut zstd::stream::read::Decoder::new(data).map_err(|e| e.to_string())?, &mut out)?;
        }
        "lz4" => {
            read(&mut lz4::Decoder::new(data).map_err(|e| e.to_string())?, &mut out)?;
        }
        other => return Err(format!("unknown chunk compression {other:?}")),
    }
    if out.len() as u64 != size {
        return Err(format!("it unpacks to {} bytes, its header says {size}", out.len()));
    }
    if chunk.uncompressed_crc != 0 && crc32fast::hash(&out) != chunk.uncompressed_crc {
        return Err("its CRC does not match its records".into());
    }
    Ok(out)
}

/// The records of an unpacked chunk, each bounded by the bytes left.
struct ChunkRecords<'a> {
    rest: &'a [u8],
}

impl<'a> ChunkRecords<'a> {
    fn new(records: &'a [u8]) -> Self {
        Self { rest: records }
    }
}

impl<'a> Iterator for ChunkRecords<'a> {
    type Item = std::result::Result<Rec<'a>, String>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.rest.is_empty() {
            return None;
        }
        let (head, body) = (self.rest.get(..9), self.rest.get(9..).unwrap_or_default());
        let len = head.map(|h| u64::from_le_bytes([h[1], h[2], h[3], h[4], h[5], h[6], h[7], h[8]]));
        let Some(len) = len.and_then(|l| usize::try_from(l).ok()).filter(|l| *l <= body.len()) else {
            self.rest = &[];
            return Some(Err("a record runs past the end of its chunk".into()));
        };
        let opcode = self.rest[0];
        self.rest = &body[len..];
        Some(parse(opcode, &body[..len]))
    }
}

fn register(summary: &mut ScanSummary, schemas: &mut BTreeMap<u16, (String, String)>, record: Rec<'_>) {
    match record {
        Rec::Schema { id, name, encoding } => {
            schemas.insert(id, (name, encoding));
        }
        Rec::Channel { id, schema_id, topic, message_encoding } => {
            let (type_name, schema_encoding) = schemas.get(&schema_id).cloned().unwrap_or_default();
            summary.channels.insert(id, Channel { id, topic, type_name, schema_encoding, message_encoding });
        }
        _ => {}
    }
}

fn deliver(
    summary: &mut ScanSummary,
    at: MessageRef,
    data: &[u8],
    visit: &mut impl FnMut(&Channel, MessageRef, &[u8]),
) {
    summary.messages += 1;
    if let Some(channel) = summary.channels.get(&at.channel_id) {
        visit(channel, at, data);
    }
}

/// A chunk record's fields.
struct Chunk<'a> {
    uncompressed_size: u64,
    uncompressed_crc: u32,
    compression: &'a str,
    data: &'a [u8],
}

/// The records a reader needs; the rest are `Other`.
enum Rec<'a> {
    Schema { id: u16, name: String, encoding: String },
    Channel { id: u16, schema_id: u16, topic: String, message_encoding: String },
    Message { channel_id: u16, log_time_ns: u64, data: &'a [u8] },
    Chunk(Chunk<'a>),
    Other,
}

/// Reads little-endian fields off a record's body.
struct Fields<'a>(&'a [u8]);

impl<'a> Fields<'a> {
    fn bytes(&mut self, n: usize) -> std::result::Result<&'a [u8], String> {
        if n > self.0.len() {
            return Err(format!("a field of {n} bytes runs past the record's {} bytes", self.0.len()));
        }
        let (head, rest) = self.0.split_at(n);
        self.0 = rest;
        Ok(head)
    }
    fn u16(&mut self) -> std::result::Result<u16, String> {
        let b = self.bytes(2)?;
        Ok(u16::from_le_bytes([b[0], b[1]]))
    }
    fn u32(&mut self) -> std::result::Result<u32, String> {
        let b = self.bytes(4)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }
    fn u64(&mut self) -> std::result::Result<u64, String> {
        let b = self.bytes(8)?;
        Ok(u64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]))
    }
    fn str(&mut self) -> std::result::Result<&'a str, String> {
        let n = self.u32()? as usize;
        std::str::from_utf8(self.bytes(n)?).map_err(|_| "a string that is not UTF-8".to_owned())
    }
}

fn parse(opcode: u8, body: &[u8]) -> std::result::Result<Rec<'_>, String> {
    let mut f = Fields(body);
    Ok(match opcode {
        op::SCHEMA => Rec::Schema { id: f.u16()?, name: f.str()?.to_owned(), encoding: f.str()?.to_owned() },
        op::CHANNEL => Rec::Channel {
            id: f.u16()?,
            schema_id: f.u16()?,
            topic: f.str()?.to_owned(),
            message_encoding: f.str()?.to_owned(),
        },
        op::MESSAGE => {
            let channel_id = f.u16()?;
            let _sequence = f.u32()?;
            let log_time_ns = f.u64()?;
            let _publish_time = f.u64()?;
            Rec::Message { channel_id, log_time_ns, data: f.0 }
        }
        op::CHUNK => {
            let (_start, _end) = (f.u64()?, f.u64()?);
            let uncompressed_size = f.u64()?;
            let uncompressed_crc = f.u32()?;
            let compression = f.str()?;
            let n = usize::try_from(f.u64()?).map_err(|_| "a chunk larger than memory".to_owned())?;
            Rec::Chunk(Chunk { uncompressed_size, uncompressed_crc, compression, data: f.bytes(n)? })
        }
        _ => Rec::Other,
    })
}

/// Reads messages again by where they lie, keeping the last few decompressed chunks.
#[derive(Debug)]
pub struct MessageReader<R> {
    inner: R,
    file_len: u64,
    /// (chunk offset, its messages' payloads), most recent last.
    chunks: VecDeque<(u64, Vec<Vec<u8>>)>,
}

impl<R: Read + Seek> MessageReader<R> {
    /// Reads from `inner`, an MCAP file.
    ///
    /// # Errors
    /// [`RosError::Io`] when its length cannot be found.
    pub fn new(mut inner: R) -> Result<Self> {
        let file_len = inner.seek(SeekFrom::End(0))?;
        Ok(Self { inner, file_len, chunks: VecDeque::new() })
    }

    fn record_at(&mut self, offset: u64) -> Result<(u8, Vec<u8>)> {
        self.inner.seek(SeekFrom::Start(offset))?;
        let (opcode, len) = record_head(&mut self.inner)?
            .ok_or_else(|| RosError::Container(format!("no record at byte {offset}")))?;
        let body = read_body(&mut self.inner, len, self.file_len)
            .map_err(|e| RosError::Container(format!("the record at byte {offset} cannot be read: {e}")))?;
        Ok((opcode, body))
    }

    /// The payload of the message at `location`.
    ///
    /// # Errors
    /// [`RosError::Container`] when the bytes there are not the message the scan found (the file
    /// changed since), [`RosError::Io`] when reading fails.
    pub fn payload(&mut self, location: Location) -> Result<Vec<u8>> {
        match location {
            Location::Direct(offset) => {
                let (opcode, body) = self.record_at(offset)?;
                match parse(opcode, &body).map_err(RosError::Container)? {
                    Rec::Message { data, .. } => Ok(data.to_vec()),
                    _ => Err(RosError::Container(format!("no message at byte {offset}: the bag changed"))),
                }
            }
            Location::Chunk { chunk_offset, index } => {
                let missing = || {
                    RosError::Container(format!(
                        "message {index} of the chunk at byte {chunk_offset} is missing: the bag changed"
                    ))
                };
                if let Some((_, messages)) = self.chunks.iter().find(|(o, _)| *o == chunk_offset) {
                    return messages.get(index as usize).cloned().ok_or_else(missing);
                }
                let (opcode, body) = self.record_at(chunk_offset)?;
                let Rec::Chunk(chunk) = parse(opcode, &body).map_err(RosError::Container)? else {
                    return Err(missing());
                };
                let records = unpack_chunk(&chunk).map_err(RosError::Container)?;
                let mut messages = Vec::new();
                // As the scan: the messages before a damaged record, none after it.
                for record in ChunkRecords::new(&records) {
                    match record {
                        Ok(Rec::Message { data, .. }) => messages.push(data.to_vec()),
                        Ok(_) => {}
                        Err(_) => break,
                    }
                }
                let payload = messages.get(index as usize).cloned().ok_or_else(missing)?;
                if self.chunks.len() >= CHUNK_CACHE {
                    self.chunks.pop_front();
                }
                self.chunks.push_back((chunk_offset, messages));
                Ok(payload)
            }
        }
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use std::io::Cursor;

    /// An MCAP file with one channel per `(topic, type)` and the given messages (channel index, log
    /// time, payload), in chunks of `chunk_size` bytes (`None`: no chunks).
    pub(crate) fn bag(
        channels: &[(&str, &str)],
        messages: &[(usize, u64, Vec<u8>)],
        chunk_size: Option<u64>,
    ) -> Vec<u8> {
        let options = mcap::WriteOptions::new()
            .profile("ros2")
            .use_chunks(chunk_size.is_some())
            .chunk_size(chunk_size)
            .compression(Some(mcap::Compression::Zstd));
        let mut w = options.create(Cursor::new(Vec::new())).expect("writer");
        let ids: Vec<u16> = channels
            .iter()
            .map(|(topic, ty)| {
                let schema = w.add_schema(ty, "ros2msg", b"").expect("schema");
                w.add_channel(schema, topic, "cdr", &BTreeMap::new()).expect("channel")
            })
            .collect();
        for (seq, (c, t, payload)) in messages.iter().enumerate() {
            let header = mcap::records::MessageHeader {
                channel_id: ids[*c],
                sequence: seq as u32,
                log_time: *t,
                publish_time: *t,
            };
            w.write_to_known_channel(&header, payload).expect("message");
        }
        w.finish().expect("finish");
        w.into_inner().into_inner()
    }

    fn scan_all(bytes: &[u8]) -> (ScanSummary, Vec<(String, MessageRef, Vec<u8>)>) {
        let mut seen = Vec::new();
        let summary =
            scan(Cursor::new(bytes), |c, m, p| seen.push((c.topic.clone(), m, p.to_vec()))).expect("scan");
        (summary, seen)
    }

    #[test]
    fn every_message_is_found_and_read_again_by_its_location_chunked_or_not() {
        let messages: Vec<(usize, u64, Vec<u8>)> =
            (0..20u64).map(|i| ((i % 2) as usize, 1000 + i, vec![i as u8; 100 + i as usize * 37])).collect();
        for chunk in [None, Some(500), Some(1 << 20)] {
            let bytes =
                bag(&[("/a", "sensor_msgs/msg/Image"), ("/b", "tf2_msgs/msg/TFMessage")], &messages, chunk);
            let (summary, seen) = scan_all(&bytes);
            assert!(!summary.truncated, "{:?}", summary.warnings);
            assert_eq!(summary.messages, 20);
            assert_eq!(summary.channels.len(), 2);
            assert_eq!(seen.len(), 20);
            let mut reader = MessageReader::new(Cursor::new(&bytes)).expect("reader");
            // Out of order, so the cache is exercised both ways.
            for (topic, m, payload) in seen.iter().rev().chain(seen.iter()) {
                assert_eq!(&reader.payload(m.location).expect("payload"), payload, "{topic} {chunk:?}");
            }
            assert_eq!(seen[3].0, "/b");
            assert_eq!(seen[3].1.log_time_ns, 1003);
        }
    }

    #[test]
    fn a_cut_bag_is_read_up_to_the_cut_with_a_warning_and_garbage_is_refused() {
        let messages: Vec<(usize, u64, Vec<u8>)> = (0..30u64).map(|i| (0, i, vec![1u8; 2000])).collect();
        let bytes = bag(&[("/a", "sensor_msgs/msg/Image")], &messages, Some(4000));
        for keep in [bytes.len() / 3, bytes.len() / 2] {
            let (summary, seen) = scan_all(&bytes[..keep]);
            assert!(summary.truncated, "{keep}");
            assert!(summary.warnings.iter().any(|w| w.contains("truncated")), "{:?}", summary.warnings);
            assert!(!seen.is_empty() && seen.len() < 30, "{keep}: {}", seen.len());
        }
        // A cut in the summary after the data's end loses no message.
        let (summary, seen) = scan_all(&bytes[..bytes.len() - 10]);
        assert!(!summary.truncated);
        assert_eq!(seen.len(), 30);
        assert!(matches!(
            scan(Cursor::new(b"#ROSBAG V2.0\n".to_vec()), |_, _, _| {}),
            Err(RosError::Container(_))
        ));
        assert!(scan(Cursor::new(Vec::new()), |_, _, _| {}).is_err());
    }
}
