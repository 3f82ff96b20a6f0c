//! MCAP recording: written with `McapWriter`, read back with the `mcap` crate's reader —
//! channels per service (hello and every role's status included), a ROS 2 message
//! definition per type, CDR messages that are the samples' bytes, log/publish times from
//! the header stamps; deterministic mode gives identical bytes; every chunk compression
//! (zstd, lz4, none) reads back to the same messages, with a chunk index per chunk; a
//! failing stream is reported by the writer.

use core::mem::{offset_of, size_of};
use std::io::{Cursor, Seek, SeekFrom, Write};

use rcdpr_wire::samples::HELLO_MAGIC;
use rcdpr_wire::{
    ChunkCompression, Command, Estimate, Header, Hello, McapWriter, Measurement, Message, PROTOCOL_VERSION,
    RecordOptions, Role, RunId, Status, TopicKind, Truth, WireError,
};

fn u64_at(bytes: &[u8], offset: usize) -> u64 {
    u64::from_le_bytes(bytes[offset..offset + 8].try_into().unwrap())
}

fn record(deterministic: bool) -> Vec<u8> {
    record_with(deterministic, ChunkCompression::default())
}

fn record_with(deterministic: bool, compression: ChunkCompression) -> Vec<u8> {
    let run = RunId::new("rec-test").unwrap();
    let mut w = McapWriter::new(Cursor::new(Vec::new()), RecordOptions { run, deterministic, compression }).unwrap();
    for k in 0..5u64 {
        let mut m = Measurement { pose: [0.1 * k as f64, 0.2, 0.0], ..Measurement::default() };
        m.header.seq = k;
        m.header.t_sim_ns = k * 1_000_000;
        m.header.t_wall_send_ns = 1_700_000_000_000_000_000 + k;
        w.write(TopicKind::Measurement, &m).unwrap();
        let mut e = Estimate::default();
        e.header.seq = k;
        e.header.t_sim_ns = k * 1_000_000;
        e.weights[0] = 1.0;
        e.most_probable = 1;
        w.write(TopicKind::Estimate, &e).unwrap();
    }
    let mut c = Command::default();
    c.header.t_sim_ns = 20_000_000;
    c.path_done = 1;
    w.write(TopicKind::Command, &c).unwrap();
    w.write(TopicKind::Status(Role::Plant), &Status { state: 3, ..Status::default() }).unwrap();
    assert_eq!(w.messages(), 12);
    w.finish().unwrap().into_inner()
}

#[test]
fn mcap_reads_back_with_the_reference_reader() {
    let bytes = record(false);
    let mut topics = std::collections::BTreeMap::<String, usize>::new();
    let mut measurements = Vec::new();
    for msg in mcap::MessageStream::new(&bytes).unwrap() {
        let msg = msg.unwrap();
        *topics.entry(msg.channel.topic.clone()).or_default() += 1;
        assert_eq!(msg.channel.message_encoding, "cdr");
        let schema = msg.channel.schema.as_ref().unwrap();
        assert_eq!(schema.encoding, "ros2msg");
        assert!(schema.name.starts_with("rcdpr/msg/"));
        assert_eq!(&msg.data[..4], &[0, 1, 0, 0], "CDR little-endian encapsulation");
        let body = &msg.data[4..];
        let header: &[u8] = &body[..size_of::<Header>()];
        assert_eq!(u64_at(header, offset_of!(Header, t_sim_ns)), msg.log_time);
        assert_eq!(u64_at(header, offset_of!(Header, seq)) as u32, msg.sequence);
        if msg.channel.topic == "/plant/measurement" {
            assert_eq!(schema.name, "rcdpr/msg/Measurement");
            assert_eq!(msg.channel.metadata["type_name"], Measurement::TYPE_NAME);
            assert_eq!(msg.channel.metadata["service"], "rcdpr/rec-test/plant/measurement");
            assert_eq!(body.len(), size_of::<Measurement>());
            assert_eq!(msg.publish_time, u64_at(header, offset_of!(Header, t_wall_send_ns)));
            measurements.push(f64::from_bits(u64_at(body, offset_of!(Measurement, pose))));
        }
        if msg.channel.topic == "/controller/command" {
            let done = u32::from_le_bytes(body[offset_of!(Command, path_done)..][..4].try_into().unwrap());
            assert_eq!((msg.log_time, done), (20_000_000, 1));
        }
    }
    let want: std::collections::BTreeMap<String, usize> =
        [("/plant/measurement", 5), ("/estimator/estimate", 5), ("/controller/command", 1), ("/plant/status", 1)]
            .into_iter()
            .map(|(k, n)| (k.to_string(), n))
            .collect();
    assert_eq!(topics, want);
    assert_eq!(measurements, [0.0, 0.1, 0.2, 0.30000000000000004, 0.4]);
    // The summary section is there (a seekable reader finds the channels).
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    assert_eq!(summary.channels.len(), 4);
    assert_eq!(summary.stats.unwrap().message_count, 12);
}

