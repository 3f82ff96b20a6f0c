//! MCAP recording of contract samples, readable by Foxglove and PlotJuggler (the `mcap`
//! crate underneath; this module was `record` before).
//!
//! Every service of the contract can be recorded: the five data streams, `control/hello`
//! and the status of each role (a channel per `<role>/status`, all sharing the `Status`
//! schema). Channels and schemas are created on first use.
//!
//! Encoding: one channel per service, topic `/<short name>` (e.g. `/plant/measurement`),
//! `message_encoding = "cdr"`, one schema per sample type with `encoding = "ros2msg"`
//! (name = [`Message::ros2_name`], data = [`Message::schema_ros2msg`]), so Foxglove and
//! PlotJuggler decode it as a ROS 2 message. Each message is [`Message::encode_cdr`]: the
//! CDR encapsulation header and then the sample's `#[repr(C)]` bytes — no formatting on
//! the hot path, a fifth of the size of JSON text. `log_time` = the header's `t_sim_ns` (sim time, ns since the start
//! of the run), `publish_time` = `t_wall_send_ns`, `sequence` = the header's `seq` (low 32
//! bits). Channel metadata: `service` (full iceoryx2 service name), `type_name`,
//! `protocol`.
//!
//! Chunks: messages go into chunks of [`CHUNK_SIZE`] bytes (uncompressed), each compressed
//! as [`RecordOptions::compression`] says (zstd by default), with a message index after each
//! chunk and a summary section holding the schemas, channels, statistics and one chunk index
//! per chunk, so a reader seeks to a time range without reading the file. Compression is
//! deterministic: a fixed level and no compression threads (zstd's multi-threaded mode
//! frames its output by job, so its bytes would depend on the thread count).
//!
//! Writing runs on a thread of its own: [`McapWriter::write`] only appends the encoded
//! message to a batch, and every [`BATCH_BYTES`] the batch goes to the writer thread, which
//! does the MCAP framing, indexing, CRCs and compression. A run's stages and the recorder's
//! join therefore never wait for the compressor (on two cores, `rcdpr simulate` steps the
//! stages on one while the other compresses). One thread writes, in the order the samples
//! were given, so the bytes are those a writer on the caller's thread would give.
//!
//! With [`RecordOptions::deterministic`] the wall-clock stamps are left out
//! (`publish_time = log_time`, `t_wall_send_ns` written as 0), so a lockstep run that
//! writes the same samples in the same order gives the same bytes.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::{BufWriter, Seek, Write};
use std::path::Path;
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};
use std::thread::JoinHandle;

use crate::error::WireError;
use crate::header::PROTOCOL_VERSION;
use crate::services::{RunId, TopicKind};
use crate::wire::Message;

/// Uncompressed size at which a chunk is closed, bytes (the `mcap` crate's default: small
/// enough for quick random access, large enough that the per-chunk index and compressor
/// start-up cost nothing).
pub const CHUNK_SIZE: u64 = 1 << 20;

/// The file writer's buffer, bytes (see [`McapWriter::create`]).
const WRITE_BUFFER: usize = 64 << 10;

/// zstd level of [`ChunkCompression::Zstd`]: 1, the fastest positive level. Higher levels
/// buy almost nothing on this data (noisy `f64`s: the paper run's 30 MB head compresses to
/// 70.6 % at level 1, 70.4 % at 3, 68.0 % at 19) and cost 1.5× (level 3) to 130× the time.
pub const ZSTD_LEVEL: u32 = 1;

/// How the chunks of a recording are compressed (an MCAP chunk names its compression; the
/// reference readers and Foxglove read all three).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ChunkCompression {
    /// Stored as written.
    None,
    /// zstd at [`ZSTD_LEVEL`], single-threaded.
    #[default]
    Zstd,
    /// LZ4 frames, the default (fast) level.
    Lz4,
}

impl ChunkCompression {
    /// The name MCAP writes in the chunk header (`""` for none).
    pub fn mcap_name(self) -> &'static str {
        match self {
            ChunkCompression::None => "",
            ChunkCompression::Zstd => "zstd",
            ChunkCompression::Lz4 => "lz4",
        }
    }
}

