//! Issue 24 (R2): the MCAP reader under mutation, as the other parsers are
//! (`crates/experiment/tests/mutation.rs`). A small trial recording written here is corrupted
//! in four ways, seeded:
//!
//! - bytes flipped, deleted, duplicated, truncated, or 4/8 bytes overwritten with edge values
//!   anywhere in the file;
//! - a size field (a record's length, a chunk's uncompressed or compressed size, a string's
//!   length) overwritten with an edge value (`u64::MAX`, 2^40, the 3474308516753584188 an
//!   earlier reader tried to allocate, off by one, 0);
//! - a chunk's records mutated (bytes and their inner size fields), re-compressed with LZ4
//!   and its sizes and CRC recomputed, so the records' own parsing is exercised;
//! - raw mutations with every CRC zeroed (an MCAP CRC of 0 means "not checked"), so that the
//!   structure behind a broken byte is parsed rather than refused by a checksum.
//!
//! Each corrupted file must give a trajectory or an error naming the file: no panic, and no
//! abort. This binary's allocator refuses any single allocation above 64 MiB (the recording is
//! a few hundred KiB), so a size taken from the file and allocated before it is checked aborts
//! the test. `PVRNN_MUTATION_CASES=N` runs N cases per kind, `PVRNN_MUTATION_SEED=S` another
//! seed.

use std::alloc::{GlobalAlloc, Layout, System};
use std::collections::BTreeMap;
use std::io::Write;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;

use hri_record::msg::{JointState, StringMsg, TFMessage, WrenchStamped};
use hri_record::read::Recording;
use hri_record::traj::Trajectory;
use hri_record::{LatentSample, ObserverSample, RecordConfig, TfTree, TrialRecorder};

/// The largest single allocation this test allows.
const MAX_ALLOC: usize = 64 << 20;

struct Capped;

