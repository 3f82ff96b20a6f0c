//! A loaded FMU: the archive unpacked into a temporary directory, its model description,
//! and its binary for this platform loaded with every function the host calls resolved.
//! The directory is removed when the last [`Fmu`] handle and the last
//! [`Instance`](crate::Instance) of it are gone, after the binary is unloaded; on an error
//! while loading it is removed before the error returns.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use libloading::Library;
use tempfile::TempDir;

use crate::description::{FmiVersion, ModelDescription};
use crate::error::Error;
use crate::ffi::{Api, Fmi2Api, Fmi3Api};

/// The platform directory under `binaries/` (FMI 2 names, FMI 3 names).
fn platform_dir(version: FmiVersion) -> &'static str {
    match (version, std::env::consts::ARCH) {
        (FmiVersion::V2, "x86_64") => "linux64",
        (FmiVersion::V2, "x86") => "linux32",
        // FMI 2 defines no name for other architectures; tools use the FMI 3 one.
        (FmiVersion::V2, _) | (FmiVersion::V3, _) => match std::env::consts::ARCH {
            "x86_64" => "x86_64-linux",
            "aarch64" => "aarch64-linux",
            "x86" => "x86-linux",
            _ => "unknown-linux",
        },
    }
}

/// The shared-library suffix of this platform.
const SUFFIX: &str = std::env::consts::DLL_SUFFIX;

/// What an [`Fmu`] handle and its instances share. Fields drop in order: the function
/// table, then the library (unloaded), then the directory (removed).
pub(crate) struct Loaded {
    pub(crate) path: PathBuf,
    pub(crate) description: ModelDescription,
    pub(crate) api: Api,
    pub(crate) binary: String,
    _library: Library,
    pub(crate) dir: TempDir,
    /// An instance returned `Fatal`: the standard then forbids any call to any instance.
    pub(crate) fatal: AtomicBool,
}

/// An FMU ready to instantiate. Cheap to clone (a shared handle).
#[derive(Clone)]
pub struct Fmu(pub(crate) Arc<Loaded>);

impl std::fmt::Debug for Fmu {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Fmu")
            .field("path", &self.0.path)
            .field("model", &self.0.description.model_name)
            .field("version", &self.0.description.fmi_version)
            .field("binary", &self.0.binary)
            .field("dir", &self.0.dir.path())
            .finish()
    }
}

impl Fmu {
    /// Unpacks `path` into a new temporary directory, reads its `modelDescription.xml`,
    /// loads the Co-Simulation binary for this platform and resolves the FMI functions.
    pub fn load(path: impl AsRef<Path>) -> Result<Fmu, Error> {
        Fmu::load_in(path, std::env::temp_dir())
    }

