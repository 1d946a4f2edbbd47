//! Whole-or-nothing file writes: data goes to a temporary file in the destination's folder, is
//! flushed, and is then renamed over the destination, so a reader never sees half a file and a
//! failed run leaves any previous file untouched (DESIGN.md, "Rules of the design"). Several
//! outputs of one run are staged ([`Staged`]) and renamed only when all are written.

use std::io::Write;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// A finished output not yet in place: a complete, synced temporary file beside its destination.
/// [`Staged::commit`] renames it onto the destination; dropped uncommitted, it is removed and the
/// destination is untouched. Outputs that belong together (a log and its truth sidecar) are all
/// staged first and committed last, so a failure while writing any of them loses no older file.
pub struct Staged {
    tmp: tempfile::NamedTempFile,
    dest: PathBuf,
}

impl Staged {
    /// A synced temporary file `tmp`, to be renamed onto `dest`.
    pub(crate) fn new(tmp: tempfile::NamedTempFile, dest: &Path) -> Self {
        Staged {
            tmp,
            dest: dest.to_path_buf(),
        }
    }

    /// The path this output will have once committed.
    pub fn destination(&self) -> &Path {
        &self.dest
    }

    /// Rename the staged file onto its destination.
    pub fn commit(self) -> Result<()> {
        let Staged { tmp, dest } = self;
        tmp.persist(&dest).map_err(|e| Error::io(&dest, e.error))?;
        Ok(())
    }
}

/// Stage `path` with whatever `fill` writes into the given writer (see [`Staged`]).
pub fn stage_with<F>(path: &Path, fill: F) -> Result<Staged>
where
    F: FnOnce(&mut dyn Write) -> std::io::Result<()>,
{
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let mut tmp = temp_builder(".tmp")
        .tempfile_in(dir)
        .map_err(|e| Error::io(path, e))?;
    // a file it replaces keeps its own permissions, as it would when overwritten in place
    if let Ok(existing) = std::fs::metadata(path) {
        tmp.as_file()
            .set_permissions(existing.permissions())
            .map_err(|e| Error::io(path, e))?;
    }
    {
        let mut w = std::io::BufWriter::new(tmp.as_file_mut());
        fill(&mut w).map_err(|e| Error::io(path, e))?;
        w.flush().map_err(|e| Error::io(path, e))?;
    }
    tmp.as_file().sync_all().map_err(|e| Error::io(path, e))?;
    Ok(Staged::new(tmp, path))
}

/// Write `path` atomically with whatever `fill` writes into the given writer.
pub fn write_with<F>(path: &Path, fill: F) -> Result<()>
where
    F: FnOnce(&mut dyn Write) -> std::io::Result<()>,
{
    stage_with(path, fill)?.commit()
}

/// A temporary-file builder for an output that will be renamed into place: named `.surfmap-*`
/// with `suffix`, and on Unix created with mode 0666 less the umask, as a plain `File::create`
/// would be (tempfile's own default, 0600, would leave every output readable by its owner only).
pub(crate) fn temp_builder(suffix: &str) -> tempfile::Builder<'static, '_> {
    let mut b = tempfile::Builder::new();
    b.prefix(".surfmap-").suffix(suffix);
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        b.permissions(std::fs::Permissions::from_mode(0o666));
    }
    b
}

/// Write `bytes` to `path` atomically.
pub fn write_bytes(path: &Path, bytes: &[u8]) -> Result<()> {
    write_with(path, |w| w.write_all(bytes))
}

/// Write `value` as pretty JSON to `path` atomically.
pub fn write_json<T: serde::Serialize>(path: &Path, value: &T) -> Result<()> {
    stage_json(path, value)?.commit()
}

/// Stage `value` as pretty JSON for `path` (see [`Staged`]).
pub fn stage_json<T: serde::Serialize>(path: &Path, value: &T) -> Result<Staged> {
    let text = serde_json::to_string_pretty(value)
        .map_err(|e| Error::InvalidInput(format!("cannot serialise {}: {e}", path.display())))?;
    stage_with(path, |w| w.write_all(format!("{text}\n").as_bytes()))
}

/// Read and parse a JSON file, naming the file in any error.
pub fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    serde_json::from_str(&text).map_err(|e| Error::invalid_file(path, format!("invalid JSON: {e}")))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn failed_write_keeps_previous_file() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.txt");
        write_bytes(&p, b"old").unwrap();
        let r = write_with(&p, |w| {
            w.write_all(b"half")?;
            Err(std::io::Error::other("boom"))
        });
        assert!(r.is_err());
        assert_eq!(std::fs::read(&p).unwrap(), b"old");
        // no temporary file is left behind
        let n = std::fs::read_dir(dir.path()).unwrap().count();
        assert_eq!(n, 1);
    }

    #[test]
    fn staged_outputs_change_nothing_until_committed() {
        let dir = tempfile::tempdir().unwrap();
        let log = dir.path().join("run.mcap");
        let truth = dir.path().join("run.truth.json");
        write_bytes(&log, b"old log").unwrap();
        write_bytes(&truth, b"old truth").unwrap();
        // the second of two outputs fails: the first, staged, is dropped, and both old files stay
        let staged_log = stage_with(&log, |w| w.write_all(b"new log")).unwrap();
        assert_eq!(staged_log.destination(), log.as_path());
        let failed = stage_with(&truth, |w| {
            w.write_all(b"new tr")?;
            Err(std::io::Error::other("disk full"))
        });
        assert!(failed.is_err());
        drop(staged_log);
        assert_eq!(std::fs::read(&log).unwrap(), b"old log");
        assert_eq!(std::fs::read(&truth).unwrap(), b"old truth");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 2);
        // both staged, then committed: both new
        let a = stage_with(&log, |w| w.write_all(b"new log")).unwrap();
        let b = stage_json(&truth, &[1, 2]).unwrap();
        assert_eq!(std::fs::read(&log).unwrap(), b"old log");
        a.commit().unwrap();
        b.commit().unwrap();
        assert_eq!(std::fs::read(&log).unwrap(), b"new log");
        assert_eq!(read_json::<Vec<i32>>(&truth).unwrap(), vec![1, 2]);
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 2);
    }

    #[cfg(unix)]
    #[test]
    fn outputs_get_the_mode_a_plain_create_gives() {
        use std::os::unix::fs::PermissionsExt;
        let dir = tempfile::tempdir().unwrap();
        let plain = dir.path().join("plain.txt");
        std::fs::write(&plain, b"x").unwrap();
        let ours = dir.path().join("ours.txt");
        write_bytes(&ours, b"x").unwrap();
        let mode = |p: &Path| std::fs::metadata(p).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode(&ours), mode(&plain));
        // a replaced file keeps its mode
        std::fs::set_permissions(&ours, std::fs::Permissions::from_mode(0o640)).unwrap();
        write_bytes(&ours, b"y").unwrap();
        assert_eq!(mode(&ours), 0o640);
        assert_eq!(std::fs::read(&ours).unwrap(), b"y");
    }
}
