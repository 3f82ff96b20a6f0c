//! Pins the wire layout: offsets and sizes computed from each type's field list equal the
//! compiler's `#[repr(C)]` layout (`offset_of!`, `size_of`), there is no hidden padding, the
//! type names carry the protocol version, the byte encoding equals the size, the JSON
//! parses and matches its schema's field list, and `bridge/README.md` shows these tables.

// `ZeroCopySend::type_name` is an `unsafe fn` (it only reads a string constant).
#![allow(unsafe_code)]

use core::mem::{align_of, offset_of, size_of};

use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;
use rcdpr_wire::samples::HELLO_MAGIC;
use rcdpr_wire::{Command, Estimate, Header, Hello, Measurement, Message, PROTOCOL_VERSION, Plan, Status, Truth};

macro_rules! assert_layout {
    ($t:ty, [$($($f:ident).+),+ $(,)?]) => {{
        let rows = <$t>::layout();
        let expected: Vec<(&str, usize)> = vec![$((stringify!($($f).+), offset_of!($t, $($f).+))),+];
        assert_eq!(rows.len(), expected.len(), "{}: field count", stringify!($t));
        for (row, (path, offset)) in rows.iter().zip(&expected) {
            let last = path.rsplit('.').next().unwrap().trim();
            assert_eq!(row.name, last, "{}: field order", stringify!($t));
            assert_eq!(row.offset, *offset, "{}: offset of {path}", stringify!($t));
        }
        let total: usize = rows.iter().map(|r| r.size).sum();
        assert_eq!(total, size_of::<$t>(), "{}: fields must cover the struct with no hidden padding", stringify!($t));
        assert_eq!(align_of::<$t>(), 8, "{}: alignment", stringify!($t));
        let mut bytes = Vec::new();
        <$t>::default().encode(&mut bytes);
        assert_eq!(bytes.len(), size_of::<$t>());
    }};
}

#[test]
fn offsets_and_sizes_match_repr_c() {
    assert_layout!(
        Measurement,
        [header.seq, header.t_sim_ns, header.t_wall_send_ns, header.protocol, header.source, pose, joints]
    );
    assert_layout!(
        Truth,
        [
            header.seq,
            header.t_sim_ns,
            header.t_wall_send_ns,
            header.protocol,
            header.source,
            state,
            joints,
            slider_vel,
            tension,
            stiffness,
            health
        ]
    );
    assert_layout!(
        Estimate,
        [
            header.seq,
            header.t_sim_ns,
            header.t_wall_send_ns,
            header.protocol,
            header.source,
            x,
            p,
            weights,
            mode_x,
            most_probable,
            _pad
        ]
    );
    assert_layout!(
        Command,
        [
            header.seq,
            header.t_sim_ns,
            header.t_wall_send_ns,
            header.protocol,
            header.source,
            q,
            v_des,
            carrot,
            path_done,
            flags
        ]
    );
    assert_layout!(
        Plan,
        [
            header.seq,
            header.t_sim_ns,
            header.t_wall_send_ns,
            header.protocol,
            header.source,
            x0,
            q0,
            kappa,
            lambda,
            valid,
            _pad
        ]
    );
    assert_layout!(
        Hello,
        [header.seq, header.t_sim_ns, header.t_wall_send_ns, header.protocol, header.source, magic, role, pid]
    );
    assert_layout!(
        Status,
        [
            header.seq,
            header.t_sim_ns,
            header.t_wall_send_ns,
            header.protocol,
            header.source,
            ticks,
            role,
            pid,
            state,
            error,
            t0_mono_ns
        ]
    );
    // The sizes the README states.
    assert_eq!(size_of::<Header>(), 32);
    assert_eq!(
        [size_of::<Measurement>(), size_of::<Truth>(), size_of::<Estimate>(), size_of::<Command>()],
        [120, 272, 768, 136]
    );
    assert_eq!([size_of::<Plan>(), size_of::<Hello>(), size_of::<Status>()], [960, 48, 64]);
}

#[test]
fn frozen_parts_never_move() {
    // A peer of any version reads the protocol at byte 24 of every sample.
    assert_eq!(offset_of!(Header, protocol), 24);
    assert_eq!(offset_of!(Hello, magic), 32);
    assert_eq!(HELLO_MAGIC.to_le_bytes(), *b"RCDPRHEL");
    assert_eq!(unsafe { Header::type_name() }, "rcdpr::Header");
    assert_eq!(unsafe { Hello::type_name() }, "rcdpr::control::Hello");
}

#[test]
fn type_names_match_and_carry_the_version() {
    fn check<T: Message>() {
        assert_eq!(unsafe { <T as ZeroCopySend>::type_name() }, T::TYPE_NAME);
    }
    check::<Measurement>();
    check::<Truth>();
    check::<Estimate>();
    check::<Command>();
    check::<Plan>();
    check::<Hello>();
    check::<Status>();
    let suffix = format!("::v{PROTOCOL_VERSION}");
    for name in [
        Measurement::TYPE_NAME,
        Truth::TYPE_NAME,
        Estimate::TYPE_NAME,
        Command::TYPE_NAME,
        Plan::TYPE_NAME,
        Status::TYPE_NAME,
    ] {
        assert!(name.ends_with(&suffix), "{name} must end with {suffix}: bump the type names with the protocol");
    }
}

