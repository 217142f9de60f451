//! The FMU file: a zip holding `modelDescription.xml`, `binaries/<platform>/` and `resources/`.
//! Read with limits, unpacked only below the folder it is given.

use std::io::Read;
use std::path::{Component, Path, PathBuf};

use crate::Error;
use crate::description::Description;

/// The most an FMU may unpack to (bytes), all entries together.
pub const MAX_UNPACKED_BYTES: u64 = 512 << 20;
/// The most `modelDescription.xml` may hold (bytes).
pub const MAX_DESCRIPTION_BYTES: u64 = 16 << 20;
/// The most entries an FMU may have.
pub const MAX_ENTRIES: usize = 10_000;

/// An FMU file, opened and its model description read (nothing unpacked yet).
#[derive(Debug, Clone)]
pub struct Fmu {
    /// The file.
    pub path: PathBuf,
    /// Its model description.
    pub description: Description,
    /// The platform folders under `binaries/` (`linux64`, `win64`, `x86_64-linux`, ...).
    pub platforms: Vec<String>,
    /// Its entries' names.
    entries: Vec<String>,
}

fn open_zip(path: &Path) -> Result<zip::ZipArchive<std::fs::File>, Error> {
    let shown = path.display().to_string();
    let file = std::fs::File::open(path).map_err(|e| Error::Io {
        file: shown.clone(),
        what: format!("cannot open it: {e}"),
    })?;
    zip::ZipArchive::new(file).map_err(|e| Error::Archive {
        file: shown,
        what: format!("not a zip file ({e}); an FMU is a zip archive"),
    })
}

impl Fmu {
    /// Opens the FMU at `path`: checks every entry's name and size, reads its model description.
    pub fn open(path: &Path) -> Result<Self, Error> {
        let shown = path.display().to_string();
        let bad = |what: String| Error::Archive {
            file: shown.clone(),
            what,
        };
        let mut zip = open_zip(path)?;
        if zip.len() > MAX_ENTRIES {
            return Err(bad(format!(
                "it has {} entries, more than the {MAX_ENTRIES} emsus unpacks",
                zip.len()
            )));
        }
        let mut entries = Vec::with_capacity(zip.len());
        let mut total = 0u64;
        for i in 0..zip.len() {
            let e = zip
                .by_index_raw(i)
                .map_err(|e| bad(format!("entry {i} cannot be read: {e}")))?;
            let name = e.name().to_string();
            safe_relative(&name).ok_or_else(|| {
                bad(format!(
                    "its entry `{name}` points outside the FMU's folder; refused"
                ))
            })?;
            total = total.saturating_add(e.size());
            if total > MAX_UNPACKED_BYTES {
                return Err(bad(format!(
                    "it unpacks to more than {} MiB (at `{name}`); refused",
                    MAX_UNPACKED_BYTES >> 20
                )));
            }
            entries.push(name);
        }
        let text = {
            let e = zip.by_name("modelDescription.xml").map_err(|_| {
                bad("it has no modelDescription.xml at its top level: not an FMU".into())
            })?;
            if e.size() > MAX_DESCRIPTION_BYTES {
                return Err(bad(format!(
                    "its modelDescription.xml is {} bytes, more than {} MiB",
                    e.size(),
                    MAX_DESCRIPTION_BYTES >> 20
                )));
            }
            let mut text = String::new();
            e.take(MAX_DESCRIPTION_BYTES)
                .read_to_string(&mut text)
                .map_err(|e| bad(format!("its modelDescription.xml cannot be read: {e}")))?;
            text
        };
        let description = Description::parse(&text, &format!("{shown}: modelDescription.xml"))?;
        let mut platforms: Vec<String> = entries
            .iter()
            .filter_map(|n| n.strip_prefix("binaries/"))
            .filter_map(|rest| rest.split_once('/'))
            .filter(|(_, file)| !file.is_empty())
            .map(|(p, _)| p.to_string())
            .collect();
        platforms.sort();
        platforms.dedup();
        Ok(Self {
            path: path.to_path_buf(),
            description,
            platforms,
            entries,
        })
    }

