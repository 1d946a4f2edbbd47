//! Where a log's messages are on disk: one MCAP file, or a rosbag2 bag folder as `ros2 bag
//! record` leaves it (`metadata.yaml` and the MCAP files it lists in `relative_file_paths`,
//! several when the recording was split with `--max-bag-size` or `--max-bag-duration`). The
//! files of a folder are streamed one after the other as one log, in the order the metadata
//! lists them; without `metadata.yaml` (a recording that was killed before it wrote it) the
//! folder's `.mcap` files are taken in the order of their split index, the number after the last
//! `_` of the name (`run_0.mcap`, `run_1.mcap`, …, `run_10.mcap`), or the number before the first
//! `_` of a name ending in the time the file was opened (`0_run_2026_01_01-11_59_58.mcap`, as
//! rosbag2 names files since ros2/rosbag2 PR #2265). Errors of the MCAP stream name the file
//! inside the folder and count the messages read from that file. A bag compressed file by file
//! (`--compression-mode file`: `X.mcap.zstd` splits) is refused with what to do, by its
//! metadata or, without it, by its first compressed split.

use std::fs::File;
use std::io::BufReader;
use std::path::{Path, PathBuf};

use mcap::sans_io::LinearReaderOptions;

use super::reader::MAX_RECORD_BYTES;
use super::truncation::{TruncatedLog, Truncation};
use crate::error::{Error, Result};

/// The MCAP files of the log at `path`, in reading order: `path` itself when it is a file, the
/// bag's files when it is a rosbag2 folder.
pub fn log_files(path: &Path) -> Result<Vec<PathBuf>> {
    if !path.is_dir() {
        return Ok(vec![path.to_path_buf()]);
    }
    let metadata = path.join("metadata.yaml");
    let names = if metadata.is_file() {
        let text = std::fs::read_to_string(&metadata).map_err(|e| Error::io(&metadata, e))?;
        metadata_files(&text).map_err(|m| Error::invalid_file(&metadata, m))?
    } else {
        folder_mcap_files(path)?
    };
    let files: Vec<PathBuf> = names.iter().map(|n| path.join(n)).collect();
    for (name, file) in names.iter().zip(&files) {
        if !file.is_file() {
            let said = if metadata.is_file() {
                "metadata.yaml lists it but"
            } else {
                "listed but"
            };
            return Err(Error::invalid_file(
                path,
                format!("rosbag2 folder: {said} '{name}' is not a file in it"),
            ));
        }
    }
    Ok(files)
}

/// The file names of a rosbag2 `metadata.yaml`'s `relative_file_paths` (block list, as
/// rosbag2 writes it, or a flow list `[a, b]`). MCAP storage only: a sqlite3 bag or a bag
/// compressed file by file is refused with what to do.
pub fn metadata_files(text: &str) -> std::result::Result<Vec<String>, String> {
    let value = |key: &str| {
        text.lines().find_map(|l| {
            let t = l.trim_start();
            t.strip_prefix(key)
                .and_then(|r| r.strip_prefix(':'))
                .map(|r| unquote(r.trim()).to_string())
        })
    };
    if let Some(storage) = value("storage_identifier") {
        if storage != "mcap" {
            return Err(format!(
                "the bag's storage is '{storage}', surfmap reads MCAP bags (convert it with \
                 `ros2 bag convert`, output storage_id mcap)"
            ));
        }
    }
    if let Some(mode) = value("compression_mode") {
        if mode.eq_ignore_ascii_case("file") {
            return Err(format!(
                "the bag is compressed file by file (compression_mode FILE), which surfmap does \
                 not read: {FILE_COMPRESSION_FIX}"
            ));
        }
    }
    let mut lines = text.lines();
    let (indent, rest) = loop {
        let Some(l) = lines.next() else {
            return Err("no relative_file_paths (is this a rosbag2 metadata.yaml?)".into());
        };
        let t = l.trim_start();
        if let Some(rest) = t.strip_prefix("relative_file_paths:") {
            break (l.len() - t.len(), rest.trim());
        }
    };
    let names: Vec<String> = if let Some(flow) = rest.strip_prefix('[') {
        let inner = flow
            .strip_suffix(']')
            .ok_or("relative_file_paths: the list '[' is not closed on its line")?;
        inner
            .split(',')
            .map(|s| unquote(s.trim()).to_string())
            .filter(|s| !s.is_empty())
            .collect()
    } else if rest.is_empty() {
        lines
            .map(|l| (l.len() - l.trim_start().len(), l.trim()))
            .filter(|(_, t)| !t.is_empty() && !t.starts_with('#'))
            .take_while(|(i, t)| *i > indent || (*i == indent && t.starts_with("- ")))
            .map_while(|(_, t)| t.strip_prefix("- ").map(|n| unquote(n.trim()).to_string()))
            .collect()
    } else {
        return Err(format!("relative_file_paths: '{rest}' is not a list"));
    };
    if names.is_empty() {
        return Err("relative_file_paths lists no file".into());
    }
    for n in &names {
        if n.contains("..") || Path::new(n).is_absolute() {
            return Err(format!(
                "relative_file_paths: '{n}' is not a file name inside the bag folder"
            ));
        }
        if !n.ends_with(".mcap") {
            return Err(format!(
                "relative_file_paths: '{n}' is not an MCAP file (surfmap reads MCAP bags; \
                 a '.zstd' file is compressed file by file: {FILE_COMPRESSION_FIX})"
            ));
        }
    }
    Ok(names)
}