#[test]
fn encoding_is_the_in_memory_little_endian_layout() {
    let mut e = Estimate::default();
    e.header.seq = 0x0102_0304_0506_0708;
    e.header.protocol = 7;
    e.p[7] = 1.5; // P[1][1]
    e.mode_x[2][3] = -2.0;
    e.most_probable = 3;
    let mut bytes = Vec::new();
    e.encode(&mut bytes);
    assert_eq!(&bytes[0..8], &0x0102_0304_0506_0708u64.to_le_bytes());
    assert_eq!(&bytes[24..28], &7u32.to_le_bytes());
    let p = offset_of!(Estimate, p) + 7 * 8;
    assert_eq!(&bytes[p..p + 8], &1.5f64.to_le_bytes());
    let m = offset_of!(Estimate, mode_x) + (2 * 6 + 3) * 8;
    assert_eq!(&bytes[m..m + 8], &(-2.0f64).to_le_bytes());
    let mp = offset_of!(Estimate, most_probable);
    assert_eq!(&bytes[mp..mp + 4], &3u32.to_le_bytes());
}

/// The ROS 2 definition read back the way a CDR decoder reads it: every field aligned to
/// its element size from the start of the body (plain CDR), sizes from the type — the
/// offsets must be those of the `#[repr(C)]` struct, and the body its whole size, so the
/// recorded CDR message is the sample's memory after the 4-byte encapsulation header.
#[test]
fn ros2msg_schema_is_the_repr_c_layout_in_cdr() {
    fn check<T: Message>(sample: T) {
        let schema = T::schema_ros2msg();
        let layout = T::layout();
        let fields: Vec<&str> = schema.lines().filter(|l| !l.starts_with('#') && !l.trim().is_empty()).collect();
        assert_eq!(fields.len(), layout.len(), "{}: one line per field\n{schema}", T::TYPE_NAME);
        let mut offset = 0usize;
        for (line, row) in fields.iter().zip(&layout) {
            let decl = line.split('#').next().unwrap().trim();
            let (ty, name) = decl.split_once(' ').unwrap();
            let (base, n) = match ty.split_once('[') {
                Some((b, rest)) => (b, rest.trim_end_matches(']').parse::<usize>().unwrap()),
                None => (ty, 1),
            };
            let size = match base {
                "float64" | "uint64" => 8,
                "uint32" => 4,
                other => panic!("{}: unexpected type {other}", T::TYPE_NAME),
            };
            assert!(name.starts_with(|c: char| c.is_ascii_lowercase()), "ROS field name {name}");
            assert_eq!(name, row.name.trim_start_matches('_'));
            offset = offset.div_ceil(size) * size; // CDR alignment
            assert_eq!(offset, row.offset, "{}: CDR offset of {name}", T::TYPE_NAME);
            assert_eq!(n * size, row.size, "{}: size of {name}", T::TYPE_NAME);
            offset += n * size;
        }
        assert_eq!(offset, core::mem::size_of::<T>(), "{}: CDR body = the struct", T::TYPE_NAME);
        let mut cdr = Vec::new();
        sample.encode_cdr(&mut cdr);
        let mut raw = Vec::new();
        sample.encode(&mut raw);
        assert_eq!(&cdr[..4], &[0, 1, 0, 0]);
        assert_eq!(&cdr[4..], &raw[..]);
        assert!(T::ros2_name().starts_with("rcdpr/msg/"));
    }
    let mut e = Estimate::default();
    e.p[6 * 2 + 5] = 0.25;
    e.x[0] = f64::NAN;
    check(e);
    check(Measurement::default());
    check(Truth::default());
    check(Command::default());
    check(Plan::default());
    check(Hello::default());
    check(Status::default());
    assert_eq!(Estimate::ros2_name(), "rcdpr/msg/Estimate");
    assert!(Estimate::schema_ros2msg().contains("float64[36] p  # "));
}

#[test]
fn readme_shows_the_layout_tables() {
    let readme = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../bridge/README.md")).unwrap();
    let tables = [
        ("Measurement", Measurement::layout_markdown()),
        ("Truth", Truth::layout_markdown()),
        ("Estimate", Estimate::layout_markdown()),
        ("Command", Command::layout_markdown()),
        ("Plan", Plan::layout_markdown()),
        ("Hello", Hello::layout_markdown()),
        ("Status", Status::layout_markdown()),
    ];
    let mut missing = String::new();
    for (name, table) in &tables {
        if !readme.contains(table.as_str()) {
            missing.push_str(&format!("\n#### {name}\n\n{table}"));
        }
    }
    assert!(missing.is_empty(), "README.md lacks these layout tables (paste them in):\n{missing}");
}
