//! Typed start values: a [`StartValue`] as configured (a number, a whole number, a flag)
//! resolved by the variable's *declared* type into the value the FMU's setter for that type
//! takes — FMI 2 `Real`/`Integer`/`Enumeration`/`Boolean`, FMI 3 `Float64`, `Int8` …
//! `UInt64`, `Enumeration` (an `Int64`), `Boolean`. A value that does not fit the declared
//! type (a fraction or an out-of-range number for an integer, a flag for a number, a number
//! for a flag, an integer a `Float64` cannot hold exactly) is an error naming the variable,
//! its type and the value; nothing is rounded or clamped.

use crate::description::{Causality, FmiVersion, ValueRef, VarType, Variability};
use crate::error::Error;
use crate::ffi::Api;
use crate::fmu::Fmu;

/// A start value as configured. Which FMI setter it goes to is decided by the variable's
/// declared type, not by the variant: `Integer(2)` may start a `Real` variable (as 2.0) and
/// `Real(7.0)` an `Integer` one (as 7); see the module documentation for what is refused.
///
/// As configuration (a scenario's `[plant.start]`) it is read untagged, trying the variants
/// in their order here: a TOML boolean is a flag, an integer an `Integer`, a float a `Real`
/// (so `2` and `2.0` stay what they were written as).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(untagged)]
pub enum StartValue {
    /// A flag.
    Boolean(bool),
    /// A signed whole number (TOML integer).
    Integer(i64),
    /// An unsigned whole number (e.g. a 64-bit seed above `i64::MAX`).
    UInt64(u64),
    /// A real number (TOML float).
    Real(f64),
}

impl From<f64> for StartValue {
    fn from(v: f64) -> Self {
        StartValue::Real(v)
    }
}

impl From<i64> for StartValue {
    fn from(v: i64) -> Self {
        StartValue::Integer(v)
    }
}

impl From<i32> for StartValue {
    fn from(v: i32) -> Self {
        StartValue::Integer(v.into())
    }
}

impl From<u64> for StartValue {
    fn from(v: u64) -> Self {
        StartValue::UInt64(v)
    }
}

impl From<u32> for StartValue {
    fn from(v: u32) -> Self {
        StartValue::UInt64(v.into())
    }
}

impl From<bool> for StartValue {
    fn from(v: bool) -> Self {
        StartValue::Boolean(v)
    }
}

impl std::fmt::Display for StartValue {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            StartValue::Real(v) => write!(f, "{v:?}"),
            StartValue::Integer(v) => write!(f, "{v}"),
            StartValue::UInt64(v) => write!(f, "{v}"),
            StartValue::Boolean(v) => write!(f, "{v}"),
        }
    }
}

/// The C type a variable is set through.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub(crate) enum Kind {
    /// FMI 2 `Real`, FMI 3 `Float64`.
    Real,
    /// FMI 2 `Integer` and `Enumeration` (`int`, 32 bits).
    Fmi2Integer,
    /// FMI 2 `Boolean` (`int`).
    Fmi2Boolean,
    Int8,
    Int16,
    Int32,
    /// FMI 3 `Int64` and `Enumeration`.
    Int64,
    UInt8,
    UInt16,
    UInt32,
    UInt64,
    /// FMI 3 `Boolean` (C `bool`).
    Fmi3Boolean,
}

impl Kind {
    fn of(version: FmiVersion, t: &VarType) -> Option<Kind> {
        let name = match t {
            VarType::Float64 => return Some(Kind::Real),
            VarType::Other(name) => name.as_str(),
        };
        Some(match (version, name) {
            (FmiVersion::V2, "Integer" | "Enumeration") => Kind::Fmi2Integer,
            (FmiVersion::V2, "Boolean") => Kind::Fmi2Boolean,
            (FmiVersion::V3, "Int8") => Kind::Int8,
            (FmiVersion::V3, "Int16") => Kind::Int16,
            (FmiVersion::V3, "Int32") => Kind::Int32,
            (FmiVersion::V3, "Int64" | "Enumeration") => Kind::Int64,
            (FmiVersion::V3, "UInt8") => Kind::UInt8,
            (FmiVersion::V3, "UInt16") => Kind::UInt16,
            (FmiVersion::V3, "UInt32") => Kind::UInt32,
            (FmiVersion::V3, "UInt64") => Kind::UInt64,
            (FmiVersion::V3, "Boolean") => Kind::Fmi3Boolean,
            _ => return None,
        })
    }