/// What to do with a bag compressed file by file (ros2/rosbag2 issues #1626, #1533).
const FILE_COMPRESSION_FIX: &str = "convert the closed bag to an uncompressed one (`ros2 bag \
     convert -i BAG -o out.yaml`, out.yaml's `output_bags` without compression), or record with \
     MCAP chunk compression (`ros2 bag record -s mcap --storage-config-file` with `compression: \
     Zstd`)";

/// The error of a bag folder `dir` holding a split compressed file by file, when `names` (of
/// its files) has one: `X.mcap.zstd`, by which `ros2 bag record --compression-mode file`
/// replaces each split `X.mcap` once it is closed (ros2/rosbag2
/// `rosbag2_compression/src/rosbag2_compression/sequential_compression_writer.cpp`,
/// `compress_file`, read at 028f859). Such splits are not read; the error names the first in
/// split order.
pub(crate) fn file_compressed_split(dir: &Path, names: &[String]) -> Option<Error> {
    let first = names
        .iter()
        .filter_map(|n| n.strip_suffix(".zstd").filter(|m| m.ends_with(".mcap")))
        .min_by_key(|m| (split_index(m), m.to_string()))?;
    Some(Error::invalid_file(
        dir.join(format!("{first}.zstd")),
        format!(
            "a split compressed file by file (`ros2 bag record --compression-mode file` replaces \
             each closed X.mcap by X.mcap.zstd): file-compressed splits are not read; \
             {FILE_COMPRESSION_FIX}"
        ),
    ))
}

/// `"x"` or `'x'` without its quotes.
fn unquote(s: &str) -> &str {
    for q in ['"', '\''] {
        if let Some(inner) = s.strip_prefix(q).and_then(|r| r.strip_suffix(q)) {
            return inner;
        }
    }
    s
}

/// The `.mcap` files of a folder without metadata, by split index then name; an error when it
/// holds a split compressed file by file ([`file_compressed_split`]).
fn folder_mcap_files(dir: &Path) -> Result<Vec<String>> {
    let (mut names, mut others) = (Vec::new(), Vec::new());
    for entry in std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))? {
        let entry = entry.map_err(|e| Error::io(dir, e))?;
        let name = entry.file_name().to_string_lossy().to_string();
        if name.ends_with(".mcap") && entry.path().is_file() {
            names.push(name);
        } else {
            others.push(name);
        }
    }
    if let Some(e) = file_compressed_split(dir, &others) {
        return Err(e);
    }
    if names.is_empty() {
        let mut db3: Vec<&String> = others.iter().filter(|n| n.ends_with(".db3")).collect();
        db3.sort();
        if let Some(first) = db3.first() {
            return Err(Error::invalid_file(
                dir,
                format!(
                    "is a folder with no metadata.yaml and no .mcap file but rosbag2 sqlite3 \
                     files ({first}{}): surfmap reads MCAP bags (`ros2 bag reindex` writes the \
                     bag's metadata.yaml, then convert it with `ros2 bag convert`, output \
                     storage_id mcap)",
                    if db3.len() > 1 { ", ..." } else { "" }
                ),
            ));
        }
        return Err(Error::invalid_file(
            dir,
            "is a folder with no metadata.yaml and no .mcap file (not a rosbag2 MCAP bag)",
        ));
    }
    names.sort_by_key(|n| (split_index(n), n.clone()));
    Ok(names)
}

