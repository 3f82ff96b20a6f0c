//! Compiles the FMI 2 logger shim (`src/fmi2_logger.c`): `fmi2CallbackLogger` is variadic
//! (a printf-style format and its arguments), which stable Rust cannot define. The shim
//! formats the message with `vsnprintf` and hands the text to a plain `extern "C"` Rust
//! function whose address travels in the component environment.

fn main() {
    println!("cargo:rerun-if-changed=src/fmi2_logger.c");
    cc::Build::new().file("src/fmi2_logger.c").warnings(true).extra_warnings(true).compile("rcdpr_fmi2_logger");
}
