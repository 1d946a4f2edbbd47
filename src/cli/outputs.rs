//! Checks of a command's output paths before it does any work, and output folders that vanish
//! again when the command fails. The folder of every output file must exist (without this,
//! `fuse` analyses a whole log and only then fails to write the map, and `export` writes its
//! first outputs before failing on a later one); no output may be one of the command's inputs
//! (`export --ply MAP` would replace the map by the PLY, `classify --out FRAME` the frame's
//! labels.png by the predicted labels), and no two outputs may be the same file (one would
//! silently replace the other). A folder a command creates for its outputs is removed again,
//! with whatever the failed run wrote into it, unless the command finishes.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context};

/// An output or input of a command: the flag that names it and the path (None: not given).
pub type Named<'a> = (&'a str, Option<&'a Path>);

/// Fail unless the folder of each output `(flag, path)` exists, naming the flag, the file and the
/// missing folder (a path without a folder is in the working directory, which exists).
pub fn check_folders(outputs: &[Named]) -> anyhow::Result<()> {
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

/// [`check_folders`], and fail if an output is the same file as an input or as another output.
/// Inputs that do not exist are skipped (reading them reports them).
pub fn check(outputs: &[Named], inputs: &[Named]) -> anyhow::Result<()> {
    check_folders(outputs)?;
    let given = |list: &[Named]| -> Vec<(String, PathBuf)> {
        list.iter()
            .filter_map(|(flag, p)| p.map(|p| (flag.to_string(), p.to_path_buf())))
            .collect()
    };
    let outputs = given(outputs);
    let inputs = given(inputs);
    for (i, (flag, out)) in outputs.iter().enumerate() {
        for (in_flag, input) in &inputs {
            if same_file(out, input) {
                bail!(
                    "{}: {flag} would overwrite the input {in_flag}; write the output to another file",
                    out.display()
                );
            }
        }
        for (other_flag, other) in &outputs[..i] {
            if same_file(out, other) {
                bail!(
                    "{}: {other_flag} and {flag} name the same file; give each output its own file",
                    out.display()
                );
            }
        }
    }
    Ok(())
}

/// Where `path` is: the canonical path of the file if it exists, else the canonical path of its
/// folder joined with its name (None if the folder does not exist either).
fn location(path: &Path) -> Option<PathBuf> {
    if let Ok(p) = path.canonicalize() {
        return Some(p);
    }
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    Some(dir.canonicalize().ok()?.join(path.file_name()?))
}

/// Whether two paths name the same file (through `..`, symbolic links and, on Unix, hard links).
pub fn same_file(a: &Path, b: &Path) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        if let (Ok(ma), Ok(mb)) = (a.metadata(), b.metadata()) {
            return ma.dev() == mb.dev() && ma.ino() == mb.ino();
        }
    }
    match (location(a), location(b)) {
        (Some(x), Some(y)) => x == y,
        _ => false,
    }
}

/// The frame folder files a command reads (`rgb.png`, `depth.png`, `camera.json`, `labels.png`),
/// as inputs for [`check`].
pub fn frame_files(frame: &Path) -> [PathBuf; 4] {
    ["rgb.png", "depth.png", "camera.json", "labels.png"].map(|f| frame.join(f))
}

/// An output folder created for a command's run: removed again, with everything in it, when the
/// value is dropped before [`OutputFolder::keep`] (the command failed). A folder that already
/// existed is left alone.
#[must_use = "the folder is removed when this is dropped without keep()"]
pub struct OutputFolder {
    /// The outermost folder this run created (None: the folder existed).
    created: Option<PathBuf>,
}

impl OutputFolder {
    /// Create `dir` and any missing parents; `flag` names it in the error.
    pub fn create(dir: &Path, flag: &str) -> anyhow::Result<Self> {
        if dir.exists() && !dir.is_dir() {
            bail!(
                "{}: cannot write {flag}: it is a file, not a folder",
                dir.display()
            );
        }
        let mut outermost = None;
        let mut p = Some(dir);
        while let Some(d) = p.filter(|d| !d.as_os_str().is_empty() && !d.exists()) {
            outermost = Some(d.to_path_buf());
            p = d.parent();
        }
        std::fs::create_dir_all(dir)
            .with_context(|| format!("{}: cannot create {flag}", dir.display()))?;
        Ok(OutputFolder { created: outermost })
    }

    /// The command finished: keep the folder.
    pub fn keep(mut self) {
        self.created = None;
    }
}

impl Drop for OutputFolder {
    fn drop(&mut self) {
        if let Some(d) = self.created.take() {
            let _ = std::fs::remove_dir_all(d);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_file_through_dots_links_and_missing_files() {
        let dir = tempfile::tempdir().unwrap();
        let a = dir.path().join("a.json");
        std::fs::write(&a, b"{}").unwrap();
        let sub = dir.path().join("sub");
        std::fs::create_dir(&sub).unwrap();
        assert!(same_file(&a, &sub.join("../a.json")));
        let hard = dir.path().join("hard.json");
        std::fs::hard_link(&a, &hard).unwrap();
        assert!(same_file(&a, &hard));
        let new = dir.path().join("new.ply");
        assert!(same_file(&new, &sub.join("../new.ply")));
        assert!(!same_file(&a, &new));
        assert!(!same_file(&new, &dir.path().join("missing/new.ply")));
    }

    #[test]
    fn check_refuses_an_input_as_output_and_two_equal_outputs() {
        let dir = tempfile::tempdir().unwrap();
        let map = dir.path().join("m.surfmap");
        std::fs::write(&map, b"x").unwrap();
        let e = check(&[("--ply", Some(&map))], &[("--map", Some(&map))]).unwrap_err();
        assert!(
            e.to_string()
                .contains("--ply would overwrite the input --map"),
            "{e}"
        );
        let ply = dir.path().join("a.ply");
        let e = check(&[("--ply", Some(&ply)), ("--report", Some(&ply))], &[]).unwrap_err();
        assert!(
            e.to_string()
                .contains("--ply and --report name the same file"),
            "{e}"
        );
        let report = dir.path().join("a.json");
        check(
            &[
                ("--ply", Some(&ply)),
                ("--report", Some(&report)),
                ("--csv", None),
            ],
            &[("--map", Some(&map)), ("--light", None)],
        )
        .unwrap();
    }

    #[test]
    fn output_folder_is_removed_unless_kept() {
        let dir = tempfile::tempdir().unwrap();
        let deep = dir.path().join("a/b/c");
        {
            let f = OutputFolder::create(&deep, "--out").unwrap();
            std::fs::write(deep.join("half.png"), b"x").unwrap();
            drop(f);
        }
        assert!(!dir.path().join("a").exists());
        let f = OutputFolder::create(&deep, "--out").unwrap();
        f.keep();
        assert!(deep.is_dir());
        // an existing folder is never removed
        drop(OutputFolder::create(&deep, "--out").unwrap());
        assert!(deep.is_dir());
    }
}