/// A bag file's split index: the number before the first `_` of a name
/// `{index}_{prefix}_{YYYY_MM_DD-HH_MM_SS}.mcap` (rosbag2's names since ros2/rosbag2 PR #2265,
/// `SequentialWriter::format_storage_uri` in Rolling), else the number after the last `_`
/// (`{prefix}_{index}.mcap`, the names before it: `run_12.mcap` → 12); None sorts first.
fn split_index(name: &str) -> Option<u64> {
    let stem = name.strip_suffix(".mcap")?;
    if let Some((index, rest)) = stem.split_once('_') {
        if rest.len() > 20 && is_file_timestamp(&rest[rest.len() - 19..]) {
            if let Some(prefix) = rest[..rest.len() - 19].strip_suffix('_') {
                if !prefix.is_empty() && !index.is_empty() {
                    if let Ok(i) = index.parse() {
                        return Some(i);
                    }
                }
            }
        }
    }
    stem.rsplit_once('_')?.1.parse().ok()
}

/// True for `YYYY_MM_DD-HH_MM_SS`, the time stamp rosbag2 puts at the end of a file's name.
fn is_file_timestamp(s: &str) -> bool {
    s.len() == 19
        && s.bytes().enumerate().all(|(i, b)| match i {
            4 | 7 | 13 | 16 => b == b'_',
            10 => b == b'-',
            _ => b.is_ascii_digit(),
        })
}

/// The MCAP reader's options: chunk CRCs checked, records bounded by [`MAX_RECORD_BYTES`].
pub(crate) fn reader_options() -> LinearReaderOptions {
    LinearReaderOptions::default()
        .with_validate_chunk_crcs(true)
        .with_record_length_limit(MAX_RECORD_BYTES)
}

/// A file's message stream.
type FileMessages = mcap::io::MessageReader<BufReader<File>>;

/// Every message of a log (a file or a bag folder), file after file, as [`open_messages`]
/// streams it; a cut last file ends the stream when [`TruncatedLog::UseCompleteMessages`] says
/// so, and [`LogMessages::truncation`] then says where it was cut.
pub(crate) struct LogMessages {
    /// The files not started yet, in reading order.
    files: std::vec::IntoIter<(PathBuf, FileMessages)>,
    /// The file being read and the messages read from it.
    current: Option<(PathBuf, FileMessages, u64)>,
    policy: TruncatedLog,
    /// Messages read from every file so far.
    total: u64,
    truncation: Option<Truncation>,
    done: bool,
}

/// Stream every message of the log at `path` (a file or a bag folder), in file order; the
/// errors are the crate's, naming the file that failed. A file that ends before it was closed
/// is an error unless it is the log's last file and `policy` uses its complete messages.
pub(crate) fn open_messages(path: &Path, policy: TruncatedLog) -> Result<LogMessages> {
    let files = log_files(path)?;
    // open every file now: a missing or unreadable one fails before anything is read
    let mut readers = Vec::with_capacity(files.len());
    for f in files {
        let file = File::open(&f).map_err(|e| Error::io(&f, e))?;
        let reader = mcap::io::MessageReader::new_with_options(
            BufReader::with_capacity(1 << 20, file),
            reader_options(),
        );
        readers.push((f, reader));
    }
    Ok(LogMessages {
        files: readers.into_iter(),
        current: None,
        policy,
        total: 0,
        truncation: None,
        done: false,
    })
}

