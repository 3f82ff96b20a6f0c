//! The field machinery every sample type describes itself with: a borrowed view of one
//! field's values ([`Field`], [`Values`]), one row of a byte layout ([`FieldLayout`]), and
//! the branch-free finiteness checks of the data samples ([`finite`], [`finite_or_absent`]).
//!
//! A leaf: it knows no sample type. [`crate::samples`] lists its fields with it and
//! [`crate::wire`] derives the encodings from those lists.

/// A borrowed view of one field's values (a scalar is a slice of length 1).
#[derive(Debug, Clone, Copy)]
pub enum Values<'a> {
    /// IEEE-754 binary64.
    F64(&'a [f64]),
    /// Unsigned 64-bit integers.
    U64(&'a [u64]),
    /// Unsigned 32-bit integers.
    U32(&'a [u32]),
}

impl Values<'_> {
    /// Number of elements.
    pub fn len(&self) -> usize {
        match self {
            Values::F64(v) => v.len(),
            Values::U64(v) => v.len(),
            Values::U32(v) => v.len(),
        }
    }
    /// True when there are no elements (never for a contract field).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Size of one element in bytes.
    pub fn elem_size(&self) -> usize {
        match self {
            Values::F64(_) | Values::U64(_) => 8,
            Values::U32(_) => 4,
        }
    }
    /// The element type's name in the layout table: `f64`, `u64` or `u32`.
    pub fn type_name(&self) -> &'static str {
        match self {
            Values::F64(_) => "f64",
            Values::U64(_) => "u64",
            Values::U32(_) => "u32",
        }
    }
}

/// One field of a sample: name, shape (`[]` scalar, `[n]` vector, `[r, c]` row-major
/// matrix), unit or meaning, values.
#[derive(Debug, Clone, Copy)]
pub struct Field<'a> {
    /// Field name, as in the Rust struct and the JSON.
    pub name: &'static str,
    /// Shape; the product of the dimensions is the element count (1 for a scalar).
    pub shape: &'static [usize],
    /// Unit or meaning, for the docs and the schema.
    pub unit: &'static str,
    /// The values.
    pub values: Values<'a>,
}

/// One row of a type's byte layout.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FieldLayout {
    /// Field name.
    pub name: &'static str,
    /// Element type: `f64`, `u64` or `u32`.
    pub type_name: &'static str,
    /// Shape (see [`Field::shape`]).
    pub shape: &'static [usize],
    /// Byte offset from the start of the sample.
    pub offset: usize,
    /// Size in bytes.
    pub size: usize,
    /// Unit or meaning.
    pub unit: &'static str,
}

/// Whether every value of `v` is finite, without a branch per value (the fold vectorises).
#[inline]
pub fn finite(v: &[f64]) -> bool {
    v.iter().fold(true, |ok, x| ok & x.is_finite())
}

/// Whether `v` is all finite, or all NaN (a group a plant does not provide: absent).
#[inline]
pub fn finite_or_absent(v: &[f64]) -> bool {
    finite(v) || v.iter().all(|x| x.is_nan())
}

// ---- constructors the sample types list their fields with ----

/// An `f64` field.
pub(crate) fn f64s<'a>(name: &'static str, shape: &'static [usize], unit: &'static str, v: &'a [f64]) -> Field<'a> {
    Field { name, shape, unit, values: Values::F64(v) }
}
/// A `u32` field.
pub(crate) fn u32s<'a>(name: &'static str, shape: &'static [usize], unit: &'static str, v: &'a [u32]) -> Field<'a> {
    Field { name, shape, unit, values: Values::U32(v) }
}
/// A `u64` field.
pub(crate) fn u64s<'a>(name: &'static str, shape: &'static [usize], unit: &'static str, v: &'a [u64]) -> Field<'a> {
    Field { name, shape, unit, values: Values::U64(v) }
}
/// The shape of a scalar.
pub(crate) const SCALAR: &[usize] = &[];
