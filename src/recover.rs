//! `rcdpr recover <dir>`: the outputs of a run whose recorder was killed (`kill -9` of the
//! launcher, a power cut, a full disk) made readable again, keeping every byte.
//!
//! A killed recorder leaves `run.mcap` without its summary and footer, usually cut inside a
//! chunk, and `timeseries.csv` perhaps cut inside a row. Recovery:
//!
//! - `run.mcap`: the records are read in file order from the start (magic, then `opcode, u64
//!   length, body` each) up to the first one that is cut or damaged: a record whose length
//!   runs past the end of the file, one that does not parse, a chunk that does not
//!   decompress to its stated size or whose CRC does not match. Every schema, channel,
//!   metadata record and message before it is kept (a chunk whole or not at all), and a
//!   finished MCAP file is written from them: the same schema and channel ids, the same
//!   chunk compression, a summary with the statistics and a chunk index per chunk. The
//!   original is renamed `run.mcap.partial` (never overwritten: a second recovery with a
//!   `run.mcap.partial` present is refused), the recovered file takes its name.
//! - `timeseries.csv`: a torn last line (no newline at the end) is cut; the original goes to
//!   `timeseries.csv.partial`.
//!
//! A `run.mcap` that is already finished (its summary reads and every message decodes) and
//! a `timeseries.csv` that ends in a newline are left alone. The report says what was kept:
//! messages per channel and the last stamp of each, where the damage began, the rows.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};

use crate::exit::{ExitCode, ExitError};
use mcap::records::Record;

/// What was kept of one channel.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct KeptChannel {
    /// The channel's topic (e.g. `/plant/measurement`).
    pub topic: String,
    /// Messages kept.
    pub messages: u64,
    /// The last log time (sim time, ns) among them.
    pub last_log_time_ns: Option<u64>,
}

/// What recovering `run.mcap` did.
#[derive(Debug, Clone, PartialEq)]
pub enum McapRecovery {
    /// The file was finished already; nothing was changed.
    AlreadyFinished {
        /// Its channels.
        channels: Vec<KeptChannel>,
    },
    /// A finished file was written from the readable records.
    Recovered {
        /// The size of the original, bytes.
        original_bytes: u64,
        /// The readable records end at this byte offset of the original.
        readable_bytes: u64,
        /// Why reading stopped there (`None`: the end of the file was reached).
        damage: Option<String>,
        /// Whole chunks kept.
        chunks: u64,
        /// Records (messages, channels, schemas) kept from the written part of a chunk the
        /// end of the file cut.
        salvaged: u64,
        /// What each channel kept, in channel id order.
        channels: Vec<KeptChannel>,
        /// Where the original now is.
        original: PathBuf,
    },
}

/// What recovering `timeseries.csv` did.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum CsvRecovery {
    /// No `timeseries.csv` in the directory.
    Missing,
    /// Every line whole; nothing changed.
    Whole {
        /// Data rows.
        rows: u64,
    },
    /// A torn last line was cut.
    Cut {
        /// Data rows kept.
        rows: u64,
        /// Bytes of the torn line.
        torn_bytes: u64,
        /// Where the original now is.
        original: PathBuf,
    },
}

/// The outcome of [`recover`].
#[derive(Debug, Clone, PartialEq)]
pub struct Recovery {
    /// `run.mcap`.
    pub mcap: McapRecovery,
    /// `timeseries.csv`.
    pub csv: CsvRecovery,
}

/// Recovers the outputs in `dir` (module docs). Errors name the file: no `run.mcap`, one
/// that is not MCAP at all (fewer than 8 bytes, another magic), a `.partial` already there,
/// a file that cannot be written.
pub fn recover(dir: &Path) -> Result<Recovery, ExitError> {
    let bad = |msg: String| ExitError::msg(ExitCode::BadInput, msg);
    if !dir.is_dir() {
        return Err(bad(format!("{} is not a directory (give the --out directory of a run)", dir.display())));
    }
    let path = dir.join("run.mcap");
    if !path.is_file() {
        return Err(bad(format!("{}: no such file (nothing to recover)", path.display())));
    }
    let mcap = recover_mcap(&path)?;
    let csv = recover_csv(&dir.join("timeseries.csv"))?;
    Ok(Recovery { mcap, csv })
}

