//! Packaging: the `.fmu` archive (a zip) of one FMI version: `modelDescription.xml` and
//! `binaries/<platform>/rcdpr_plant.so`, deflated, with fixed timestamps so the same
//! inputs give the same bytes.

use std::fs::File;
use std::io::Write;
use std::path::Path;

use zip::write::SimpleFileOptions;
use zip::{CompressionMethod, DateTime, ZipWriter};

use crate::xml::{FmiVersion, MODEL_IDENTIFIER, model_description};

/// Why packaging failed.
#[derive(Debug, thiserror::Error)]
pub enum PackageError {
    /// Reading the shared library or writing the archive.
    #[error("{what} `{path}`: {source}")]
    Io {
        /// What was being done.
        what: &'static str,
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// The zip writer failed.
    #[error("writing `{path}`: {source}")]
    Zip {
        /// The archive.
        path: String,
        /// The cause.
        source: zip::result::ZipError,
    },
}

/// The path of the binary inside the archive for `version`.
pub fn binary_path(version: FmiVersion) -> String {
    format!("binaries/{}/{MODEL_IDENTIFIER}.so", version.platform_dir())
}

/// Write `out` (`<file>.fmu`): the FMI `version` model description and `so_path` (the
/// built `librcdpr_fmu.so`, which exports both versions' functions) as its Linux x86-64
/// binary.
pub fn package(version: FmiVersion, so_path: &Path, out: &Path) -> Result<(), PackageError> {
    let io = |what, path: &Path| {
        let path = path.display().to_string();
        move |source| PackageError::Io { what, path, source }
    };
    let so = std::fs::read(so_path).map_err(io("reading the shared library", so_path))?;
    let file = File::create(out).map_err(io("creating", out))?;
    let zerr = |source| PackageError::Zip { path: out.display().to_string(), source };
    let mut zip = ZipWriter::new(file);
    let opts = SimpleFileOptions::default()
        .compression_method(CompressionMethod::Deflated)
        .last_modified_time(DateTime::default())
        .unix_permissions(0o644);
    zip.start_file("modelDescription.xml", opts).map_err(zerr)?;
    zip.write_all(model_description(version).as_bytes()).map_err(io("writing", out))?;
    zip.start_file(binary_path(version), opts.unix_permissions(0o755)).map_err(zerr)?;
    zip.write_all(&so).map_err(io("writing", out))?;
    zip.finish().map_err(zerr)?;
    Ok(())
}