    /// The range of an integer kind.
    fn range(self) -> Option<(i128, i128)> {
        Some(match self {
            Kind::Fmi2Integer | Kind::Int32 => (i32::MIN.into(), i32::MAX.into()),
            Kind::Int8 => (i8::MIN.into(), i8::MAX.into()),
            Kind::Int16 => (i16::MIN.into(), i16::MAX.into()),
            Kind::Int64 => (i64::MIN.into(), i64::MAX.into()),
            Kind::UInt8 => (0, u8::MAX.into()),
            Kind::UInt16 => (0, u16::MAX.into()),
            Kind::UInt32 => (0, u32::MAX.into()),
            Kind::UInt64 => (0, u64::MAX.into()),
            Kind::Real | Kind::Fmi2Boolean | Kind::Fmi3Boolean => return None,
        })
    }

    /// The name of the setter a start value of this kind needs, if the binary (its
    /// function table `api`) does not export it.
    fn setter_name_if_missing(self, api: &Api) -> Option<&'static str> {
        use Kind as K;
        let (name, present) = match (api, self) {
            (_, K::Real) => return None,
            (Api::V2(a), K::Fmi2Integer) => ("fmi2SetInteger", a.set_integer.is_some()),
            (Api::V2(a), K::Fmi2Boolean) => ("fmi2SetBoolean", a.set_boolean.is_some()),
            (Api::V2(_), _) => return None,
            (Api::V3(a), k) => {
                let s = &a.setters;
                match k {
                    K::Int8 => ("fmi3SetInt8", s.int8.is_some()),
                    K::Int16 => ("fmi3SetInt16", s.int16.is_some()),
                    K::Int32 => ("fmi3SetInt32", s.int32.is_some()),
                    K::Int64 => ("fmi3SetInt64", s.int64.is_some()),
                    K::UInt8 => ("fmi3SetUInt8", s.uint8.is_some()),
                    K::UInt16 => ("fmi3SetUInt16", s.uint16.is_some()),
                    K::UInt32 => ("fmi3SetUInt32", s.uint32.is_some()),
                    K::UInt64 => ("fmi3SetUInt64", s.uint64.is_some()),
                    K::Fmi3Boolean => ("fmi3SetBoolean", s.boolean.is_some()),
                    K::Real | K::Fmi2Integer | K::Fmi2Boolean => return None,
                }
            }
        };
        (!present).then_some(name)
    }
}

/// A start value converted for its variable's setter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Scalar {
    Real(f64),
    /// Any integer kind, within its range (checked).
    Int(i128),
    Bool(bool),
}

/// One start value ready to set.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Resolved {
    pub vr: ValueRef,
    pub kind: Kind,
    pub value: Scalar,
}

/// Largest magnitude below which every integer is an exact `f64` (2^53).
const EXACT_F64: i128 = 1 << 53;

fn convert(kind: Kind, value: StartValue) -> Result<Scalar, String> {
    let whole = |v: i128| -> Result<Scalar, String> {
        match kind.range() {
            Some((lo, hi)) if (lo..=hi).contains(&v) => Ok(Scalar::Int(v)),
            Some((lo, hi)) => Err(format!("{v} is out of its range {lo}..={hi}")),
            None if kind == Kind::Real => {
                if v.abs() <= EXACT_F64 {
                    Ok(Scalar::Real(v as f64))
                } else {
                    Err(format!("{v} has no exact floating-point value (beyond 2^53)"))
                }
            }
            None => Err(format!("{v} is a number, not true or false")),
        }
    };
    match value {
        StartValue::Boolean(b) => match kind {
            Kind::Fmi2Boolean | Kind::Fmi3Boolean => Ok(Scalar::Bool(b)),
            _ => Err(format!("{b} is a flag, not a number")),
        },
        StartValue::Real(x) => match kind {
            Kind::Real => Ok(Scalar::Real(x)),
            Kind::Fmi2Boolean | Kind::Fmi3Boolean => Err(format!("{x:?} is a number, not true or false")),
            // Whole and within ±2^64 (the widest range): then exact in i128.
            _ if x.is_finite() && x.fract() == 0.0 && x.abs() < 1.9e19 => whole(x as i128),
            _ => Err(format!("{x:?} is not a whole number")),
        },
        StartValue::Integer(v) => whole(v.into()),
        StartValue::UInt64(v) => whole(v.into()),
    }
}

impl Fmu {
    /// Resolves a start value for the variable `name` by its declared type: the variable
    /// must exist, be a scalar parameter or input that is not constant, and have a type the
    /// host sets (FMI 2 `Real`, `Integer`, `Enumeration`, `Boolean`; FMI 3 `Float64`,
    /// `Int8`…`UInt64`, `Enumeration`, `Boolean`), the value must fit that type, and the
    /// binary must export that type's setter.
    /// [`Instance::with_start_values`](crate::Instance::with_start_values) does this for
    /// each start value before anything is instantiated; call it to check a configuration
    /// early.
    pub fn check_start_value(&self, name: &str, value: StartValue) -> Result<(), Error> {
        self.resolve_start(name, value).map(|_| ())
    }