#[test]
fn deterministic_recordings_are_identical() {
    let (a, b) = (record(true), record(true));
    assert_eq!(a, b);
    for msg in mcap::MessageStream::new(&a).unwrap() {
        let msg = msg.unwrap();
        assert_eq!(msg.publish_time, msg.log_time);
        assert_eq!(u64_at(&msg.data[4..], offset_of!(Header, t_wall_send_ns)), 0);
    }
}

/// Hello and status samples are recorded like data: one `/control/hello` channel, one
/// channel per role's status (created on first use, sharing one `Status` schema), the
/// sample bytes intact. A sample of the wrong type for its topic is refused.
#[test]
fn hello_and_every_roles_status_are_recorded() {
    let run = RunId::new("rec-ctl").unwrap();
    let mut w = McapWriter::new(
        Cursor::new(Vec::new()),
        RecordOptions { run, deterministic: false, compression: ChunkCompression::Zstd },
    )
    .unwrap();
    for (i, role) in Role::ALL.into_iter().enumerate() {
        let mut h = Hello { magic: HELLO_MAGIC, role: role.code(), pid: 100 + i as u32, ..Hello::default() };
        h.header.seq = i as u64;
        h.header.protocol = PROTOCOL_VERSION;
        w.write(TopicKind::Hello, &h).unwrap();
        for state in [1u32, 2, 3] {
            let mut s = Status { role: role.code(), pid: 100 + i as u32, state, ticks: 7, ..Status::default() };
            s.header.seq = u64::from(state);
            s.header.t_sim_ns = u64::from(state) * 1_000_000;
            if role == Role::Launcher && state == 3 {
                s.t0_mono_ns = 123_456_789;
            }
            w.write(TopicKind::Status(role), &s).unwrap();
        }
    }
    let err = w.write(TopicKind::Status(Role::Plant), &Measurement::default()).unwrap_err();
    assert!(matches!(err, WireError::Record { .. }), "{err:?}");
    assert_eq!(w.messages(), 20);
    let bytes = w.finish().unwrap().into_inner();

    let mut per_topic = std::collections::BTreeMap::<String, Vec<Vec<u8>>>::new();
    for msg in mcap::MessageStream::new(&bytes).unwrap() {
        let msg = msg.unwrap();
        let schema = msg.channel.schema.as_ref().unwrap();
        let topic = msg.channel.topic.clone();
        if topic == "/control/hello" {
            assert_eq!(schema.name, "rcdpr/msg/Hello");
            assert_eq!(msg.channel.metadata["type_name"], Hello::TYPE_NAME);
            assert_eq!(msg.data.len(), 4 + size_of::<Hello>());
        } else {
            assert_eq!(schema.name, "rcdpr/msg/Status");
            assert_eq!(msg.channel.metadata["type_name"], Status::TYPE_NAME);
            assert_eq!(msg.data.len(), 4 + size_of::<Status>());
        }
        per_topic.entry(topic).or_default().push(msg.data[4..].to_vec());
    }
    let mut want: Vec<String> = Role::ALL.iter().map(|r| format!("/{r}/status")).collect();
    want.push("/control/hello".into());
    want.sort();
    assert_eq!(per_topic.keys().cloned().collect::<Vec<_>>(), want);
    assert_eq!(per_topic["/control/hello"].len(), 5);
    let hello_roles: Vec<u32> = per_topic["/control/hello"]
        .iter()
        .map(|b| u32::from_le_bytes(b[offset_of!(Hello, role)..][..4].try_into().unwrap()))
        .collect();
    assert_eq!(hello_roles, [1, 2, 3, 4, 5]);
    for role in Role::ALL {
        let statuses = &per_topic[&format!("/{role}/status")];
        assert_eq!(statuses.len(), 3);
        let last = &statuses[2];
        assert_eq!(u32::from_le_bytes(last[offset_of!(Status, role)..][..4].try_into().unwrap()), role.code());
        let t0 = u64_at(last, offset_of!(Status, t0_mono_ns));
        assert_eq!(t0, if role == Role::Launcher { 123_456_789 } else { 0 });
    }
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    assert_eq!((summary.channels.len(), summary.schemas.len()), (6, 2), "a channel per status role, two schemas");
}