impl LogMessages {
    /// Where the log's last file was cut, once the stream has ended at that cut (None for a
    /// log whose files are whole).
    pub(crate) fn truncation(&self) -> Option<&Truncation> {
        self.truncation.as_ref()
    }

    /// The end of a file's stream at `UnexpectedEof` after `n` of its messages: the stream's
    /// end (salvage of the last file) or the error.
    fn cut(&mut self, file: &Path, n: u64) -> Result<()> {
        let at = super::truncation::cut_point(file)?;
        let next = self.files.as_slice().first().map(|(f, _)| f.as_path());
        self.truncation = judge_cut(file, n, at, next, self.policy, self.total)?;
        Ok(())
    }
}

/// What a file's stream ending at `UnexpectedEof` after `n` of its messages means, the file
/// ending at `at`: the salvage of the log's last file under
/// [`TruncatedLog::UseCompleteMessages`] (where it was cut), or the error — a file shorter than
/// the magic, a cut file that is not the last (`next` follows it), or a cut log refused
/// (`total`: the messages of the log read).
pub(crate) fn judge_cut(
    file: &Path,
    n: u64,
    at: super::truncation::CutPoint,
    next: Option<&Path>,
    policy: TruncatedLog,
    total: u64,
) -> Result<Option<Truncation>> {
    let log_error = |message: String| Error::Log {
        path: file.to_path_buf(),
        message,
    };
    if at.bytes_total < 8 {
        return Err(log_error(format!(
            "not an MCAP file ({} bytes, fewer than the 8 of the MCAP magic: empty, or cut \
             inside its magic)",
            at.bytes_total
        )));
    }
    let lost = if at.data_complete {
        format!("in its summary, after all its {n} messages")
    } else {
        format!("inside a record after {n} messages")
    };
    if let Some(next) = next {
        let next = next.file_name().unwrap_or_default().to_string_lossy();
        return Err(log_error(format!(
            "truncated MCAP: the file ends {lost}, but it is not the last file of the bag \
             ('{next}' follows): a recording stopped before it was closed is cut in its last \
             file only (was the folder copied incompletely?); --allow-truncated uses a cut \
             last file only"
        )));
    }
    match policy {
        TruncatedLog::UseCompleteMessages => Ok(Some(Truncation::new(file, n, at))),
        TruncatedLog::Refuse => Err(log_error(format!(
            "truncated MCAP: the file ends {lost} (was the recording stopped before the bag \
             was closed?); pass --allow-truncated to use the {total} complete messages"
        ))),
    }
}

impl Iterator for LogMessages {
    type Item = Result<mcap::Message<'static>>;

    fn next(&mut self) -> Option<Self::Item> {
        while !self.done {
            let Some((file, reader, n)) = &mut self.current else {
                match self.files.next() {
                    Some((f, r)) => self.current = Some((f, r, 0)),
                    None => self.done = true,
                }
                continue;
            };
            match reader.next() {
                Some(Ok(m)) => {
                    *n += 1;
                    self.total += 1;
                    return Some(Ok(m));
                }
                None => self.current = None,
                Some(Err(mcap::McapError::UnexpectedEof)) => {
                    let (file, n) = (file.clone(), *n);
                    self.current = None;
                    if let Err(e) = self.cut(&file, n) {
                        self.done = true;
                        return Some(Err(e));
                    }
                    // the salvaged last file ends the log
                    self.done = true;
                }
                Some(Err(e)) => {
                    self.done = true;
                    return Some(Err(mcap_error(file, *n, e)));
                }
            }
        }
        None
    }
}

/// Whether the file at `path` starts with SQLite's header string (rosbag2's sqlite3 storage).
fn is_sqlite(path: &Path) -> bool {
    use std::io::Read;
    let mut head = [0u8; 16];
    std::fs::File::open(path)
        .and_then(|mut f| f.read_exact(&mut head))
        .is_ok()
        && &head == b"SQLite format 3\0"
}