// SAFETY: forwards to the system allocator; refuses (null) what is above the cap.
unsafe impl GlobalAlloc for Capped {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if layout.size() > MAX_ALLOC {
            return std::ptr::null_mut();
        }
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if new_size > MAX_ALLOC {
            return std::ptr::null_mut();
        }
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static ALLOC: Capped = Capped;

/// The read limit given to the reader: 32 MiB.
const READ_LIMIT: u64 = 32 << 20;

const MAGIC: usize = 8;

fn cases(default: usize) -> usize {
    std::env::var("PVRNN_MUTATION_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn seed() -> u64 {
    std::env::var("PVRNN_MUTATION_SEED")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(24)
}

/// SplitMix64: a small seeded generator.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in `0..n` (`n > 0`).
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
}

/// A small recording of every channel: 60 sensor ticks, 6 controller periods, 2 network
/// steps.
fn write_recording(path: &Path) {
    let mut manifest = BTreeMap::new();
    manifest.insert("manifest".to_string(), r#"{"seed": 7}"#.to_string());
    let cfg = RecordConfig {
        tf_every: 10,
        ..RecordConfig::default()
    };
    let mut rec =
        TrialRecorder::create(path, TfTree::torobo().unwrap(), 12, cfg, manifest).unwrap();
    let d = vec![vec![0.5, -0.5], vec![0.25]];
    let mu = vec![vec![0.1], vec![0.2]];
    let sigma = vec![vec![1.0], vec![2.0]];
    for k in 0..60usize {
        let t = k as u64 * 1_000_000;
        let q: Vec<f64> = (0..16).map(|j| 0.01 * k as f64 + 0.05 * j as f64).collect();
        rec.sensors(t, &q, &q, &q).unwrap();
        rec.wrenches(t, ([k as f64, 1.0, 2.0], [0.0; 3]), ([0.0; 3], [-1.0; 3]))
            .unwrap();
        if k % 10 == 9 {
            rec.controller(t, &q, &q, (0..16).map(|j| j == k % 16))
                .unwrap();
        }
        if k % 30 == 0 {
            let obs = ObserverSample {
                step: k / 30,
                class_net: "A",
                class_hat: "B",
                class_net_index: 0,
                class_hat_index: 1,
                effort: 1.5,
                human_force: 3.0,
                regressed: k > 0,
            };
            let lat = LatentSample {
                step: k / 30,
                regressed: k > 0,
                loss: (k > 0).then_some(0.25),
                d: &d,
                d_generated: &d,
                mu: &mu,
                sigma: &sigma,
            };
            rec.network(t, &q[..12], Some(&obs), Some(&lat)).unwrap();
        }
    }
    rec.finish().unwrap();
}

/// A record of a valid file: its offset, opcode and content length.
#[derive(Clone, Debug)]
struct Rec {
    at: usize,
    op: u8,
    len: usize,
}

fn u64_at(b: &[u8], i: usize) -> u64 {
    u64::from_le_bytes(b[i..i + 8].try_into().unwrap())
}

fn u32_at(b: &[u8], i: usize) -> u32 {
    u32::from_le_bytes(b[i..i + 4].try_into().unwrap())
}

/// The records of a valid file (`opcode u8, length u64, content`) between the magics.
fn records(b: &[u8], from: usize, to: usize) -> Vec<Rec> {
    let mut out = Vec::new();
    let mut i = from;
    while i < to {
        let len = u64_at(b, i + 1) as usize;
        out.push(Rec {
            at: i,
            op: b[i],
            len,
        });
        i += 9 + len;
    }
    assert_eq!(i, to, "the valid file's records end at the closing magic");
    out
}

const CHUNK: u8 = 0x06;
const DATA_END: u8 = 0x0F;

/// A chunk's layout: offsets of its uncompressed size, CRC, compressed size and records.
struct ChunkAt {
    size_at: usize,
    crc_at: usize,
    records_len_at: usize,
    records_at: usize,
    records_len: usize,
}

fn chunk_at(b: &[u8], r: &Rec) -> ChunkAt {
    let c = r.at + 9;
    let size_at = c + 16;
    let crc_at = size_at + 8;
    let comp_len = u32_at(b, crc_at + 4) as usize;
    let records_len_at = crc_at + 8 + comp_len;
    ChunkAt {
        size_at,
        crc_at,
        records_len_at,
        records_at: records_len_at + 8,
        records_len: u64_at(b, records_len_at) as usize,
    }
}

/// The offsets of every size field of a sequence of records: each record's length and the
/// string and map lengths of its fields where the opcode has them (schema, channel, header,
/// metadata, chunk).
fn size_fields(b: &[u8], recs: &[Rec]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    for r in recs {
        out.push((r.at + 1, 8));
        let c = r.at + 9;
        match r.op {
            0x01 | 0x0C => {
                out.push((c, 4));
                let n = u32_at(b, c) as usize;
                out.push((c + 4 + n, 4));
            }
            0x03 => {
                out.push((c + 2, 4));
                let n = u32_at(b, c + 2) as usize;
                out.push((c + 6 + n, 4));
                let m = u32_at(b, c + 6 + n) as usize;
                out.push((c + 10 + n + m, 4));
            }
            0x04 => {
                out.push((c + 4, 4));
                let n = u32_at(b, c + 4) as usize;
                out.push((c + 8 + n, 4));
                let m = u32_at(b, c + 8 + n) as usize;
                out.push((c + 12 + n + m, 4));
            }
            CHUNK => {
                let ch = chunk_at(b, r);
                out.push((ch.size_at, 8));
                out.push((ch.crc_at + 4, 4));
                out.push((ch.records_len_at, 8));
            }
            _ => {}
        }
    }
    out
}

/// Overwrites `width` bytes at `at` with an edge value for a size, relative to `old`.
fn edge_size(b: &mut [u8], at: usize, width: usize, rng: &mut Rng) {
    let old = if width == 8 {
        u64_at(b, at)
    } else {
        u64::from(u32_at(b, at))
    };
    let v = match rng.below(8) {
        0 => u64::MAX,
        1 => 1 << 40,
        2 => 3_474_308_516_753_584_188,
        3 => old.wrapping_add(1),
        4 => old.wrapping_sub(1),
        5 => 0,
        6 => old.wrapping_mul(256),
        _ => u64::from(u32::MAX),
    };
    b[at..at + width].copy_from_slice(&v.to_le_bytes()[..width]);
}

/// One to three raw mutations anywhere.
fn raw(b: &mut Vec<u8>, rng: &mut Rng) {
    for _ in 0..1 + rng.below(3) {
        let len = b.len();
        if len < 8 {
            b.push(0);
            continue;
        }
        match rng.below(6) {
            0 => {
                let i = rng.below(len);
                b[i] = rng.next() as u8;
            }
            1 => {
                let i = rng.below(len);
                b[i] ^= 1 << rng.below(8);
            }
            2 => {
                let i = rng.below(len);
                let k = 1 + rng.below((len - i).min(64));
                b.drain(i..i + k);
            }
            3 => {
                let i = rng.below(len);
                let k = 1 + rng.below((len - i).min(256));
                let part = b[i..i + k].to_vec();
                let at = rng.below(len + 1);
                b.splice(at..at, part);
            }
            4 => b.truncate(rng.below(len)),
            _ => {
                let i = rng.below(len - 7);
                let v: [u8; 8] = match rng.below(4) {
                    0 => u64::MAX.to_le_bytes(),
                    1 => (1u64 << 40).to_le_bytes(),
                    2 => f64::NAN.to_le_bytes(),
                    _ => [0xFF; 8],
                };
                let k = if rng.below(2) == 0 { 4 } else { 8 };
                b[i..i + k].copy_from_slice(&v[..k]);
            }
        }
    }
}

/// The offsets of every chunk CRC and of the data section's CRC in a file of layout `recs`.
fn crc_fields(b: &[u8], recs: &[Rec]) -> Vec<usize> {
    recs.iter()
        .filter_map(|r| match r.op {
            CHUNK => Some(chunk_at(b, r).crc_at),
            DATA_END => Some(r.at + 9),
            _ => None,
        })
        .collect()
}

/// Zeroes the CRCs at `crcs` (an MCAP CRC of 0 is not checked).
fn disarm_crcs(b: &mut [u8], crcs: &[usize]) {
    for &at in crcs {
        if at + 4 <= b.len() {
            b[at..at + 4].fill(0);
        }
    }
}

fn lz4_decompress(data: &[u8]) -> Vec<u8> {
    let mut out = Vec::new();
    std::io::Read::read_to_end(&mut lz4::Decoder::new(data).unwrap(), &mut out).unwrap();
    out
}

fn lz4_compress(data: &[u8]) -> Vec<u8> {
    let mut e = lz4::EncoderBuilder::new().build(Vec::new()).unwrap();
    e.write_all(data).unwrap();
    let (out, r) = e.finish();
    r.unwrap();
    out
}

/// The file with chunk `r`'s records replaced by `inner` (compressed, sizes and CRC
/// recomputed) and the data section's CRC zeroed.
fn with_chunk_records(b: &[u8], recs: &[Rec], r: &Rec, inner: &[u8]) -> Vec<u8> {
    let ch = chunk_at(b, r);
    let comp = lz4_compress(inner);
    let mut out = b[..ch.size_at].to_vec();
    out.extend_from_slice(&(inner.len() as u64).to_le_bytes());
    out.extend_from_slice(&crc32fast::hash(inner).to_le_bytes());
    out.extend_from_slice(&b[ch.crc_at + 4..ch.records_len_at]);
    out.extend_from_slice(&(comp.len() as u64).to_le_bytes());
    out.extend_from_slice(&comp);
    let tail = ch.records_at + ch.records_len;
    let delta = comp.len() as i64 - ch.records_len as i64;
    out.extend_from_slice(&b[tail..]);
    let new_len = (r.len as i64 + delta) as u64;
    out[r.at + 1..r.at + 9].copy_from_slice(&new_len.to_le_bytes());
    // The data end record moved by delta; zero its CRC. (Summary offsets now point astray,
    // which the reader must not trust either.)
    let de = recs.iter().find(|x| x.op == DATA_END).unwrap();
    let de_at = (de.at as i64 + if de.at > r.at { delta } else { 0 }) as usize;
    out[de_at + 9..de_at + 13].fill(0);
    out
}

/// Reads `path` as `draw --input` does and every channel as the tools do; returns whether the
/// trajectory loaded. An error must name the file.
fn read_all(path: &Path, names: &[String]) -> bool {
    let check = |e: &dyn std::fmt::Display| {
        let msg = e.to_string();
        assert!(
            msg.contains(&path.display().to_string()),
            "error without the file: {msg}"
        );
        assert!(msg.len() < 2000, "message quotes too much: {}", msg.len());
    };
    let t = Trajectory::load(path, names, 4.0, READ_LIMIT);
    if let Err(e) = &t {
        check(e);
    }
    match Recording::open_with_limit(path, READ_LIMIT) {
        Err(e) => check(&e),
        Ok(r) => {
            if let Err(e) = r.channels() {
                check(&e);
            }
            if let Err(e) = r.metadata("manifest") {
                check(&e);
            }
            for topic in ["/joint_states", "/tau_ext", "/theta_net", "/target"] {
                if let Err(e) = r.messages::<JointState>(topic) {
                    check(&e);
                }
            }
            if let Err(e) = r.messages::<TFMessage>("/tf") {
                check(&e);
            }
            if let Err(e) = r.messages::<WrenchStamped>("/human/left_wrench") {
                check(&e);
            }
            if let Err(e) = r.messages::<StringMsg>("/robot_description") {
                check(&e);
            }
            for topic in ["/observer", "/latent", "/compliant_joints"] {
                if let Err(e) = r.json(topic) {
                    check(&e);
                }
            }
        }
    }
    t.is_ok()
}

/// A chunk record, its decompressed records and their size fields (offset, width).
type InnerChunk<'a> = (&'a Rec, Vec<u8>, Vec<(usize, usize)>);

#[test]
fn corrupted_recordings_give_a_trajectory_or_an_error_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let valid_path = dir.path().join("valid.mcap");
    write_recording(&valid_path);
    let valid = std::fs::read(&valid_path).unwrap();
    let names = TfTree::torobo().unwrap().model().joint_names().to_vec();
    assert!(
        read_all(&valid_path, &names),
        "the valid recording must load"
    );
    let recs = records(&valid, MAGIC, valid.len() - MAGIC);
    let chunks: Vec<&Rec> = recs.iter().filter(|r| r.op == CHUNK).collect();
    assert!(!chunks.is_empty());
    let sizes = size_fields(&valid, &recs);
    let crcs = crc_fields(&valid, &recs);
    // The size fields of the records inside each chunk, on its decompressed bytes.
    let inner: Vec<InnerChunk> = chunks
        .iter()
        .map(|r| {
            let ch = chunk_at(&valid, r);
            let data = lz4_decompress(&valid[ch.records_at..ch.records_at + ch.records_len]);
            let irecs = records(&data, 0, data.len());
            let mut f = size_fields(&data, &irecs);
            // A message's payload is CDR; the frame id's string length follows the 4-byte
            // encapsulation header and the 8-byte stamp.
            for ir in irecs.iter().filter(|ir| ir.op == 0x05) {
                let payload = ir.at + 9 + 22;
                if ir.len > 22 + 16 {
                    f.push((payload + 12, 4));
                }
            }
            (*r, data, f)
        })
        .collect();