/// Many chunks' worth of messages (the paper run's mix: measurement, truth, estimate per
/// tick), written with `compression`.
fn long_recording(compression: ChunkCompression, ticks: u64) -> Vec<u8> {
    let run = RunId::new("rec-long").unwrap();
    let mut w =
        McapWriter::new(Cursor::new(Vec::new()), RecordOptions { run, deterministic: true, compression }).unwrap();
    for k in 0..ticks {
        let x = k as f64 * 1e-3;
        let mut m = Measurement { pose: [x.sin(), x.cos(), 0.1 * x], ..Measurement::default() };
        m.header.seq = k;
        m.header.t_sim_ns = k * 1_000_000;
        w.write(TopicKind::Measurement, &m).unwrap();
        let mut t = Truth::default();
        t.header.seq = k;
        t.header.t_sim_ns = k * 1_000_000;
        t.state[0] = x;
        w.write(TopicKind::Truth, &t).unwrap();
        let mut e = Estimate::default();
        e.header.seq = k;
        e.header.t_sim_ns = k * 1_000_000;
        e.x[0] = x.sin();
        e.p[7] = 1.0 / (1.0 + x);
        w.write(TopicKind::Estimate, &e).unwrap();
    }
    assert_eq!(w.messages(), 3 * ticks);
    w.finish().unwrap().into_inner()
}

#[test]
fn every_chunk_compression_reads_back_to_the_same_messages_with_a_chunk_index() {
    let ticks = 3000; // ~3 MB of messages: several 1 MiB chunks
    let plain = long_recording(ChunkCompression::None, ticks);
    let messages = |bytes: &[u8]| -> Vec<(String, u64, Vec<u8>)> {
        mcap::MessageStream::new(bytes)
            .unwrap()
            .map(|m| m.unwrap())
            .map(|m| (m.channel.topic.clone(), m.log_time, m.data.into_owned()))
            .collect()
    };
    let want = messages(&plain);
    assert_eq!(want.len(), 3 * ticks as usize);
    for compression in [ChunkCompression::None, ChunkCompression::Zstd, ChunkCompression::Lz4] {
        let bytes = long_recording(compression, ticks);
        assert_eq!(bytes, long_recording(compression, ticks), "{compression:?}: deterministic bytes");
        assert!(messages(&bytes) == want, "{compression:?}: the same messages in the same order");
        let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
        assert!(summary.chunk_indexes.len() >= 3, "{compression:?}: {} chunks", summary.chunk_indexes.len());
        for c in &summary.chunk_indexes {
            assert_eq!(c.compression, compression.mcap_name());
            assert!(c.uncompressed_size <= rcdpr_wire::mcap::CHUNK_SIZE + 4096, "chunk of {}", c.uncompressed_size);
            // Random access: each chunk's messages read on their own, from its index.
            let in_chunk = summary.stream_chunk(&bytes, c).unwrap().count();
            assert!(in_chunk > 0);
        }
        assert_eq!(summary.stats.unwrap().message_count, 3 * ticks);
        if compression != ChunkCompression::None {
            assert!(bytes.len() < plain.len(), "{compression:?}: {} bytes, uncompressed {}", bytes.len(), plain.len());
        }
    }
}

/// A stream that fails once `limit` bytes were written.
struct Failing {
    inner: Cursor<Vec<u8>>,
    limit: u64,
}

impl Write for Failing {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        if self.inner.position() + buf.len() as u64 > self.limit {
            return Err(std::io::Error::other("disk full"));
        }
        self.inner.write(buf)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

impl Seek for Failing {
    fn seek(&mut self, pos: SeekFrom) -> std::io::Result<u64> {
        self.inner.seek(pos)
    }
}

#[test]
fn a_write_error_on_the_writer_thread_reaches_the_caller() {
    let run = RunId::new("rec-fail").unwrap();
    let sink = Failing { inner: Cursor::new(Vec::new()), limit: 2 << 20 };
    let options = RecordOptions { run, deterministic: true, compression: ChunkCompression::None };
    let mut w = McapWriter::new(sink, options).unwrap();
    let mut first_error = None;
    for k in 0..20_000u64 {
        let mut e = Estimate::default();
        e.header.t_sim_ns = k * 1_000_000;
        if let Err(err) = w.write(TopicKind::Estimate, &e) {
            first_error = Some(err);
            break;
        }
    }
    let err = first_error.expect("writing 15 MB into a 2 MB stream fails");
    assert!(matches!(err, WireError::Record { .. }), "{err:?}");
    assert!(format!("{err}").contains("write a message"), "{err}");
    // Later calls keep failing, and so does finishing.
    assert!(w.write(TopicKind::Estimate, &Estimate::default()).is_err());
    assert!(w.finish().is_err());
}