    /// [`Fmu::load`], with the temporary directory created inside `parent` (e.g. a run's
    /// output directory) instead of the system's temporary directory.
    pub fn load_in(path: impl AsRef<Path>, parent: impl AsRef<Path>) -> Result<Fmu, Error> {
        let path = path.as_ref().to_path_buf();
        let dir = tempfile::Builder::new().prefix("rcdpr-fmu-").tempdir_in(parent).map_err(|source| Error::Io {
            path: path.clone(),
            what: "creating a temporary directory",
            source,
        })?;
        // From here on an early return drops `dir`, which removes it.
        let file =
            std::fs::File::open(&path).map_err(|source| Error::Io { path: path.clone(), what: "opening", source })?;
        let mut archive = zip::ZipArchive::new(file).map_err(|source| Error::Zip { path: path.clone(), source })?;
        let entries: Vec<String> = archive.file_names().filter_map(|n| n.ok()).map(|n| n.into_owned()).collect();
        // `extract` refuses entries that would land outside `dir` (absolute, `..`).
        archive.extract(dir.path()).map_err(|source| Error::Zip { path: path.clone(), source })?;

        let md_path = dir.path().join("modelDescription.xml");
        let xml = std::fs::read_to_string(&md_path).map_err(|source| Error::Io {
            path: path.clone(),
            what: "reading modelDescription.xml",
            source,
        })?;
        let description =
            ModelDescription::parse(&xml).map_err(|reason| Error::Description { path: path.clone(), reason })?;
        let id = description.cs_model_identifier.clone().ok_or_else(|| Error::Description {
            path: path.clone(),
            reason: "no <CoSimulation> element: the host runs Co-Simulation FMUs only".to_owned(),
        })?;

        let binary = format!("binaries/{}/{id}{SUFFIX}", platform_dir(description.fmi_version));
        let lib_path = dir.path().join(&binary);
        if !lib_path.is_file() {
            let mut available: Vec<&str> =
                entries.iter().filter(|e| e.starts_with("binaries/")).map(String::as_str).collect();
            available.retain(|e| !e.ends_with('/'));
            let available = if available.is_empty() { "no binaries".to_owned() } else { available.join(", ") };
            return Err(Error::NoBinary { path, expected: binary, available });
        }
        // SAFETY: loading runs the library's initialisers; an FMU is code the user chose to
        // run, which is the whole point of hosting it.
        let library = unsafe { Library::new(&lib_path) }.map_err(|source| {
            // FMUs that embed Python (pythonfmu) do not link libpython: the host must.
            let hint = if source.to_string().contains("undefined symbol: _Py")
                || source.to_string().contains("undefined symbol: Py")
            {
                " (the FMU embeds Python without linking it: run the host with LD_PRELOAD=<path of libpython3.x.so>)"
            } else {
                ""
            };
            Error::Load { path: path.clone(), binary: binary.clone(), hint, source }
        })?;
        let api = match description.fmi_version {
            FmiVersion::V2 => Fmi2Api::resolve(&library).map(Api::V2),
            FmiVersion::V3 => Fmi3Api::resolve(&library).map(Api::V3),
        }
        .map_err(|function| Error::MissingFunction { path: path.clone(), binary: binary.clone(), function })?;
        let reported = api.version();
        let major = match description.fmi_version {
            FmiVersion::V2 => "2.",
            FmiVersion::V3 => "3.",
        };
        if !reported.starts_with(major) {
            return Err(Error::VersionMismatch {
                path,
                binary,
                reported,
                described: description.fmi_version.to_string(),
            });
        }
        Ok(Fmu(Arc::new(Loaded {
            path,
            description,
            api,
            binary,
            _library: library,
            dir,
            fatal: AtomicBool::new(false),
        })))
    }

    /// Its model description.
    pub fn description(&self) -> &ModelDescription {
        &self.0.description
    }

    /// Its FMI version.
    pub fn version(&self) -> FmiVersion {
        self.0.description.fmi_version
    }

    /// The `.fmu` it was loaded from.
    pub fn path(&self) -> &Path {
        &self.0.path
    }

    /// The temporary directory it is unpacked in (removed when the FMU and its instances are
    /// dropped).
    pub fn unpacked_dir(&self) -> &Path {
        self.0.dir.path()
    }

    /// The name errors use for it: the model name, or the file name if it has none.
    pub fn name(&self) -> &str {
        self.0.name()
    }
}

impl Loaded {
    pub(crate) fn name(&self) -> &str {
        if self.description.model_name.is_empty() {
            self.path.file_name().and_then(|n| n.to_str()).unwrap_or("?")
        } else {
            &self.description.model_name
        }
    }

    /// `resources/` as FMI 2 wants it: a `file://` URI.
    pub(crate) fn resource_uri(&self) -> String {
        file_uri(&self.dir.path().join("resources"))
    }

    /// `resources/` as FMI 3 wants it: an absolute path ending in the separator.
    pub(crate) fn resource_path(&self) -> String {
        let mut p = self.dir.path().join("resources").to_string_lossy().into_owned();
        p.push('/');
        p
    }
}

/// A directory as a `file://` URI with a trailing slash, bytes outside the unreserved set
/// percent-encoded (RFC 3986).
fn file_uri(dir: &Path) -> String {
    let mut uri = String::from("file://");
    for b in dir.as_os_str().as_encoded_bytes() {
        if b.is_ascii_alphanumeric() || b"/-._~".contains(b) {
            uri.push(*b as char);
        } else {
            uri.push_str(&format!("%{b:02X}"));
        }
    }
    uri.push('/');
    uri
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resource_uri_is_percent_encoded() {
        assert_eq!(file_uri(Path::new("/tmp/a b/ü/resources")), "file:///tmp/a%20b/%C3%BC/resources/");
    }
}
