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
//! `protocol`. No compression (the workspace builds `mcap` without zstd/lz4).
//!
//! With [`RecordOptions::deterministic`] the wall-clock stamps are left out
//! (`publish_time = log_time`, `t_wall_send_ns` written as 0), so a lockstep run that
//! writes the same samples in the same order gives the same bytes.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::{BufWriter, Seek, Write};
use std::path::Path;

use crate::services::{RunId, TopicKind};
use crate::wire::Message;
use crate::{BridgeError, PROTOCOL_VERSION};

/// Options of a recording.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RecordOptions {
    /// The run recorded (channel metadata `service` is built from it).
    pub run: RunId,
    /// Leave out wall-clock stamps (see the module docs).
    pub deterministic: bool,
}

/// Writes contract samples to an MCAP file, one channel per service, created on first use.
pub struct McapWriter<W: Write + Seek> {
    writer: ::mcap::Writer<W>,
    channels: HashMap<TopicKind, u16>,
    schemas: HashMap<&'static str, u16>,
    options: RecordOptions,
    buf: Vec<u8>,
    messages: u64,
}

impl<W: Write + Seek> core::fmt::Debug for McapWriter<W> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("McapWriter").field("options", &self.options).field("messages", &self.messages).finish()
    }
}

/// A [`BridgeError::Record`] saying what failed, with the underlying error as its source.
fn rec_err<E: std::error::Error + Send + Sync + 'static>(what: &str) -> impl FnOnce(E) -> BridgeError + '_ {
    move |e| BridgeError::Record { what: what.to_string(), source: Box::new(e) }
}

impl McapWriter<BufWriter<File>> {
    /// Creates (truncates) the file at `path`.
    pub fn create(path: &Path, options: RecordOptions) -> Result<Self, BridgeError> {
        let file = File::create(path)
            .map_err(|e| BridgeError::Record { what: format!("create {}", path.display()), source: Box::new(e) })?;
        // 1 MiB: a few hundred large write(2) calls for a run instead of tens of thousands.
        McapWriter::new(BufWriter::with_capacity(1 << 20, file), options)
    }
}

impl<W: Write + Seek> McapWriter<W> {
    /// Starts a recording on `w`; writes a metadata record `rcdpr` with the run id and the
    /// protocol version.
    pub fn new(w: W, options: RecordOptions) -> Result<Self, BridgeError> {
        let mut writer = ::mcap::WriteOptions::new()
            .compression(None)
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
        Ok(McapWriter {
            writer,
            channels: HashMap::new(),
            schemas: HashMap::new(),
            options,
            buf: Vec::with_capacity(4096),
            messages: 0,
        })
    }

    fn channel<T: Message>(&mut self, topic: TopicKind) -> Result<u16, BridgeError> {
        if topic.type_name() != T::TYPE_NAME {
            return Err(BridgeError::Record {
                what: format!("write to /{}", topic.short_name()),
                source: format!("a {} sample on a service of {}", T::TYPE_NAME, topic.type_name()).into(),
            });
        }
        if let Some(&id) = self.channels.get(&topic) {
            return Ok(id);
        }
        let schema_id = match self.schemas.get(T::TYPE_NAME) {
            Some(&id) => id,
            None => {
                let id = self
                    .writer
                    .add_schema(&T::ros2_name(), "ros2msg", T::schema_ros2msg().as_bytes())
                    .map_err(rec_err("add a schema"))?;
                self.schemas.insert(T::TYPE_NAME, id);
                id
            }
        };
        let metadata = BTreeMap::from([
            ("service".to_string(), topic.service_name(&self.options.run)),
            ("type_name".to_string(), T::TYPE_NAME.to_string()),
            ("protocol".to_string(), PROTOCOL_VERSION.to_string()),
        ]);
        let id = self
            .writer
            .add_channel(schema_id, &format!("/{}", topic.short_name()), "cdr", &metadata)
            .map_err(rec_err("add a channel"))?;
        self.channels.insert(topic, id);
        Ok(id)
    }

    /// Writes one sample received on `topic` (any service of the contract: data, hello,
    /// the status of any role). Errors if `T` is not the topic's payload type.
    pub fn write<T: Message>(&mut self, topic: TopicKind, sample: &T) -> Result<(), BridgeError> {
        let channel_id = self.channel::<T>(topic)?;
        let mut sample = *sample;
        if self.options.deterministic {
            sample.header_mut().t_wall_send_ns = 0;
        }
        let h = *sample.header();
        let publish_time = if self.options.deterministic { h.t_sim_ns } else { h.t_wall_send_ns };
        sample.encode_cdr(&mut self.buf);
        let header =
            ::mcap::records::MessageHeader { channel_id, sequence: h.seq as u32, log_time: h.t_sim_ns, publish_time };
        self.writer.write_to_known_channel(&header, &self.buf).map_err(rec_err("write a message"))?;
        self.messages += 1;
        Ok(())
    }

    /// Messages written so far.
    pub fn messages(&self) -> u64 {
        self.messages
    }

    /// Writes the summary and footer and returns the underlying writer (flushed).
    pub fn finish(mut self) -> Result<W, BridgeError> {
        self.writer.finish().map_err(rec_err("write the summary and footer"))?;
        let mut w = self.writer.into_inner();
        w.flush().map_err(rec_err("flush"))?;
        Ok(w)
    }
}