    let path = dir.path().join("corrupt.mcap");
    let mut rng = Rng(seed());
    let (mut total, mut loaded) = (0usize, 0usize);
    let mut run = |kind: &str, i: usize, bytes: &[u8]| {
        std::fs::write(&path, bytes).unwrap();
        match catch_unwind(AssertUnwindSafe(|| read_all(&path, &names))) {
            Ok(ok) => {
                total += 1;
                loaded += usize::from(ok);
            }
            Err(_) => {
                let dump = std::env::temp_dir().join(format!("mutation-mcap-{kind}-{i}.mcap"));
                let _ = std::fs::write(&dump, bytes);
                panic!(
                    "{kind}: case {i} (seed {}) panicked; input written to {}",
                    seed(),
                    dump.display()
                );
            }
        }
    };
    for i in 0..cases(200) {
        let mut b = valid.clone();
        raw(&mut b, &mut rng);
        run("raw", i, &b);
    }
    for i in 0..cases(150) {
        let mut b = valid.clone();
        let (at, width) = sizes[rng.below(sizes.len())];
        edge_size(&mut b, at, width, &mut rng);
        if rng.below(2) == 0 {
            disarm_crcs(&mut b, &crcs);
        }
        run("size", i, &b);
    }
    for i in 0..cases(150) {
        let (r, data, fields) = &inner[rng.below(inner.len())];
        let mut d = data.clone();
        if rng.below(2) == 0 && !fields.is_empty() {
            let (at, width) = fields[rng.below(fields.len())];
            edge_size(&mut d, at, width, &mut rng);
        } else {
            raw(&mut d, &mut rng);
        }
        run("chunk", i, &with_chunk_records(&valid, &recs, r, &d));
    }
    for i in 0..cases(100) {
        let mut b = valid.clone();
        disarm_crcs(&mut b, &crcs);
        raw(&mut b, &mut rng);
        run("no-crc", i, &b);
    }
    assert!(total >= 600 || cases(0) > 0, "{total} cases");
    // Some corruptions leave /joint_states intact (another channel's payload changed): the
    // reader must not refuse everything.
    assert!(
        loaded > 0,
        "no corrupted recording loaded: {loaded} of {total}"
    );
    eprintln!("{total} corrupted recordings: {loaded} loaded, the rest refused");
}

#[test]
fn a_recording_over_the_read_limit_is_refused_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("r.mcap");
    write_recording(&p);
    let len = std::fs::metadata(&p).unwrap().len();
    let e = Recording::open_with_limit(&p, len - 1)
        .unwrap_err()
        .to_string();
    assert!(e.contains("r.mcap") && e.contains("read limit"), "{e}");
    // The file fits but its chunks do not.
    let e = Recording::open_with_limit(&p, len + 10)
        .unwrap_err()
        .to_string();
    assert!(e.contains("r.mcap") && e.contains("read limit"), "{e}");
}
