//! A bounded reader of MCAP files (<https://mcap.dev/spec>): walks the records of the data
//! section in file order, decompressing chunks, and hands the schemas, channels, messages and
//! metadata to a visitor. Every length read from the file is checked against the bytes that
//! remain before it is used, and a chunk's declared uncompressed size against what its
//! compression can produce and against a budget of decompressed bytes ([`Budget`]), so a
//! corrupted file is an error, never a huge allocation (docs/reliability.md, issue 24 R2).
//!
//! The `mcap` crate writes the files ([`crate::writer`]); its reader trusts chunk sizes, so
//! recordings are read here instead.

use std::collections::BTreeMap;
use std::io::Read;

/// The 8 bytes at the start and at the end of an MCAP file.
pub const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

/// The largest expansion of an LZ4 frame: a block of repeated bytes expands about 255-fold;
/// the constant allows for the frame's header and block overheads.
const LZ4_MAX_RATIO: u64 = 256;
const LZ4_SLACK: u64 = 1024;

mod op {
    pub const HEADER: u8 = 0x01;
    pub const FOOTER: u8 = 0x02;
    pub const SCHEMA: u8 = 0x03;
    pub const CHANNEL: u8 = 0x04;
    pub const MESSAGE: u8 = 0x05;
    pub const CHUNK: u8 = 0x06;
    pub const METADATA: u8 = 0x0C;
    pub const DATA_END: u8 = 0x0F;
}

/// Decompressed bytes a reader may still allocate.
#[derive(Clone, Copy, Debug)]
pub struct Budget {
    left: u64,
}

impl Budget {
    /// A budget of `bytes`.
    pub fn new(bytes: u64) -> Budget {
        Budget { left: bytes }
    }

    fn take(&mut self, bytes: u64, what: impl FnOnce() -> String) -> Result<(), String> {
        if bytes > self.left {
            return Err(format!(
                "{}: {bytes} bytes, beyond the {} bytes left of the read limit",
                what(),
                self.left
            ));
        }
        self.left -= bytes;
        Ok(())
    }
}

/// A record of interest, borrowed from the file or from a decompressed chunk.
#[derive(Debug)]
pub enum Record<'a> {
    /// A schema: id, name, encoding (the schema's text is not kept).
    Schema {
        /// Id (>= 1).
        id: u16,
        /// Name, e.g. `sensor_msgs/msg/JointState`.
        name: String,
        /// Encoding, e.g. `ros2msg`.
        encoding: String,
    },
    /// A channel.
    Channel {
        /// Id.
        id: u16,
        /// Its schema's id (0: none).
        schema_id: u16,
        /// Topic.
        topic: String,
        /// Message encoding, e.g. `cdr`.
        message_encoding: String,
    },
    /// A message.
    Message {
        /// Its channel's id.
        channel_id: u16,
        /// Log time, ns.
        log_time: u64,
        /// The payload.
        data: &'a [u8],
    },
    /// A metadata record.
    Metadata {
        /// Name.
        name: String,
        /// Its key-value pairs.
        entries: BTreeMap<String, String>,
    },
}

/// Reads fields of a record's content; every read is bounded by the content's length.
struct Fields<'a> {
    buf: &'a [u8],
    pos: usize,
}

impl<'a> Fields<'a> {
    fn new(buf: &'a [u8]) -> Fields<'a> {
        Fields { buf, pos: 0 }
    }

    fn left(&self) -> usize {
        self.buf.len() - self.pos
    }

    fn bytes(&mut self, n: u64, what: &str) -> Result<&'a [u8], String> {
        if n > self.left() as u64 {
            return Err(format!(
                "{what}: {n} bytes, but only {} remain",
                self.left()
            ));
        }
        let s = &self.buf[self.pos..self.pos + n as usize];
        self.pos += n as usize;
        Ok(s)
    }

    fn array<const N: usize>(&mut self, what: &str) -> Result<[u8; N], String> {
        let s = self.bytes(N as u64, what)?;
        Ok(s.try_into().expect("N bytes"))
    }

    fn u16(&mut self, what: &str) -> Result<u16, String> {
        self.array(what).map(u16::from_le_bytes)
    }

    fn u32(&mut self, what: &str) -> Result<u32, String> {
        self.array(what).map(u32::from_le_bytes)
    }

    fn u64(&mut self, what: &str) -> Result<u64, String> {
        self.array(what).map(u64::from_le_bytes)
    }

    fn string(&mut self, what: &str) -> Result<String, String> {
        let n = self.u32(what)?;
        let s = self.bytes(u64::from(n), what)?;
        String::from_utf8(s.to_vec()).map_err(|_| format!("{what}: not UTF-8"))
    }

