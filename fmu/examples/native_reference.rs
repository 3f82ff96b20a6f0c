//! Write the native plant's trajectory of the oracle experiment
//! (`rcdpr_fmu::reference`) as CSV: `cargo run --release -p rcdpr-fmu --example
//! native_reference -- fmu/tests/reference/native_reference.csv` regenerates the committed
//! copy that the Rust tests and `.ci/oracles/fmu_fmpy.sh` compare the FMU with.

fn main() -> std::io::Result<()> {
    let out = std::env::args().nth(1).unwrap_or_else(|| "fmu/tests/reference/native_reference.csv".to_string());
    std::fs::write(&out, rcdpr_fmu::reference::to_csv(&rcdpr_fmu::reference::native()))?;
    println!("{out}");
    Ok(())
}