/// An error that is the input's fault (exit 2): not MCAP, a `.partial` in the way.
fn bad_file(msg: String) -> ExitError {
    ExitError::msg(ExitCode::BadInput, msg)
}

/// `path.partial`, refused if it exists (a recovery never overwrites an original).
fn partial_of(path: &Path) -> Result<PathBuf, ExitError> {
    let mut p = path.as_os_str().to_owned();
    p.push(".partial");
    let p = PathBuf::from(p);
    if p.exists() {
        return Err(bad_file(format!(
            "{} exists already: a recovery keeps the original there and never overwrites one (move it away first)",
            p.display()
        )));
    }
    Ok(p)
}

/// Whether `bytes` is a finished MCAP file that reads completely; its channels if so.
fn finished(bytes: &[u8]) -> Option<Vec<KeptChannel>> {
    let summary = mcap::Summary::read(bytes).ok()??;
    let mut kept: BTreeMap<u16, KeptChannel> = summary
        .channels
        .iter()
        .map(|(&id, c)| (id, KeptChannel { topic: c.topic.clone(), messages: 0, last_log_time_ns: None }))
        .collect();
    // With the chunk CRCs checked: a finished file damaged inside a chunk is recovered too.
    for m in mcap::MessageStream::new_with_options(bytes, mcap::read::Options::ValidateChunkCrcs.into()).ok()? {
        let m = m.ok()?;
        let k = kept.get_mut(&m.channel.id)?;
        k.messages += 1;
        k.last_log_time_ns = Some(k.last_log_time_ns.map_or(m.log_time, |t| t.max(m.log_time)));
    }
    Some(kept.into_values().collect())
}

/// The records of `bytes` (an MCAP file, perhaps cut) that are whole, in order, with chunks
/// opened: schemas, channels, metadata and messages. Returns them, the offset where the
/// readable part ends, the number of chunks, the compression of the first chunk and the
/// damage found there (if any).
struct Scan<'a> {
    records: Vec<Record<'a>>,
    readable: u64,
    chunks: u64,
    compression: Option<String>,
    profile: String,
    damage: Option<String>,
    /// Records taken from the written part of a chunk cut by the end of the file.
    salvaged: u64,
}

/// The MCAP chunk record's opcode.
const CHUNK_OPCODE: u8 = 0x06;

/// `None` if `bytes` is not MCAP at all (no magic).
fn scan(bytes: &[u8]) -> Option<Scan<'_>> {
    if bytes.len() < mcap::MAGIC.len() || &bytes[..mcap::MAGIC.len()] != mcap::MAGIC {
        return None;
    }
    let mut s = Scan {
        records: Vec::new(),
        readable: mcap::MAGIC.len() as u64,
        chunks: 0,
        compression: None,
        profile: String::new(),
        damage: None,
        salvaged: 0,
    };
    let mut at = mcap::MAGIC.len();
    loop {
        let rest = &bytes[at..];
        if rest.is_empty() {
            break;
        }
        if rest.len() < 9 {
            s.damage = Some(format!("a record header cut at byte {} ({} of its 9 bytes)", at, rest.len()));
            break;
        }
        let op = rest[0];
        let len = u64::from_le_bytes(rest[1..9].try_into().expect("8 bytes"));
        let Some(body) = usize::try_from(len).ok().and_then(|l| rest.get(9..9usize.checked_add(l)?)) else {
            s.damage = Some(if op == CHUNK_OPCODE && len == u64::MAX {
                // The `mcap` writer fills in a chunk's length when it closes the chunk.
                format!("an unfinished chunk at byte {at}, {} bytes long so far", rest.len())
            } else {
                format!("a record (opcode {op:#04x}) at byte {at} claims {len} bytes; the file ends before")
            });
            if op == CHUNK_OPCODE {
                // What the cut chunk holds before the cut: its stream decodes up to there.
                let before = s.records.len();
                salvage_cut_chunk(&rest[9..], &mut s);
                s.salvaged = (s.records.len() - before) as u64;
            }
            break;
        };
        let record = match mcap::parse_record(op, body) {
            Ok(r) => r,
            Err(e) => {
                s.damage = Some(format!("the record (opcode {op:#04x}) at byte {at} does not parse: {e}"));
                break;
            }
        };
        let end = at + 9 + body.len();
        match record {
            Record::Header(h) => s.profile = h.profile,
            Record::Schema { .. } | Record::Channel(_) | Record::Metadata(_) | Record::Message { .. } => {
                s.records.push(record)
            }
            Record::Chunk { header, data } => {
                let compression = header.compression.clone();
                let inner: Result<Vec<Record<'_>>, _> =
                    mcap::read::ChunkReader::new(header, &data).and_then(|r| r.collect::<Result<Vec<_>, _>>());
                match inner {
                    Ok(inner) => {
                        for r in inner {
                            if matches!(
                                r,
                                Record::Schema { .. }
                                    | Record::Channel(_)
                                    | Record::Metadata(_)
                                    | Record::Message { .. }
                            ) {
                                s.records.push(r.into_owned());
                            }
                        }
                        s.chunks += 1;
                        s.compression.get_or_insert(compression);
                    }
                    Err(e) => {
                        s.damage = Some(format!("the chunk at byte {at} does not read: {e}"));
                        break;
                    }
                }
            }
            // The summary section begins: what follows is indexes of what we have.
            Record::DataEnd(_) | Record::Footer(_) => {
                s.readable = end as u64;
                break;
            }
            _ => {}
        }
        s.readable = end as u64;
        at = end;
    }
    Some(s)
}