    fn map(&mut self, what: &str) -> Result<BTreeMap<String, String>, String> {
        let n = self.u32(what)?;
        let mut inner = Fields::new(self.bytes(u64::from(n), what)?);
        let mut out = BTreeMap::new();
        while inner.left() > 0 {
            let k = inner.string(what)?;
            let v = inner.string(what)?;
            if out.contains_key(&k) {
                return Err(format!("{what}: key '{k}' appears twice"));
            }
            out.insert(k, v);
        }
        Ok(out)
    }

    fn rest(&mut self) -> &'a [u8] {
        let s = &self.buf[self.pos..];
        self.pos = self.buf.len();
        s
    }
}

/// Walks a sequence of records (`opcode u8, length u64, content`), calling `each` with the
/// offset of the record (in `base + ...`), its opcode and its content.
fn records<'a>(
    buf: &'a [u8],
    base: u64,
    mut each: impl FnMut(u64, u8, &'a [u8]) -> Result<bool, String>,
) -> Result<(), String> {
    let mut f = Fields::new(buf);
    while f.left() > 0 {
        let at = base + f.pos as u64;
        let opcode = f.array::<1>(&format!("record at byte {at}"))?[0];
        let len = f.u64(&format!(
            "record at byte {at} (opcode {opcode:#04x}): length"
        ))?;
        let content = f.bytes(
            len,
            &format!("record at byte {at} (opcode {opcode:#04x}): content"),
        )?;
        if !each(at, opcode, content)? {
            return Ok(());
        }
    }
    Ok(())
}

fn parse<'a>(opcode: u8, content: &'a [u8], at: u64) -> Result<Option<Record<'a>>, String> {
    let mut f = Fields::new(content);
    let r = match opcode {
        op::SCHEMA => {
            let id = f.u16("schema id")?;
            let name = f.string("schema name")?;
            let encoding = f.string("schema encoding")?;
            let n = f.u32("schema data")?;
            f.bytes(u64::from(n), "schema data")?;
            if id == 0 {
                return Err(format!("schema '{name}' at byte {at}: id 0 is reserved"));
            }
            Record::Schema { id, name, encoding }
        }
        op::CHANNEL => {
            let id = f.u16("channel id")?;
            let schema_id = f.u16("channel schema id")?;
            let topic = f.string("channel topic")?;
            let message_encoding = f.string("channel message encoding")?;
            f.map("channel metadata")?;
            Record::Channel {
                id,
                schema_id,
                topic,
                message_encoding,
            }
        }
        op::MESSAGE => {
            let channel_id = f.u16("message channel id")?;
            f.u32("message sequence")?;
            let log_time = f.u64("message log time")?;
            f.u64("message publish time")?;
            Record::Message {
                channel_id,
                log_time,
                data: f.rest(),
            }
        }
        op::METADATA => {
            let name = f.string("metadata name")?;
            let entries = f.map("metadata entries")?;
            Record::Metadata { name, entries }
        }
        _ => return Ok(None),
    };
    if opcode != op::MESSAGE && f.left() > 0 {
        return Err(format!(
            "record at byte {at} (opcode {opcode:#04x}): {} bytes after its fields",
            f.left()
        ));
    }
    Ok(Some(r))
}

/// Decompresses a chunk's records into a buffer of exactly `size` bytes, allocating as the
/// data arrives (never more than `size` + 1 bytes).
fn decompress(compression: &str, data: &[u8], size: u64, at: u64) -> Result<Vec<u8>, String> {
    let what = || format!("chunk at byte {at}");
    let out = match compression {
        "" => {
            if data.len() as u64 != size {
                return Err(format!(
                    "{}: uncompressed, {} bytes of records, {size} declared",
                    what(),
                    data.len()
                ));
            }
            data.to_vec()
        }
        "lz4" => {
            let max = LZ4_MAX_RATIO
                .saturating_mul(data.len() as u64)
                .saturating_add(LZ4_SLACK);
            if size > max {
                return Err(format!(
                    "{}: declares {size} bytes uncompressed from {} compressed, more than LZ4 \
                     can expand to",
                    what(),
                    data.len()
                ));
            }
            let mut out = Vec::new();
            lz4::Decoder::new(data)
                .and_then(|d| d.take(size + 1).read_to_end(&mut out))
                .map_err(|e| format!("{}: LZ4: {e}", what()))?;
            if out.len() as u64 != size {
                return Err(format!(
                    "{}: {} bytes after decompression, {size} declared",
                    what(),
                    out.len()
                ));
            }
            out
        }
        other => {
            return Err(format!(
                "{}: compression '{other}' is not supported (this reader reads lz4 and \
                 uncompressed chunks)",
                what()
            ))
        }
    };
    Ok(out)
}

