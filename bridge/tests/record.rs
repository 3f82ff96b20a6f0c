//! MCAP recording: written with `McapWriter`, read back with the `mcap` crate's reader —
//! channels per service, a ROS 2 message definition per type, CDR messages that are the
//! samples' bytes,
//! log/publish times from the header stamps; deterministic mode gives identical bytes.

use core::mem::{offset_of, size_of};
use std::io::Cursor;

use rcdpr_bridge::{
    Command, Estimate, Header, McapWriter, Measurement, Message, RecordOptions, Role, RunId, Status, TopicKind,
};

fn u64_at(bytes: &[u8], offset: usize) -> u64 {
    u64::from_le_bytes(bytes[offset..offset + 8].try_into().unwrap())
}

fn record(deterministic: bool) -> Vec<u8> {
    let run = RunId::new("rec-test").unwrap();
    let mut w = McapWriter::new(Cursor::new(Vec::new()), RecordOptions { run, deterministic }).unwrap();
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