/// The records whole in the written part of a chunk the end of the file cut (`body`: the
/// chunk record after its opcode and length): its header (start and end time, sizes, CRC,
/// compression, records length; placeholders if the writer never closed it), then the
/// compressed stream's beginning, which decodes to a prefix of the chunk's records. A cut
/// stream is exact up to the cut (a decoder errs there, it does not guess), and the records
/// are read up to the first incomplete one.
fn salvage_cut_chunk(body: &[u8], s: &mut Scan<'_>) {
    let u32_at = |p: usize| body.get(p..p + 4).map(|b| u32::from_le_bytes(b.try_into().expect("4 bytes")));
    let Some(name_len) = u32_at(8 + 8 + 8 + 4) else { return };
    let name_start = 8 + 8 + 8 + 4 + 4;
    let Some(name) = body.get(name_start..name_start + name_len as usize) else { return };
    let Some(data) = body.get(name_start + name_len as usize + 8..) else { return };
    let decoded = match name {
        b"" => data.to_vec(),
        b"zstd" => match zstd::stream::read::Decoder::with_buffer(data) {
            Ok(d) => read_prefix(d),
            Err(_) => return,
        },
        b"lz4" => match lz4::Decoder::new(data) {
            Ok(d) => read_prefix(d),
            Err(_) => return,
        },
        _ => return,
    };
    let mut at = 0usize;
    while let Some(head) = decoded.get(at..at + 9) {
        let op = head[0];
        let len = u64::from_le_bytes(head[1..9].try_into().expect("8 bytes"));
        let Some(rec) = usize::try_from(len).ok().and_then(|l| decoded.get(at + 9..(at + 9).checked_add(l)?)) else {
            break;
        };
        let Ok(r) = mcap::parse_record(op, rec) else { break };
        if matches!(r, Record::Schema { .. } | Record::Channel(_) | Record::Metadata(_) | Record::Message { .. }) {
            s.records.push(r.into_owned());
        }
        at += 9 + rec.len();
    }
    s.compression.get_or_insert(String::from_utf8_lossy(name).into_owned());
}

/// Everything `r` gives before its end or its first error.
fn read_prefix(mut r: impl std::io::Read) -> Vec<u8> {
    let mut out = Vec::new();
    let mut buf = vec![0u8; 64 << 10];
    loop {
        match r.read(&mut buf) {
            Ok(0) | Err(_) => break,
            Ok(n) => out.extend_from_slice(&buf[..n]),
        }
    }
    out
}