/// The error for a failure of the MCAP stream of `path` after `n` of its messages (other than
/// its end inside a record, [`LogMessages`]).
pub(crate) fn mcap_error(path: &Path, n: u64, e: mcap::McapError) -> Error {
    let what = match &e {
        mcap::McapError::BadMagic if n == 0 && is_sqlite(path) => {
            "an SQLite database, not an MCAP file (a rosbag2 sqlite3 bag file? surfmap reads MCAP \
             bags: convert the bag with `ros2 bag convert`, output storage_id mcap)"
                .to_string()
        }
        mcap::McapError::BadMagic if n == 0 => "not an MCAP file (bad magic)".to_string(),
        mcap::McapError::UnexpectedEoc => {
            format!("corrupt MCAP after {n} messages: a chunk ends inside one of its records")
        }
        other => format!("corrupt MCAP after {n} messages: {other}"),
    };
    Error::Log {
        path: path.to_path_buf(),
        message: what.replace('\n', " "),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const ROSBAG2: &str = "rosbag2_bagfile_information:
  version: 8
  storage_identifier: mcap
  duration:
    nanoseconds: 3000000000
  relative_file_paths:
    - run_0.mcap
    - run_1.mcap
  starting_time:
    nanoseconds_since_epoch: 1700000000000000000
  message_count: 200
  topics_with_message_count:
    - topic_metadata:
        name: /joint_states
  compression_format: \"\"
  compression_mode: \"\"
  files:
    - path: run_0.mcap
";

    #[test]
    fn rosbag2_metadata_lists_its_files_in_order() {
        assert_eq!(
            metadata_files(ROSBAG2).unwrap(),
            vec!["run_0.mcap", "run_1.mcap"]
        );
        let flow = "relative_file_paths: [\"a_0.mcap\", 'a_1.mcap']\n";
        assert_eq!(metadata_files(flow).unwrap(), vec!["a_0.mcap", "a_1.mcap"]);
        // the list may stand at the key's own indentation (YAML allows it)
        let flush = "x:\n  relative_file_paths:\n  - b_0.mcap\n  - b_1.mcap\n  duration: 1\n";
        assert_eq!(metadata_files(flush).unwrap(), vec!["b_0.mcap", "b_1.mcap"]);
    }

    #[test]
    fn the_first_split_compressed_file_by_file_is_named() {
        let dir = Path::new("bag");
        let names = |n: &[&str]| n.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        let none = names(&["metadata.yaml", "notes.zstd", "bag_3.mcap.tmp"]);
        assert!(file_compressed_split(dir, &none).is_none());
        // by split index, not by name: bag_2 before bag_10
        let two = names(&["bag_10.mcap.zstd", "metadata.yaml", "bag_2.mcap.zstd"]);
        let e = file_compressed_split(dir, &two).unwrap().to_string();
        assert!(
            e.starts_with("bag/bag_2.mcap.zstd: a split compressed file by file"),
            "{e}"
        );
        assert!(e.contains("file-compressed splits are not read"), "{e}");
    }

    #[test]
    fn an_sqlite_file_is_named_as_such() {
        let dir = tempfile::tempdir().unwrap();
        let (db, text) = (dir.path().join("run_0.db3"), dir.path().join("notes.txt"));
        std::fs::write(&db, b"SQLite format 3\0and then pages").unwrap();
        std::fs::write(&text, b"neither SQLite nor MCAP").unwrap();
        let e = mcap_error(&db, 0, mcap::McapError::BadMagic).to_string();
        assert!(
            e.contains("run_0.db3")
                && e.contains("an SQLite database")
                && e.contains("ros2 bag convert"),
            "{e}"
        );
        let e = mcap_error(&text, 0, mcap::McapError::BadMagic).to_string();
        assert!(e.contains("not an MCAP file (bad magic)"), "{e}");
        let e = folder_mcap_files(dir.path()).unwrap_err().to_string();
        assert!(
            e.contains("rosbag2 sqlite3 files (run_0.db3)") && e.contains("ros2 bag reindex"),
            "{e}"
        );
    }

    #[test]
    fn other_bags_are_refused_with_what_to_do() {
        let sqlite = ROSBAG2.replace("storage_identifier: mcap", "storage_identifier: sqlite3");
        assert!(metadata_files(&sqlite)
            .unwrap_err()
            .contains("'sqlite3', surfmap reads MCAP"));
        let file = ROSBAG2.replace("compression_mode: \"\"", "compression_mode: FILE");
        assert!(metadata_files(&file).unwrap_err().contains("file by file"));
        let zstd = "relative_file_paths:\n  - r_0.mcap.zstd\n";
        assert!(metadata_files(zstd)
            .unwrap_err()
            .contains("not an MCAP file"));
        let escape = "relative_file_paths:\n  - ../x.mcap\n";
        assert!(metadata_files(escape)
            .unwrap_err()
            .contains("inside the bag"));
        assert!(metadata_files("a: 1\n")
            .unwrap_err()
            .contains("no relative_file_paths"));
        assert!(metadata_files("relative_file_paths:\nx: 1\n")
            .unwrap_err()
            .contains("lists no file"));
    }

    /// An MCAP file of `n` messages of 100 bytes, one uncompressed chunk each after a chunk
    /// of the channel record; the end of every message's chunk (from its summary).
    fn write_small(path: &Path, n: u64) -> Vec<u64> {
        let mut w = mcap::WriteOptions::new()
            .compression(None)
            .chunk_size(Some(1))
            .create(std::io::BufWriter::new(File::create(path).unwrap()))
            .unwrap();
        let ch = w.add_channel(0, "/x", "cdr", &Default::default()).unwrap();
        for i in 0..n {
            let header = mcap::records::MessageHeader {
                channel_id: ch,
                sequence: i as u32,
                log_time: i,
                publish_time: i,
            };
            w.write_to_known_channel(&header, &[i as u8; 100]).unwrap();
        }
        w.finish().unwrap();
        drop(w);
        let bytes = std::fs::read(path).unwrap();
        let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
        summary
            .chunk_indexes
            .iter()
            .skip(1)
            .map(|c| c.chunk_start_offset + c.chunk_length)
            .collect()
    }

    fn cut_to(path: &Path, len: u64) {
        let bytes = std::fs::read(path).unwrap();
        std::fs::write(path, &bytes[..len as usize]).unwrap();
    }

    fn read_all(path: &Path, policy: TruncatedLog) -> (Result<Vec<u64>>, Option<Truncation>) {
        let mut m = open_messages(path, policy).unwrap();
        let r = m.by_ref().map(|m| m.map(|m| m.log_time)).collect();
        (r, m.truncation().cloned())
    }

    #[test]
    fn a_cut_file_gives_its_whole_messages_only_when_asked() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("r.mcap");
        let ends = write_small(&p, 6);
        // one byte short of the end of message 3's chunk: messages 0, 1, 2 are whole
        cut_to(&p, ends[3] - 1);
        let (r, t) = read_all(&p, TruncatedLog::Refuse);
        let e = r.unwrap_err().to_string();
        assert!(
            e.contains("r.mcap: truncated MCAP: the file ends inside a record after 3 messages")
                && e.ends_with("pass --allow-truncated to use the 3 complete messages"),
            "{e}"
        );
        assert!(t.is_none());
        let (r, t) = read_all(&p, TruncatedLog::UseCompleteMessages);
        assert_eq!(r.unwrap(), vec![0, 1, 2]);
        let t = t.unwrap();
        // whole records up to the cut chunk: message 2's chunk and its message index
        assert_eq!(t.complete_messages, 3);
        assert!(t.bytes_read > ends[2]);
        assert_eq!(t.bytes_read, t.cut_record.as_ref().unwrap().offset);
        assert_eq!(t.bytes_total, ends[3] - 1);
        assert_eq!(t.cut_record.as_ref().unwrap().kind, "chunk");
        assert!(!t.data_complete);
        assert!(
            t.describe().contains("3 complete messages used"),
            "{}",
            t.describe()
        );
    }

    #[test]
    fn a_cut_summary_loses_no_message() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("r.mcap");
        write_small(&p, 4);
        // 5 bytes into the summary, after the data end record
        let summary = mcap::read::footer(&std::fs::read(&p).unwrap())
            .unwrap()
            .summary_start;
        cut_to(&p, summary + 5);
        let (r, _) = read_all(&p, TruncatedLog::Refuse);
        let e = r.unwrap_err().to_string();
        assert!(
            e.contains("ends in its summary, after all its 4 messages"),
            "{e}"
        );
        let (r, t) = read_all(&p, TruncatedLog::UseCompleteMessages);
        assert_eq!(r.unwrap().len(), 4);
        assert!(t.unwrap().data_complete);
    }

    #[test]
    fn only_the_last_file_of_a_bag_may_be_cut() {
        let dir = tempfile::tempdir().unwrap();
        let bag = dir.path().join("run");
        std::fs::create_dir(&bag).unwrap();
        let (a, b) = (bag.join("run_0.mcap"), bag.join("run_1.mcap"));
        let ends_a = write_small(&a, 3);
        let ends_b = write_small(&b, 3);
        cut_to(&b, ends_b[1] + 4);
        let (r, t) = read_all(&bag, TruncatedLog::UseCompleteMessages);
        assert_eq!(r.unwrap(), vec![0, 1, 2, 0, 1]);
        assert_eq!(t.unwrap().file, b);
        let (r, _) = read_all(&bag, TruncatedLog::Refuse);
        let e = r.unwrap_err().to_string();
        assert!(
            e.contains("run_1.mcap") && e.contains("use the 5 complete messages"),
            "{e}"
        );
        cut_to(&a, ends_a[0] + 20);
        for policy in [TruncatedLog::Refuse, TruncatedLog::UseCompleteMessages] {
            let (r, t) = read_all(&bag, policy);
            let e = r.unwrap_err().to_string();
            assert!(
                e.contains("run_0.mcap: truncated MCAP: the file ends inside a record after 1 \
                            messages, but it is not the last file of the bag ('run_1.mcap' follows)"),
                "{e}"
            );
            assert!(t.is_none());
        }
    }

    #[test]
    fn a_file_shorter_than_the_magic_is_not_mcap() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("r.mcap");
        write_small(&p, 1);
        cut_to(&p, 5);
        let (r, _) = read_all(&p, TruncatedLog::UseCompleteMessages);
        let e = r.unwrap_err().to_string();
        assert!(e.contains("r.mcap: not an MCAP file (5 bytes"), "{e}");
    }

    #[test]
    fn split_files_sort_by_their_index() {
        let mut names = vec!["r_10.mcap", "r_2.mcap", "r_0.mcap", "r_1.mcap"];
        names.sort_by_key(|n| (split_index(n), n.to_string()));
        assert_eq!(names, vec!["r_0.mcap", "r_1.mcap", "r_2.mcap", "r_10.mcap"]);
        assert_eq!(split_index("plain.mcap"), None);
        // a name ending in a time stamp of the old form: the index after the last `_`
        assert_eq!(split_index("rosbag2_2021_06_25-15_10_54_3.mcap"), Some(3));
    }

    #[test]
    fn split_files_named_index_first_sort_by_their_index() {
        // Rolling's names: index, prefix (the folder's name without its time stamp), the time
        // the file was opened; the seconds are not the index
        let mut names = vec![
            "10_run_2026_01_01-12_00_01.mcap",
            "2_run_2026_01_01-11_59_59.mcap",
            "0_run_2026_01_01-11_59_58.mcap",
            "1_run_2026_01_01-11_59_59.mcap",
        ];
        names.sort_by_key(|n| (split_index(n), n.to_string()));
        assert_eq!(
            names,
            vec![
                "0_run_2026_01_01-11_59_58.mcap",
                "1_run_2026_01_01-11_59_59.mcap",
                "2_run_2026_01_01-11_59_59.mcap",
                "10_run_2026_01_01-12_00_01.mcap",
            ]
        );
        assert_eq!(split_index("3_my_run_2026_01_01-11_59_58.mcap"), Some(3));
        assert_eq!(split_index("3_rosbag2_2026_01_01-11_59_58.mcap"), Some(3));
    }
}
