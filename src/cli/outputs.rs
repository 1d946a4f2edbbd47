//! Checks of a command's output paths before it does any work: the folder of every output file
//! must exist. Without this, `fuse` analyses a whole log and only then fails to write the map,
//! and `export` writes its first outputs before failing on a later one.

use std::path::Path;

use anyhow::bail;

/// Fail unless the folder of each output `(flag, path)` exists, naming the flag, the file and the
/// missing folder (a path without a folder is in the working directory, which exists).
pub fn check_folders(outputs: &[(&str, Option<&Path>)]) -> anyhow::Result<()> {
    for (flag, path) in outputs {
        let Some(path) = path else { continue };
        match path.parent() {
            Some(dir) if !dir.as_os_str().is_empty() && !dir.is_dir() => bail!(
                "{}: cannot write {flag}: the folder {} does not exist",
                path.display(),
                dir.display()
            ),
            _ => {}
        }
        if path.is_dir() {
            bail!("{}: cannot write {flag}: it is a folder", path.display());
        }
    }
    Ok(())
}
