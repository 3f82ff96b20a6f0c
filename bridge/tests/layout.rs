//! Pins the wire layout: offsets and sizes computed from each type's field list equal the
//! compiler's `#[repr(C)]` layout (`offset_of!`, `size_of`), there is no hidden padding, the
//! type names carry the protocol version, the byte encoding equals the size, the JSON
//! parses and matches its schema's field list, and `bridge/README.md` shows these tables.

// `ZeroCopySend::type_name` is an `unsafe fn` (it only reads a string constant).
#![allow(unsafe_code)]

use core::mem::{align_of, offset_of, size_of};

use iceoryx2::prelude::ZeroCopySend;
use rcdpr_bridge::samples::HELLO_MAGIC;
use rcdpr_bridge::{Command, Estimate, Header, Hello, Measurement, Message, PROTOCOL_VERSION, Plan, Status, Truth};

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
            _pad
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
            error
        ]
    );
    // The sizes the README states.
    assert_eq!(size_of::<Header>(), 32);
    assert_eq!(
        [size_of::<Measurement>(), size_of::<Truth>(), size_of::<Estimate>(), size_of::<Command>()],
        [120, 272, 768, 136]
    );
    assert_eq!([size_of::<Plan>(), size_of::<Hello>(), size_of::<Status>()], [960, 48, 56]);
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

#[test]
fn json_parses_and_matches_the_schema() {
    fn check<T: Message>(sample: T) -> serde_json::Value {
        let v: serde_json::Value = serde_json::from_str(&sample.to_json()).expect("valid JSON");
        let schema: serde_json::Value = serde_json::from_str(&T::schema_json()).expect("valid schema JSON");
        assert_eq!(schema["title"], T::TYPE_NAME);
        let props = schema["properties"].as_object().unwrap();
        let obj = v.as_object().unwrap();
        let a: std::collections::BTreeSet<&String> = props.keys().collect();
        let b: std::collections::BTreeSet<&String> = obj.keys().collect();
        assert_eq!(a, b, "{}: JSON keys = schema properties", T::TYPE_NAME);
        for (k, s) in props {
            // Array lengths as the schema says, nested for matrices.
            let mut val = &obj[k];
            let mut sch = s;
            while sch["type"] == "array" {
                let n = sch["minItems"].as_u64().unwrap() as usize;
                assert_eq!(val.as_array().unwrap().len(), n, "{k}");
                val = &val[0];
                sch = &sch["items"];
            }
        }
        v
    }
    let mut e = Estimate::default();
    e.p[6 * 2 + 5] = 0.25; // P[2][5]
    e.mode_x[6][0] = 1e-7;
    e.x[0] = f64::NAN;
    let v = check(e);
    assert_eq!(v["p"][2][5], 0.25);
    assert_eq!(v["mode_x"][6][0], 1e-7);
    assert!(v["x"][0].is_null());
    check(Measurement::default());
    check(Truth::default());
    check(Command::default());
    check(Plan::default());
    check(Hello::default());
    check(Status::default());
}

#[test]
fn readme_shows_the_layout_tables() {
    let readme = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/README.md")).unwrap();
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
