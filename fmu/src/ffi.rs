//! Helpers shared by the two C layers: borrowing the importer's arrays and strings, and
//! turning a panic into an error status instead of unwinding across the C boundary.

use std::ffi::{CStr, c_char};
use std::panic::{AssertUnwindSafe, catch_unwind};

/// The importer's array `(ptr, n)` as a slice; `None` if `ptr` is null while `n > 0`.
///
/// # Safety
/// If `ptr` is non-null it must point to `n` initialised values valid for the call.
pub unsafe fn slice<'a, T>(ptr: *const T, n: usize) -> Option<&'a [T]> {
    if n == 0 {
        Some(&[])
    } else if ptr.is_null() {
        None
    } else {
        // SAFETY: non-null and, by the caller's contract, `n` valid values.
        Some(unsafe { std::slice::from_raw_parts(ptr, n) })
    }
}

/// The importer's output array `(ptr, n)` as a mutable slice; `None` if null while `n > 0`.
///
/// # Safety
/// If `ptr` is non-null it must point to `n` writable values valid for the call.
pub unsafe fn slice_mut<'a, T>(ptr: *mut T, n: usize) -> Option<&'a mut [T]> {
    if n == 0 {
        Some(&mut [])
    } else if ptr.is_null() {
        None
    } else {
        // SAFETY: non-null and, by the caller's contract, `n` writable values.
        Some(unsafe { std::slice::from_raw_parts_mut(ptr, n) })
    }
}

/// The importer's C string, lossily as UTF-8 (`""` for null).
///
/// # Safety
/// If `s` is non-null it must be a NUL-terminated string valid for the call.
pub unsafe fn string(s: *const c_char) -> String {
    if s.is_null() {
        String::new()
    } else {
        // SAFETY: non-null and NUL-terminated by the caller's contract.
        unsafe { CStr::from_ptr(s) }.to_string_lossy().into_owned()
    }
}

/// Run `f`, mapping a panic to `Err` with its message (a panic must not unwind into C).
pub fn guard<R>(f: impl FnOnce() -> R) -> Result<R, String> {
    catch_unwind(AssertUnwindSafe(f)).map_err(|p| {
        p.downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| p.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "panic".to_string())
    })
}

/// A Rust string as a C string for a log callback (interior NULs replaced).
pub fn cstring(s: &str) -> std::ffi::CString {
    std::ffi::CString::new(s.replace('\0', " ")).expect("no NUL left")
}

/// A refused call: its log message.
pub struct Fail(pub String);

impl From<crate::FmuError> for Fail {
    fn from(e: crate::FmuError) -> Self {
        Fail(e.to_string())
    }
}

impl Fail {
    /// A null array or pointer argument.
    pub fn null(arg: &str) -> Fail {
        Fail(format!("argument `{arg}` is null"))
    }
}
