//! Output files that are whole or do not look it. Each is written under `NAME.partial` and renamed
//! to `NAME` once complete, so a file that could not be finished (a full disk, a killed run) never
//! passes for a whole one; a streamed file that fails is cut back to its last whole record.

use std::fs::File;
use std::io::{BufWriter, Read as _, Seek as _, SeekFrom, Write};
use std::path::{Path, PathBuf};

use anyhow::Context as _;

/// Where `path` is written until it is whole.
pub fn partial(path: &Path) -> PathBuf {
    let mut name = path.as_os_str().to_owned();
    name.push(".partial");
    PathBuf::from(name)
}

/// Writes `bytes` to `path` whole, or leaves `path` untouched and a `.partial` beside it.
pub fn write(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    let tmp = partial(path);
    std::fs::write(&tmp, bytes)
        .and_then(|()| std::fs::rename(&tmp, path))
        .with_context(|| format!("cannot write {}", path.display()))
}

/// Where a streamed file's records end, to cut a file that failed back to a whole record.
#[derive(Debug, Clone, Copy)]
pub enum Records {
    /// Lines: a record ends with a newline.
    Lines,
    /// `size` bytes each after a header of `header` bytes.
    Fixed {
        /// The header's bytes.
        header: u64,
        /// Each record's bytes.
        size: u64,
    },
}

/// A file written as a stream of records: `NAME.partial` until [`Stream::finish`] renames it.
pub struct Stream {
    /// `None` once a write failed (its buffer is dropped unwritten: the file stays cut).
    out: Option<BufWriter<File>>,
    path: PathBuf,
    records: Records,
}

impl Stream {
    /// Creates the stream of `path`, buffered by `capacity` bytes.
    pub fn create(path: &Path, records: Records, capacity: usize) -> anyhow::Result<Self> {
        let tmp = partial(path);
        // Readable too: a stream that fails is read back to find its last whole record.
        let file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(true)
            .open(&tmp)
            .with_context(|| format!("cannot create {}", tmp.display()))?;
        Ok(Self {
            out: Some(BufWriter::with_capacity(capacity, file)),
            path: path.to_path_buf(),
            records,
        })
    }

    /// Appends `bytes`; on failure the `.partial` file is cut back to its last whole record.
    pub fn write(&mut self, bytes: &[u8]) -> anyhow::Result<()> {
        let result = match self.out.as_mut() {
            Some(out) => out.write_all(bytes),
            None => Err(std::io::Error::other("an earlier write failed")),
        };
        result.map_err(|e| self.failed(e))
    }

    /// Flushes the file and gives it its name.
    pub fn finish(mut self) -> anyhow::Result<()> {
        let result = match self.out.as_mut() {
            Some(out) => out.flush(),
            None => Err(std::io::Error::other("an earlier write failed")),
        };
        result.map_err(|e| self.failed(e))?;
        std::fs::rename(partial(&self.path), &self.path)
            .with_context(|| format!("cannot write {}", self.path.display()))
    }

    /// As [`Stream::finish`], with `bytes` written at `at` first (a header's counts, known only
    /// at the end).
    pub fn finish_with(mut self, at: u64, bytes: &[u8]) -> anyhow::Result<()> {
        use std::os::unix::fs::FileExt as _;
        let result = match self.out.as_mut() {
            Some(out) => out
                .flush()
                .and_then(|()| out.get_ref().write_all_at(bytes, at)),
            None => Err(std::io::Error::other("an earlier write failed")),
        };
        result.map_err(|e| self.failed(e))?;
        self.finish()
    }

    /// Leaves the file under its `.partial` name, cut back to its last whole record (another
    /// output of the run failed).
    pub fn abandon(mut self) {
        if let Some(out) = self.out.as_mut() {
            let _ = out.flush();
        }
        self.cut();
    }

    /// Drops what is still buffered, unwritten, and cuts the file back to a whole record.
    fn cut(&mut self) {
        let Some(out) = self.out.take() else {
            return;
        };
        let (mut file, _) = out.into_parts();
        if let Err(e) = cut_to_whole(&mut file, self.records) {
            tracing::warn!(
                "cannot cut {} back to a whole record: {e}",
                self.path.display()
            );
        }
    }

    fn failed(&mut self, e: std::io::Error) -> anyhow::Error {
        self.cut();
        anyhow::Error::new(e).context(format!(
            "cannot write {} (what was written is in {}, up to its last whole record)",
            self.path.display(),
            partial(&self.path).display()
        ))
    }
}

/// Cuts `file` back to the end of its last whole record.
fn cut_to_whole(file: &mut File, records: Records) -> std::io::Result<()> {
    let len = file.metadata()?.len();
    let keep = match records {
        Records::Fixed { header, size } if len >= header => header + (len - header) / size * size,
        Records::Fixed { .. } => 0,
        Records::Lines => {
            // The last newline, read back from the end a block at a time.
            let mut end = len;
            let mut keep = 0;
            let mut block = vec![0u8; 1 << 16];
            while end > 0 {
                let start = end.saturating_sub(block.len() as u64);
                let n = (end - start) as usize;
                file.seek(SeekFrom::Start(start))?;
                file.read_exact(&mut block[..n])?;
                if let Some(i) = block[..n].iter().rposition(|b| *b == b'\n') {
                    keep = start + i as u64 + 1;
                    break;
                }
                end = start;
            }
            keep
        }
    };
    file.set_len(keep)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_file_is_cut_back_to_its_last_whole_record() {
        let dir = tempfile::tempdir().expect("temp dir");
        let p = dir.path().join("f");
        for (text, records, kept) in [
            ("a,b\n1,2\n3,", Records::Lines, "a,b\n1,2\n"),
            ("no newline", Records::Lines, ""),
            (
                "HHrrrrrrr",
                Records::Fixed { header: 2, size: 3 },
                "HHrrrrrr",
            ),
            ("H", Records::Fixed { header: 2, size: 3 }, ""),
        ] {
            std::fs::write(&p, text).expect("write");
            let mut f = std::fs::OpenOptions::new()
                .read(true)
                .write(true)
                .open(&p)
                .expect("open");
            cut_to_whole(&mut f, records).expect("cut");
            assert_eq!(std::fs::read_to_string(&p).expect("read"), kept, "{text}");
        }
    }

    #[test]
    fn a_stream_has_its_name_only_once_finished() {
        let dir = tempfile::tempdir().expect("temp dir");
        let p = dir.path().join("t.csv");
        let mut s = Stream::create(&p, Records::Lines, 16).expect("create");
        s.write(b"x\n").expect("write");
        assert!(!p.exists() && partial(&p).exists());
        s.finish().expect("finish");
        assert_eq!(std::fs::read_to_string(&p).expect("read"), "x\n");
        assert!(!partial(&p).exists());
    }
}