/// Options of a recording.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RecordOptions {
    /// The run recorded (channel metadata `service` is built from it).
    pub run: RunId,
    /// Leave out wall-clock stamps (see the module docs).
    pub deterministic: bool,
    /// Chunk compression.
    pub compression: ChunkCompression,
}

/// Encoded messages handed to the writer thread at once, bytes (about 250 ticks of the
/// paper run).
pub const BATCH_BYTES: usize = 256 << 10;

/// Batches in flight between the caller and the writer thread, beyond which
/// [`McapWriter::write`] waits (bounds the memory a slow disk can pile up: 1 MiB).
const BATCHES_IN_FLIGHT: usize = 4;

/// One message of a batch: its MCAP header and where its bytes are in the batch's data.
#[derive(Debug, Clone, Copy)]
struct Entry {
    channel: u16,
    sequence: u32,
    log_time: u64,
    publish_time: u64,
    end: usize,
}

/// Encoded messages, in order.
#[derive(Debug, Default)]
struct Batch {
    data: Vec<u8>,
    entries: Vec<Entry>,
}

/// What the caller asks of the writer thread, in order.
enum Job {
    /// A new channel, known to the caller by `key` (0, 1, 2, … in order of first use).
    Channel { key: u16, schema: (String, String), topic: String, metadata: BTreeMap<String, String> },
    /// Messages on channels already announced.
    Batch(Batch),
}

/// Writes contract samples to an MCAP file, one channel per service, created on first use.
/// The file is written by a thread of the writer's own (module docs).
pub struct McapWriter<W: Write + Seek + Send + 'static> {
    jobs: Option<SyncSender<Job>>,
    /// Emptied batches coming back from the writer thread, to be filled again.
    spare: Receiver<Batch>,
    thread: Option<JoinHandle<Result<W, WireError>>>,
    channels: HashMap<TopicKind, u16>,
    options: RecordOptions,
    batch: Batch,
    messages: u64,
    /// The writer thread's error, once it has been returned (later calls repeat it).
    failure: Option<String>,
}

impl<W: Write + Seek + Send + 'static> core::fmt::Debug for McapWriter<W> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("McapWriter").field("options", &self.options).field("messages", &self.messages).finish()
    }
}

/// A [`WireError::Record`] saying what failed, with the underlying error as its source.
fn rec_err<E: std::error::Error + Send + Sync + 'static>(what: &str) -> impl FnOnce(E) -> WireError + '_ {
    move |e| WireError::Record { what: what.to_string(), source: Box::new(e) }
}

impl McapWriter<BufWriter<File>> {
    /// Creates (truncates) the file at `path`.
    pub fn create(path: &Path, options: RecordOptions) -> Result<Self, WireError> {
        let file = File::create(path)
            .map_err(|e| WireError::Record { what: format!("create {}", path.display()), source: Box::new(e) })?;
        // 64 KiB: a few thousand write(2) calls for the paper run instead of hundreds of
        // thousands, and what a killed recorder loses is at most this much of what it had
        // compressed (the chunk being built streams into the file: `rcdpr recover` salvages
        // its written part). 1 MiB buffered up to a whole chunk and more.
        McapWriter::new(BufWriter::with_capacity(WRITE_BUFFER, file), options)
    }
}