/// Writes `records` as a finished MCAP file at `path` (module docs).
fn write_recovered(path: &Path, scan: &Scan<'_>) -> Result<Vec<KeptChannel>> {
    let file = File::create(path).with_context(|| format!("create {}", path.display()))?;
    let compression = match scan.compression.as_deref() {
        Some("zstd") | None => Some(mcap::Compression::Zstd),
        Some("lz4") => Some(mcap::Compression::Lz4),
        Some("") => None,
        Some(other) => bail!("run.mcap's chunks use a compression this build cannot write: {other:?}"),
    };
    let mut w = mcap::WriteOptions::new()
        .compression(compression)
        .compression_level(rcdpr_bridge::mcap::ZSTD_LEVEL)
        .compression_threads(0)
        .chunk_size(Some(rcdpr_bridge::mcap::CHUNK_SIZE))
        .profile(scan.profile.clone())
        .create(BufWriter::with_capacity(1 << 20, file))
        .with_context(|| format!("start {}", path.display()))?;
    let mut kept: BTreeMap<u16, KeptChannel> = BTreeMap::new();
    let mut dropped = 0u64;
    for r in &scan.records {
        match r {
            // Schema id 0 means "no schema": never a record of its own.
            Record::Schema { header, data } if header.id != 0 => {
                w.add_schema_with_id(header.id, &header.name, &header.encoding, data)
                    .with_context(|| format!("schema {} ({})", header.id, header.name))?;
            }
            Record::Channel(c) => {
                // A channel repeated (in a later chunk) is written once.
                if let std::collections::btree_map::Entry::Vacant(e) = kept.entry(c.id) {
                    w.add_channel_with_id(c.id, c.schema_id, &c.topic, &c.message_encoding, &c.metadata)
                        .with_context(|| format!("channel {} ({})", c.id, c.topic))?;
                    e.insert(KeptChannel { topic: c.topic.clone(), messages: 0, last_log_time_ns: None });
                }
            }
            Record::Metadata(m) => w.write_metadata(m).with_context(|| format!("metadata {}", m.name))?,
            Record::Message { header, data } => {
                let Some(k) = kept.get_mut(&header.channel_id) else {
                    dropped += 1; // its channel record was lost: nothing could decode it
                    continue;
                };
                let h = *header;
                w.write_to_known_channel(&h, data).with_context(|| format!("write to {}", path.display()))?;
                k.messages += 1;
                k.last_log_time_ns = Some(k.last_log_time_ns.map_or(h.log_time, |t| t.max(h.log_time)));
            }
            _ => {}
        }
    }
    if dropped > 0 {
        eprintln!("warning: {dropped} messages of a channel whose channel record is lost were left out");
    }
    w.finish().with_context(|| format!("write the summary of {}", path.display()))?;
    let mut f = w.into_inner();
    f.flush().with_context(|| format!("write {}", path.display()))?;
    f.get_ref().sync_all().with_context(|| format!("sync {}", path.display()))?;
    Ok(kept.into_values().collect())
}

fn recover_mcap(path: &Path) -> Result<McapRecovery, ExitError> {
    let bytes = std::fs::read(path).with_context(|| format!("read {}", path.display())).map_err(ExitError::failed)?;
    if let Some(channels) = finished(&bytes) {
        return Ok(McapRecovery::AlreadyFinished { channels });
    }
    let scan = scan(&bytes).ok_or_else(|| {
        bad_file(format!(
            "recover {}: not an MCAP file: it does not start with the MCAP magic bytes ({} bytes long)",
            path.display(),
            bytes.len()
        ))
    })?;
    let partial = partial_of(path)?;
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".recovering");
    let tmp = PathBuf::from(tmp);
    let channels = match write_recovered(&tmp, &scan) {
        Ok(c) => c,
        Err(e) => {
            let _ = std::fs::remove_file(&tmp);
            return Err(ExitError::failed(e));
        }
    };
    // The original first, so a failure between the two renames loses nothing.
    std::fs::rename(path, &partial)
        .with_context(|| format!("keep the original as {} (rename {})", partial.display(), path.display()))
        .map_err(ExitError::failed)?;
    std::fs::rename(&tmp, path)
        .with_context(|| format!("rename {} to {}", tmp.display(), path.display()))
        .map_err(ExitError::failed)?;
    Ok(McapRecovery::Recovered {
        original_bytes: bytes.len() as u64,
        readable_bytes: scan.readable,
        damage: scan.damage,
        chunks: scan.chunks,
        salvaged: scan.salvaged,
        channels,
        original: partial,
    })
}