fn check_crc(data: &[u8], saved: u32, what: impl FnOnce() -> String) -> Result<(), String> {
    if saved != 0 {
        let c = crc32fast::hash(data);
        if c != saved {
            return Err(format!(
                "{}: CRC {c:#010x}, {saved:#010x} stored: the file is corrupted",
                what()
            ));
        }
    }
    Ok(())
}

/// Reads a whole MCAP file: checks both magics, the header, every record's length, every
/// chunk (size, decompression, CRC) and the data section's CRC, and calls `visit` with each
/// schema, channel, message and metadata record of the data section in file order. The
/// summary section (after the data end record) is walked for its lengths but not visited: it
/// repeats what the data section holds.
pub fn walk(
    file: &[u8],
    budget: &mut Budget,
    visit: &mut dyn FnMut(Record<'_>) -> Result<(), String>,
) -> Result<(), String> {
    let n = file.len();
    if n < 2 * MAGIC.len() || &file[..MAGIC.len()] != MAGIC {
        return Err("not an MCAP file (it does not start with the MCAP magic)".into());
    }
    if &file[n - MAGIC.len()..] != MAGIC {
        return Err(
            "truncated or unfinished recording: the file does not end with the MCAP magic".into(),
        );
    }
    let body = &file[MAGIC.len()..n - MAGIC.len()];
    let base = MAGIC.len() as u64;
    let (mut first, mut data_end, mut footer) = (true, false, false);
    records(body, base, |at, opcode, content| {
        if footer {
            return Err(format!("record at byte {at} after the footer"));
        }
        if first {
            first = false;
            if opcode != op::HEADER {
                return Err(format!(
                    "the first record (opcode {opcode:#04x}) is not a header"
                ));
            }
            let mut f = Fields::new(content);
            f.string("header profile")?;
            f.string("header library")?;
            return Ok(true);
        }
        match opcode {
            op::FOOTER if !data_end => {
                return Err(format!("footer at byte {at} before the data end record"));
            }
            op::FOOTER => {
                if content.len() != 20 {
                    return Err(format!(
                        "footer at byte {at}: {} bytes, a footer has 20",
                        content.len()
                    ));
                }
                footer = true;
            }
            op::DATA_END if !data_end => {
                let crc = Fields::new(content).u32("data end CRC")?;
                check_crc(&file[..at as usize], crc, || "the data section".into())?;
                data_end = true;
            }
            _ if data_end => {}
            op::CHUNK => {
                let mut f = Fields::new(content);
                f.u64("chunk start time")?;
                f.u64("chunk end time")?;
                let size = f.u64("chunk uncompressed size")?;
                let crc = f.u32("chunk CRC")?;
                let compression = f.string("chunk compression")?;
                let len = f.u64("chunk records length")?;
                let data = f.bytes(len, "chunk records")?;
                if f.left() > 0 {
                    return Err(format!(
                        "chunk at byte {at}: {} bytes after its records",
                        f.left()
                    ));
                }
                budget.take(size, || format!("chunk at byte {at}: uncompressed size"))?;
                let inner = decompress(&compression, data, size, at)?;
                check_crc(&inner, crc, || format!("chunk at byte {at}"))?;
                records(&inner, 0, |iat, iop, icontent| {
                    let where_ = iat;
                    match iop {
                        op::SCHEMA | op::CHANNEL | op::MESSAGE => {
                            let r = parse(iop, icontent, where_)
                                .map_err(|e| format!("chunk at byte {at}: {e}"))?;
                            if let Some(r) = r {
                                visit(r).map_err(|e| format!("chunk at byte {at}: {e}"))?;
                            }
                            Ok(true)
                        }
                        _ => Err(format!(
                            "chunk at byte {at}: record at byte {where_} of its records has \
                             opcode {iop:#04x}; a chunk holds schemas, channels and messages"
                        )),
                    }
                })
                .map_err(|e| {
                    if e.starts_with("chunk at") {
                        e
                    } else {
                        format!("chunk at byte {at}: {e}")
                    }
                })?;
            }
            _ => {
                if let Some(r) = parse(opcode, content, at)? {
                    visit(r)?;
                }
            }
        }
        Ok(true)
    })?;
    if first {
        return Err("no records between the magics".into());
    }
    if !data_end {
        return Err("no data end record: a truncated or unfinished recording".into());
    }
    if !footer {
        return Err("no footer record: a truncated or unfinished recording".into());
    }
    Ok(())
}