    pub(crate) fn resolve_start(&self, name: &str, value: StartValue) -> Result<Resolved, Error> {
        let v = self
            .description()
            .variable(name)
            .ok_or_else(|| Error::UnknownVariable { fmu: self.name().to_owned(), name: name.to_owned() })?;
        let bad = |reason: String| Error::BadVariable { fmu: self.name().to_owned(), name: name.to_owned(), reason };
        let settable =
            matches!(v.causality, Causality::Parameter | Causality::Input) && v.variability != Variability::Constant;
        if !settable {
            return Err(bad(format!(
                "is {:?} {:?}: only non-constant parameters and inputs take start values",
                v.variability, v.causality
            )));
        }
        if v.is_array {
            return Err(bad("is an array; the host handles scalars only".to_owned()));
        }
        let type_name = match &v.var_type {
            VarType::Float64 if self.version() == FmiVersion::V2 => "Real",
            VarType::Float64 => "Float64",
            VarType::Other(t) => t.as_str(),
        };
        let kind = Kind::of(self.version(), &v.var_type)
            .ok_or_else(|| bad(format!("is {type_name}: the host sets no start values of that type")))?;
        let value = convert(kind, value).map_err(|why| bad(format!("is {type_name}: the start value {why}")))?;
        if let Some(function) = kind.setter_name_if_missing(&self.0.api) {
            return Err(Error::MissingFunction { path: self.0.path.clone(), binary: self.0.binary.clone(), function });
        }
        Ok(Resolved { vr: ValueRef(v.value_reference), kind, value })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_convert_only_when_exact_and_in_range() {
        assert_eq!(convert(Kind::Real, 2.5.into()), Ok(Scalar::Real(2.5)));
        assert_eq!(convert(Kind::Real, 3i64.into()), Ok(Scalar::Real(3.0)));
        assert!(convert(Kind::Real, StartValue::Integer((1 << 53) + 1)).unwrap_err().contains("2^53"));
        assert_eq!(convert(Kind::Fmi2Integer, 7.0.into()), Ok(Scalar::Int(7)));
        assert!(convert(Kind::Fmi2Integer, 7.5.into()).unwrap_err().contains("not a whole number"));
        assert!(convert(Kind::Fmi2Integer, f64::NAN.into()).unwrap_err().contains("not a whole number"));
        assert!(convert(Kind::Fmi2Integer, StartValue::Integer(1 << 31)).unwrap_err().contains("out of its range"));
        assert_eq!(convert(Kind::Fmi2Integer, StartValue::Integer(-(1 << 31))), Ok(Scalar::Int(-(1 << 31))));
        assert_eq!(convert(Kind::UInt64, u64::MAX.into()), Ok(Scalar::Int(u64::MAX.into())));
        assert!(convert(Kind::UInt64, StartValue::Integer(-1)).unwrap_err().contains("-1 is out of its range 0..="));
        assert_eq!(convert(Kind::Int8, StartValue::Integer(-128)), Ok(Scalar::Int(-128)));
        assert!(convert(Kind::UInt8, StartValue::Integer(256)).is_err());
        assert!(convert(Kind::Int64, StartValue::UInt64(u64::MAX)).is_err());
    }

    #[test]
    fn flags_are_flags() {
        assert_eq!(convert(Kind::Fmi3Boolean, true.into()), Ok(Scalar::Bool(true)));
        assert_eq!(convert(Kind::Fmi2Boolean, false.into()), Ok(Scalar::Bool(false)));
        assert!(convert(Kind::Fmi2Boolean, StartValue::Integer(1)).unwrap_err().contains("not true or false"));
        assert!(convert(Kind::Fmi3Boolean, 1.0.into()).unwrap_err().contains("not true or false"));
        assert!(convert(Kind::Real, true.into()).unwrap_err().contains("flag"));
        assert!(convert(Kind::UInt64, true.into()).unwrap_err().contains("flag"));
    }

    #[test]
    fn kinds_follow_the_version() {
        let t = |s: &str| VarType::Other(s.to_owned());
        assert_eq!(Kind::of(FmiVersion::V2, &t("Integer")), Some(Kind::Fmi2Integer));
        assert_eq!(Kind::of(FmiVersion::V2, &t("Enumeration")), Some(Kind::Fmi2Integer));
        assert_eq!(Kind::of(FmiVersion::V3, &t("Enumeration")), Some(Kind::Int64));
        assert_eq!(Kind::of(FmiVersion::V2, &t("UInt64")), None, "not an FMI 2 type");
        assert_eq!(Kind::of(FmiVersion::V3, &t("Integer")), None, "not an FMI 3 type");
        assert_eq!(Kind::of(FmiVersion::V3, &t("String")), None);
        assert_eq!(Kind::of(FmiVersion::V3, &t("Float32")), None);
        assert_eq!(Kind::of(FmiVersion::V3, &VarType::Float64), Some(Kind::Real));
    }
}