fn recover_csv(path: &Path) -> Result<CsvRecovery, ExitError> {
    let bytes = match std::fs::read(path) {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(CsvRecovery::Missing),
        Err(e) => return Err(ExitError::failed(e).context(format!("read {}", path.display()))),
    };
    let whole = bytes.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
    let rows = |b: &[u8]| (b.iter().filter(|&&c| c == b'\n').count() as u64).saturating_sub(1);
    if whole == bytes.len() {
        return Ok(CsvRecovery::Whole { rows: rows(&bytes) });
    }
    let partial = partial_of(path)?;
    std::fs::copy(path, &partial)
        .with_context(|| format!("copy {} to {}", path.display(), partial.display()))
        .map_err(ExitError::failed)?;
    let f = std::fs::OpenOptions::new()
        .write(true)
        .open(path)
        .with_context(|| format!("open {}", path.display()))
        .map_err(ExitError::failed)?;
    f.set_len(whole as u64)
        .with_context(|| format!("cut the torn last line of {}", path.display()))
        .map_err(ExitError::failed)?;
    Ok(CsvRecovery::Cut { rows: rows(&bytes[..whole]), torn_bytes: (bytes.len() - whole) as u64, original: partial })
}

/// Cuts `path` after its last newline (a torn last line, left by a write that failed); the
/// bytes cut, if any. Reads only the file's tail.
pub fn cut_torn_line(path: &Path) -> std::io::Result<u64> {
    use std::io::{Read, Seek, SeekFrom};
    let mut f = std::fs::OpenOptions::new().read(true).write(true).open(path)?;
    let len = f.metadata()?.len();
    let mut end = len;
    let mut buf = vec![0u8; 64 << 10];
    while end > 0 {
        let start = end.saturating_sub(buf.len() as u64);
        let chunk = &mut buf[..(end - start) as usize];
        f.seek(SeekFrom::Start(start))?;
        f.read_exact(chunk)?;
        if let Some(i) = chunk.iter().rposition(|&b| b == b'\n') {
            let whole = start + i as u64 + 1;
            f.set_len(whole)?;
            return Ok(len - whole);
        }
        end = start;
    }
    f.set_len(0)?;
    Ok(len)
}

impl Recovery {
    /// The report `rcdpr recover` prints.
    pub fn report(&self) -> String {
        let mut out = String::new();
        let channels = |out: &mut String, cs: &[KeptChannel]| {
            for c in cs {
                let last = c.last_log_time_ns.map_or("-".to_string(), |t| format!("{:.3} s", t as f64 * 1e-9));
                out.push_str(&format!("  {:<24} {:>9} messages, last stamp {last}\n", c.topic, c.messages));
            }
        };
        match &self.mcap {
            McapRecovery::AlreadyFinished { channels: cs } => {
                out.push_str("run.mcap: finished already (summary and every message read); left as it is\n");
                channels(&mut out, cs);
            }
            McapRecovery::Recovered {
                original_bytes,
                readable_bytes,
                damage,
                chunks,
                salvaged,
                channels: cs,
                original,
            } => {
                out.push_str(&format!(
                    "run.mcap: recovered {chunks} whole chunks, the first {readable_bytes} of {original_bytes} bytes \
                     ({}), and {salvaged} records from the written part of the chunk cut there; the original is {}\n",
                    damage.as_deref().unwrap_or("the rest is the end of the file"),
                    original.display()
                ));
                channels(&mut out, cs);
                let total: u64 = cs.iter().map(|c| c.messages).sum();
                out.push_str(&format!("  {total} messages in all\n"));
            }
        }
        match &self.csv {
            CsvRecovery::Missing => out.push_str("timeseries.csv: none\n"),
            CsvRecovery::Whole { rows } => out.push_str(&format!("timeseries.csv: {rows} rows, every line whole\n")),
            CsvRecovery::Cut { rows, torn_bytes, original } => out.push_str(&format!(
                "timeseries.csv: {rows} whole rows kept, a torn last line of {torn_bytes} bytes cut; the original is {}\n",
                original.display()
            )),
        }
        out
    }
}