/// The writer thread: owns the `mcap` writer, takes jobs until the caller hangs up, then
/// writes the summary and footer and hands the stream back.
fn write_jobs<W: Write + Seek>(
    mut writer: ::mcap::Writer<W>,
    jobs: Receiver<Job>,
    spare: SyncSender<Batch>,
) -> Result<W, WireError> {
    // The `mcap` channel id of each of the caller's channel keys.
    let mut ids: Vec<u16> = Vec::new();
    let mut schemas: HashMap<String, u16> = HashMap::new();
    for job in jobs {
        match job {
            Job::Channel { key, schema: (name, data), topic, metadata } => {
                let schema_id = match schemas.get(&name) {
                    Some(&id) => id,
                    None => {
                        let id =
                            writer.add_schema(&name, "ros2msg", data.as_bytes()).map_err(rec_err("add a schema"))?;
                        schemas.insert(name, id);
                        id
                    }
                };
                let id = writer.add_channel(schema_id, &topic, "cdr", &metadata).map_err(rec_err("add a channel"))?;
                debug_assert_eq!(usize::from(key), ids.len(), "channel keys are announced in order");
                ids.push(id);
            }
            Job::Batch(mut batch) => {
                let mut start = 0;
                for e in &batch.entries {
                    let header = ::mcap::records::MessageHeader {
                        channel_id: ids[usize::from(e.channel)],
                        sequence: e.sequence,
                        log_time: e.log_time,
                        publish_time: e.publish_time,
                    };
                    writer
                        .write_to_known_channel(&header, &batch.data[start..e.end])
                        .map_err(rec_err("write a message"))?;
                    start = e.end;
                }
                batch.data.clear();
                batch.entries.clear();
                // The caller may have enough spares already, or be gone: either is fine.
                let _ = spare.try_send(batch);
            }
        }
    }
    writer.finish().map_err(rec_err("write the summary and footer"))?;
    let mut w = writer.into_inner();
    w.flush().map_err(rec_err("flush"))?;
    Ok(w)
}

