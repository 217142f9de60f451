//! Loading an FMU's shared library. A library built by pythonfmu leaves the Python C API
//! unresolved, for a host that is Python itself; for it emsus loads libpython first.

use std::path::Path;

use libloading::os::unix::{Library, RTLD_GLOBAL, RTLD_LOCAL, RTLD_NOW};

use crate::Error;

/// The variable naming a libpython to load for FMUs that need one.
pub const LIBPYTHON_VAR: &str = "EMSUS_FMU_LIBPYTHON";

pub(crate) fn load(path: &Path) -> Result<Library, Error> {
    let err = |what: String| Error::Library {
        file: path.display().to_string(),
        what,
    };
    // SAFETY: loading runs the library's initialisers; an FMU's binary is code the user runs.
    match unsafe { Library::open(Some(path), RTLD_NOW | RTLD_LOCAL) } {
        Ok(lib) => Ok(lib),
        Err(e) if needs_python(&e.to_string()) => {
            let python = libpython().map_err(|tried| {
                err(format!(
                    "it needs the Python C API ({e}), and no libpython could be loaded (tried \
                     {tried}); set {LIBPYTHON_VAR} to one"
                ))
            })?;
            tracing::info!(libpython = %python, "loaded for a Python FMU");
            // SAFETY: as above.
            unsafe { Library::open(Some(path), RTLD_NOW | RTLD_LOCAL) }
                .map_err(|e| err(format!("cannot be loaded: {e}")))
        }
        Err(e) => Err(err(format!("cannot be loaded as a shared library: {e}"))),
    }
}

/// Whether a loader error is a symbol of the Python C API left for the host (`Py...`, `_Py...`).
fn needs_python(error: &str) -> bool {
    error
        .split("undefined symbol: ")
        .nth(1)
        .is_some_and(|s| s.trim_start_matches('_').starts_with("Py"))
}

/// Loads a libpython into the process's global symbols (once), naming the one it loaded, or
/// what it tried.
fn libpython() -> Result<String, String> {
    static LOADED: std::sync::OnceLock<Result<String, String>> = std::sync::OnceLock::new();
    LOADED
        .get_or_init(|| {
            let mut names: Vec<String> = std::env::var(LIBPYTHON_VAR).into_iter().collect();
            names.extend((8..=14).rev().map(|m| format!("libpython3.{m}.so.1.0")));
            for name in &names {
                // SAFETY: as above; the handle is kept for the process's life.
                if let Ok(lib) = unsafe { Library::open(Some(name), RTLD_NOW | RTLD_GLOBAL) } {
                    std::mem::forget(lib);
                    return Ok(name.clone());
                }
            }
            Err(names.join(", "))
        })
        .clone()
}

/// The function `name` of `lib` (the library of FMU `file`), of type `T`; an error saying the
/// binary is not an FMI `version` co-simulation one when it has none.
///
/// SAFETY: `T` is the function's signature.
pub(crate) unsafe fn symbol<T: Copy>(
    lib: &Library,
    name: &str,
    file: &Path,
    version: &str,
) -> Result<T, Error> {
    // SAFETY: the caller's contract.
    unsafe { lib.get::<T>(name.as_bytes()) }
        .map(|s| *s)
        .map_err(|e| Error::Library {
            file: file.display().to_string(),
            what: format!(
                "it has no function {name} ({e}): not an FMI {version} co-simulation binary"
            ),
        })
}
