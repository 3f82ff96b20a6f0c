//! The [`Message`] trait every sample type implements, and everything derived from a type's
//! field list: the little-endian byte encoding, the ROS 2 message definition and CDR
//! messages of the MCAP recording, and the byte layout table of `bridge/README.md`; and the
//! CSV number formatting of the root package's writers ([`push_f64_display`]).
//!
//! Each type lists its fields once, in declaration order ([`Message::visit`], as [`Field`]s:
//! the field machinery lives in a leaf module that the sample types use too, re-exported
//! here); the tests check that the offsets computed from that list equal
//! `core::mem::offset_of!`, so the description cannot drift from the `#[repr(C)]` struct.

use core::fmt::Write as _;

use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;

pub use crate::field::{Field, FieldLayout, Values, finite, finite_or_absent};
use crate::header::Header;

/// A sample type of the contract. Implemented by every type in [`crate::samples`].
pub trait Message: Copy + core::fmt::Debug + Default + ZeroCopySend + Send + 'static {
    /// The iceoryx2 type name (identical to the `#[type_name]` attribute; checked by a test).
    const TYPE_NAME: &'static str;
    /// One line saying what the sample is.
    const DOC: &'static str;
    /// The header.
    fn header(&self) -> &Header;
    /// The header, mutable (the publisher stamps it).
    fn header_mut(&mut self) -> &mut Header;
    /// Calls `f` on every field in declaration order; the header's five fields come first.
    fn visit(&self, f: &mut dyn FnMut(&Field<'_>));

    /// Whether every `f64` field is finite (no NaN, no ±∞): what a consumer requires of a
    /// data sample (protocol 3). The data samples override this with a branch-free pass
    /// over their fields; this default walks [`Message::visit`].
    fn all_finite(&self) -> bool {
        self.first_non_finite().is_none()
    }
    /// The first non-finite `f64` value: field name, flat index within the field, value
    /// (for the message that rejects the sample).
    fn first_non_finite(&self) -> Option<(&'static str, usize, f64)> {
        let mut found = None;
        self.visit(&mut |field| {
            if found.is_none()
                && let Values::F64(v) = field.values
                && let Some((i, x)) = v.iter().enumerate().find(|(_, x)| !x.is_finite())
            {
                found = Some((field.name, i, *x));
            }
        });
        found
    }

    /// Appends the sample's bytes, little-endian, fields in order, no padding beyond the
    /// explicit `_pad` fields: on a little-endian machine identical to the in-memory bytes.
    fn encode(&self, out: &mut Vec<u8>) {
        self.visit(&mut |field| match field.values {
            Values::F64(v) => v.iter().for_each(|x| out.extend_from_slice(&x.to_le_bytes())),
            Values::U64(v) => v.iter().for_each(|x| out.extend_from_slice(&x.to_le_bytes())),
            Values::U32(v) => v.iter().for_each(|x| out.extend_from_slice(&x.to_le_bytes())),
        });
    }
    /// The MCAP schema name: `rcdpr/msg/<Type>` (a ROS 2 message name; the contract's
    /// versioned type name is in the channel metadata `type_name`).
    fn ros2_name() -> String {
        let short = Self::TYPE_NAME
            .split("::")
            .filter(|seg| seg.starts_with(|c: char| c.is_ascii_uppercase()))
            .last()
            .unwrap_or("Sample");
        format!("rcdpr/msg/{short}")
    }
    /// The ROS 2 `.msg` definition of the sample (MCAP schema encoding `ros2msg`): the
    /// header's five fields flattened, then the payload, one line per field in
    /// declaration order (`float64`/`uint64`/`uint32`, matrices flattened row-major to
    /// fixed arrays; `_pad` is spelt `pad`, as ROS names must start with a letter), each
    /// with its unit as a comment. Because every field of the contract is naturally
    /// aligned and there is no implicit padding, the little-endian CDR body of this
    /// definition is byte for byte the `#[repr(C)]` sample ([`Message::encode_cdr`]).
    fn schema_ros2msg() -> String {
        let mut s = format!("# {} ({})\n", Self::DOC.replace('\n', " "), Self::TYPE_NAME);
        Self::default().visit(&mut |field| {
            let ty = match field.values {
                Values::F64(_) => "float64",
                Values::U64(_) => "uint64",
                Values::U32(_) => "uint32",
            };
            let n: usize = field.shape.iter().product();
            let dims = match field.shape {
                [] => String::new(),
                _ => format!("[{n}]"),
            };
            let shape = match field.shape {
                [r, c] => format!(" ({r}x{c}, row-major)"),
                _ => String::new(),
            };
            let name = field.name.trim_start_matches('_');
            let _ = writeln!(s, "{ty}{dims} {name}  # {}{shape}", field.unit.replace('\n', " "));
        });
        s
    }
    /// The sample as an MCAP `cdr` message: the 4-byte CDR encapsulation header of
    /// little-endian plain CDR (`00 01 00 00`) followed by [`Message::encode`]. Replaces
    /// the contents of `out`.
    fn encode_cdr(&self, out: &mut Vec<u8>) {
        out.clear();
        out.extend_from_slice(&[0x00, 0x01, 0x00, 0x00]);
        self.encode(out);
    }
    /// The byte layout, computed from the field list (see [`FieldLayout`]).
    fn layout() -> Vec<FieldLayout> {
        let mut rows = Vec::new();
        let mut offset = 0;
        Self::default().visit(&mut |field| {
            let size = field.values.len() * field.values.elem_size();
            rows.push(FieldLayout {
                name: field.name,
                type_name: field.values.type_name(),
                shape: field.shape,
                offset,
                size,
                unit: field.unit,
            });
            offset += size;
        });
        rows
    }
    /// The layout as a Markdown table (the one in `bridge/README.md`).
    fn layout_markdown() -> String {
        let mut s = String::from("| offset | size | field | type | unit / meaning |\n|---:|---:|---|---|---|\n");
        for r in Self::layout() {
            let ty = match r.shape {
                [] => r.type_name.to_string(),
                [n] => format!("{}[{n}]", r.type_name),
                [a, b] => format!("{}[{a}][{b}]", r.type_name),
                _ => format!("{}{:?}", r.type_name, r.shape),
            };
            let _ = writeln!(s, "| {} | {} | `{}` | `{ty}` | {} |", r.offset, r.size, r.name, r.unit);
        }
        s
    }
}

/// Appends `v` exactly as `format!("{v}")` (`Display`) writes it — shortest round-trip
/// digits in plain decimal notation, `NaN`, `inf`, `-inf`, `-0` — but several times faster
/// (digits from `zmij`, laid out here). For CSV writers whose bytes must not change.
///
/// The two algorithms pick the same digits except when the value lies exactly halfway
/// between two shortest candidates (zmij rounds such a tie to even, `core::fmt` up). A tie
/// needs an exact decimal expansion of at most 18 significant digits; a value `m · 2^e`
/// (`m` odd) with `e ≤ -27` has at least 19 (those of `m · 5^-e`), and an integer below
/// 2^53 is printed exactly by both. Everything else goes through `core::fmt`.
pub fn push_f64_display(out: &mut String, v: f64) {
    use core::fmt::Write as _;
    if !v.is_finite() || !tie_free(v) {
        let _ = write!(out, "{v}");
        return;
    }
    let mut buf = zmij::Buffer::new();
    let text = buf.format_finite(v);
    let (neg, text) = match text.strip_prefix('-') {
        Some(rest) => (true, rest),
        None => (false, text),
    };
    let (mantissa, exp) = match text.split_once('e') {
        Some((m, e)) => (m, e.parse::<i32>().unwrap_or(0)),
        None => (text, 0),
    };
    // The significant digits and the position of the decimal point relative to them.
    let (int_part, frac_part) = mantissa.split_once('.').unwrap_or((mantissa, ""));
    let mut digits = [0u8; 40];
    let mut n = 0;
    let mut point = int_part.len() as i32 + exp;
    for &c in int_part.as_bytes().iter().chain(frac_part.as_bytes()) {
        if n == 0 && c == b'0' {
            point -= 1; // leading zero
            continue;
        }
        if n < digits.len() {
            digits[n] = c;
            n += 1;
        }
    }
    while n > 0 && digits[n - 1] == b'0' {
        n -= 1;
    }
    if neg {
        out.push('-');
    }
    if n == 0 {
        out.push('0');
        return;
    }
    let digits = core::str::from_utf8(&digits[..n]).unwrap_or("0");
    if point <= 0 {
        out.push_str("0.");
        for _ in 0..-point {
            out.push('0');
        }
        out.push_str(digits);
    } else if point as usize >= n {
        out.push_str(digits);
        for _ in n..point as usize {
            out.push('0');
        }
    } else {
        out.push_str(&digits[..point as usize]);
        out.push('.');
        out.push_str(&digits[point as usize..]);
    }
}

/// True when `v` (finite) cannot lie halfway between two shortest decimal candidates (see
/// [`push_f64_display`]).
fn tie_free(v: f64) -> bool {
    let bits = v.to_bits();
    let biased = ((bits >> 52) & 0x7ff) as i32;
    let frac = bits & ((1u64 << 52) - 1);
    let (m, e) = if biased == 0 { (frac, -1074) } else { (frac | (1u64 << 52), biased - 1075) };
    if m == 0 {
        return true; // ±0
    }
    let e = e + m.trailing_zeros() as i32;
    e <= -27 || (e >= 0 && v.abs() < 9_007_199_254_740_992.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn display_formatting_matches_core_fmt() {
        let mut specials = vec![
            0.0,
            -0.0,
            1.0,
            -1.0,
            0.1,
            0.5,
            10.0,
            100.0,
            1e15,
            1e16,
            1e17,
            1e21,
            1e22,
            1.5e300,
            f64::MAX,
            f64::MIN,
            f64::MIN_POSITIVE,
            5e-324,
            1e-7,
            1.234e-5,
            0.30000000000000004,
            123456.789,
            -2.5e-7,
            4.0e-4,
            1e23,
            f64::from_bits(0x4282_8f9f_f333_0240), // a tie: 2551009142368.28125
            2.5,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ];
        for e in -30..30 {
            specials.push(10f64.powi(e));
            specials.push(-1.25 * 10f64.powi(e));
        }
        // A cheap deterministic generator over all bit patterns and over typical magnitudes.
        let mut x = 0x9E37_79B9_7F4A_7C15u64;
        let mut next = || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x
        };
        for _ in 0..200_000 {
            specials.push(f64::from_bits(next()));
            let m = (next() >> 11) as f64 / (1u64 << 53) as f64;
            specials.push((m - 0.5) * 10f64.powi((next() % 40) as i32 - 20));
        }
        let mut s = String::new();
        for v in specials {
            s.clear();
            push_f64_display(&mut s, v);
            assert_eq!(s, format!("{v}"), "bits {:#x}", v.to_bits());
        }
    }
}