impl<W: Write + Seek + Send + 'static> McapWriter<W> {
    /// Starts a recording on `w`; writes a metadata record `rcdpr` with the run id and the
    /// protocol version.
    pub fn new(w: W, options: RecordOptions) -> Result<Self, WireError> {
        let (compression, level) = match options.compression {
            ChunkCompression::None => (None, 0),
            ChunkCompression::Zstd => (Some(::mcap::Compression::Zstd), ZSTD_LEVEL),
            ChunkCompression::Lz4 => (Some(::mcap::Compression::Lz4), 0),
        };
        let mut writer = ::mcap::WriteOptions::new()
            .compression(compression)
            .compression_level(level)
            .compression_threads(0)
            .chunk_size(Some(CHUNK_SIZE))
            .profile("")
            .create(w)
            .map_err(rec_err("start the MCAP file"))?;
        let metadata = BTreeMap::from([
            ("run_id".to_string(), options.run.to_string()),
            ("protocol".to_string(), PROTOCOL_VERSION.to_string()),
        ]);
        writer
            .write_metadata(&::mcap::records::Metadata { name: "rcdpr".into(), metadata })
            .map_err(rec_err("write the run metadata"))?;
        let (jobs, jobs_rx) = sync_channel(BATCHES_IN_FLIGHT);
        let (spare_tx, spare) = sync_channel(BATCHES_IN_FLIGHT + 1);
        let thread = std::thread::Builder::new()
            .name("mcap-writer".into())
            .spawn(move || write_jobs(writer, jobs_rx, spare_tx))
            .map_err(rec_err("start the MCAP writer thread"))?;
        Ok(McapWriter {
            jobs: Some(jobs),
            spare,
            thread: Some(thread),
            channels: HashMap::new(),
            options,
            batch: Batch { data: Vec::with_capacity(BATCH_BYTES + 4096), entries: Vec::with_capacity(1024) },
            messages: 0,
            failure: None,
        })
    }

    /// Hands `job` to the writer thread; if that thread has stopped, its error.
    fn send(&mut self, job: Job) -> Result<(), WireError> {
        let Some(jobs) = &self.jobs else { return Err(self.stopped()) };
        if jobs.send(job).is_err() {
            self.jobs = None;
            return Err(self.stopped());
        }
        Ok(())
    }

    /// The error the writer thread stopped with.
    fn stopped(&mut self) -> WireError {
        let stopped = |why: String| WireError::Record { what: "write run.mcap".into(), source: why.into() };
        match self.thread.take().map(JoinHandle::join) {
            Some(Ok(Err(e))) => {
                let mut why = e.to_string();
                let mut cause = std::error::Error::source(&e);
                while let Some(c) = cause {
                    why.push_str(&format!(": {c}"));
                    cause = c.source();
                }
                self.failure = Some(format!("the MCAP writer stopped earlier: {why}"));
                e
            }
            Some(Err(_)) => {
                self.failure = Some("the MCAP writer thread panicked".into());
                stopped("the MCAP writer thread panicked".into())
            }
            _ => stopped(self.failure.clone().unwrap_or_else(|| "the MCAP writer has stopped".into())),
        }
    }

    fn channel<T: Message>(&mut self, topic: TopicKind) -> Result<u16, WireError> {
        if topic.type_name() != T::TYPE_NAME {
            return Err(WireError::Record {
                what: format!("write to /{}", topic.short_name()),
                source: format!("a {} sample on a service of {}", T::TYPE_NAME, topic.type_name()).into(),
            });
        }
        if let Some(&key) = self.channels.get(&topic) {
            return Ok(key);
        }
        let key = self.channels.len() as u16;
        let metadata = BTreeMap::from([
            ("service".to_string(), topic.service_name(&self.options.run)),
            ("type_name".to_string(), T::TYPE_NAME.to_string()),
            ("protocol".to_string(), PROTOCOL_VERSION.to_string()),
        ]);
        // Messages batched so far go first: the channel record then precedes no message
        // of its own and follows every earlier one, as on a single thread.
        self.send_batch()?;
        let job = Job::Channel {
            key,
            schema: (T::ros2_name(), T::schema_ros2msg()),
            topic: format!("/{}", topic.short_name()),
            metadata,
        };
        self.send(job)?;
        self.channels.insert(topic, key);
        Ok(key)
    }

    /// Sends the current batch (if any) to the writer thread and starts a new one.
    fn send_batch(&mut self) -> Result<(), WireError> {
        if self.batch.entries.is_empty() {
            return Ok(());
        }
        let fresh = self.spare.try_recv().unwrap_or_else(|_| Batch {
            data: Vec::with_capacity(BATCH_BYTES + 4096),
            entries: Vec::with_capacity(1024),
        });
        let full = core::mem::replace(&mut self.batch, fresh);
        self.send(Job::Batch(full))
    }

    /// Writes one sample received on `topic` (any service of the contract: data, hello,
    /// the status of any role). Errors if `T` is not the topic's payload type, or with the
    /// writer thread's error if writing the file failed.
    pub fn write<T: Message>(&mut self, topic: TopicKind, sample: &T) -> Result<(), WireError> {
        if self.jobs.is_none() {
            return Err(self.stopped());
        }
        let channel = self.channel::<T>(topic)?;
        let mut sample = *sample;
        if self.options.deterministic {
            sample.header_mut().t_wall_send_ns = 0;
        }
        let h = *sample.header();
        let publish_time = if self.options.deterministic { h.t_sim_ns } else { h.t_wall_send_ns };
        // What `Message::encode_cdr` writes, appended to the batch.
        self.batch.data.extend_from_slice(&[0x00, 0x01, 0x00, 0x00]);
        sample.encode(&mut self.batch.data);
        self.batch.entries.push(Entry {
            channel,
            sequence: h.seq as u32,
            log_time: h.t_sim_ns,
            publish_time,
            end: self.batch.data.len(),
        });
        self.messages += 1;
        if self.batch.data.len() >= BATCH_BYTES {
            self.send_batch()?;
        }
        Ok(())
    }

    /// Messages written so far.
    pub fn messages(&self) -> u64 {
        self.messages
    }

    /// Writes the rest, the summary and footer, waits for the writer thread and returns the
    /// underlying writer (flushed).
    pub fn finish(mut self) -> Result<W, WireError> {
        self.send_batch()?;
        // Hanging up tells the writer thread to finish the file.
        self.jobs = None;
        match self.thread.take().map(JoinHandle::join) {
            Some(Ok(result)) => result,
            Some(Err(_)) => Err(WireError::Record {
                what: "write run.mcap".into(),
                source: "the MCAP writer thread panicked".into(),
            }),
            None => Err(self.stopped()),
        }
    }
}

impl<W: Write + Seek + Send + 'static> Drop for McapWriter<W> {
    /// A writer dropped without [`McapWriter::finish`] (a run that failed) still finishes its
    /// file with what it was given, so the recording of a failed run can be read.
    fn drop(&mut self) {
        let _ = self.send_batch();
        self.jobs = None;
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}