    /// The co-simulation binary for this machine inside the zip
    /// (`binaries/linux64/ID.so`, `binaries/x86_64-linux/ID.so`), or why there is none.
    pub fn binary_entry(&self) -> Result<String, Error> {
        let shown = self.path.display().to_string();
        let d = &self.description;
        let cs = d.co_simulation.as_ref().ok_or_else(|| Error::Unsupported {
            file: shown.clone(),
            what: if d.model_exchange {
                "it is a model-exchange FMU only; emsus runs co-simulation FMUs (export it for \
                 co-simulation, with the tool's own solver)"
                    .into()
            } else {
                "it has no <CoSimulation> interface".into()
            },
        })?;
        let entry = format!(
            "binaries/{}/{}.so",
            d.platform_folder(),
            cs.model_identifier
        );
        if self.entries.contains(&entry) {
            return Ok(entry);
        }
        let has = match self.platforms.as_slice() {
            [] => "no binaries at all (a source-only FMU)".to_string(),
            p => format!("binaries for {} only", p.join(", ")),
        };
        Err(Error::Unsupported {
            file: shown,
            what: format!(
                "it has no binary for this machine (`{entry}`): it has {has}; export it for \
                 Linux x86_64"
            ),
        })
    }

    /// Unpacks it into `dir` (made if needed; every entry lands below it).
    pub fn unpack(&self, dir: &Path) -> Result<(), Error> {
        let shown = self.path.display().to_string();
        let io = |what: String| Error::Io {
            file: shown.clone(),
            what,
        };
        let mut zip = open_zip(&self.path)?;
        std::fs::create_dir_all(dir)
            .map_err(|e| io(format!("cannot make {}: {e}", dir.display())))?;
        let mut left = MAX_UNPACKED_BYTES;
        for i in 0..zip.len() {
            let mut e = zip
                .by_index(i)
                .map_err(|e| io(format!("entry {i} cannot be read: {e}")))?;
            let name = e.name().to_string();
            let rel = safe_relative(&name).ok_or_else(|| {
                io(format!(
                    "its entry `{name}` points outside the FMU's folder"
                ))
            })?;
            let to = dir.join(rel);
            if e.is_dir() {
                std::fs::create_dir_all(&to)
                    .map_err(|err| io(format!("cannot make {}: {err}", to.display())))?;
                continue;
            }
            if let Some(parent) = to.parent() {
                std::fs::create_dir_all(parent)
                    .map_err(|err| io(format!("cannot make {}: {err}", parent.display())))?;
            }
            let mut out = std::fs::File::create(&to)
                .map_err(|err| io(format!("cannot write {}: {err}", to.display())))?;
            // The sizes in the zip's directory are not trusted: at most what is left is copied.
            let copied = std::io::copy(&mut (&mut e).take(left + 1), &mut out)
                .map_err(|err| io(format!("cannot unpack `{name}`: {err}")))?;
            if copied > left {
                return Err(io(format!(
                    "it unpacks to more than {} MiB (at `{name}`); refused",
                    MAX_UNPACKED_BYTES >> 20
                )));
            }
            left -= copied;
        }
        Ok(())
    }
}

/// `name` as a relative path with no `..`, root or prefix, or `None`.
fn safe_relative(name: &str) -> Option<PathBuf> {
    let p = Path::new(name);
    if name.contains('\\') || name.is_empty() {
        return None;
    }
    let mut out = PathBuf::new();
    for c in p.components() {
        match c {
            Component::Normal(n) => out.push(n),
            Component::CurDir => {}
            Component::ParentDir | Component::RootDir | Component::Prefix(_) => return None,
        }
    }
    (!out.as_os_str().is_empty()).then_some(out)
}

#[cfg(test)]
mod tests {
    use super::safe_relative;

    #[test]
    fn only_names_below_the_folder_are_taken() {
        assert!(safe_relative("binaries/linux64/m.so").is_some());
        assert!(safe_relative("./resources/x").is_some());
        for bad in ["../x", "a/../../x", "/etc/passwd", "a\\..\\x", ""] {
            assert!(safe_relative(bad).is_none(), "{bad}");
        }
    }
}
