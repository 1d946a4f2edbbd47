//! Recordings that were not closed. When a robot loses power or `ros2 bag record` is killed, the
//! MCAP file has no summary or footer and may end inside a chunk or a record. Such a file is an
//! error by default ([`TruncatedLog::Refuse`], naming the file and what to do); with
//! [`TruncatedLog::UseCompleteMessages`] (`--allow-truncated`) the reader uses every message it
//! read whole and says where the file was cut ([`Truncation`]). The mcap crate's streaming
//! reader (0.26, `io::MessageReader` over `sans_io::LinearReader`) decompresses a chunk
//! incrementally and hands out each record as soon as it is decompressed whole, then reports
//! `UnexpectedEof`: so the complete messages of a chunk that is cut are used too (of a zstd or
//! lz4 chunk, those up to its last whole compressed block), not only those of the chunks before
//! it. Their chunk CRC cannot be checked (it covers the whole chunk); each message is still
//! decoded and checked as any other. Where the file ends is found by walking the top-level record
//! framing (opcode, 64-bit length) from the magic ([`cut_point`]): the offset after the last
//! whole record and the record the file ends in. Which frames a cut leaves incomplete is decided
//! by the synchronisation ([`super::sync`], [`super::DropReason::Truncated`]). Offsets and sizes
//! are bytes from the start of the file.

use std::io::{Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::error::{Error, Result};

/// What the reader does with an MCAP file that ends before it was closed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum TruncatedLog {
    /// Fail with an error naming the file and `--allow-truncated` (the default: a cut file is
    /// not taken for a whole recording without the user saying so).
    #[default]
    Refuse,
    /// Use every message read whole, drop the frames the cut left incomplete, and report the
    /// cut ([`Truncation`]). Only the last file of a bag folder may be cut.
    UseCompleteMessages,
}

/// The top-level record a cut file ends in.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct CutRecord {
    /// Record type (`chunk`, `message`, `statistics`, ...; `record` when even its opcode is
    /// missing, `end magic` after the footer).
    pub kind: String,
    /// Where it starts.
    pub offset: u64,
    /// Its length with opcode and length field, as its length field declares (None when the
    /// file ends inside the length field).
    pub bytes: Option<u64>,
}

/// Where an MCAP file ends, from its record framing.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct CutPoint {
    /// End of the last whole top-level record (8, the magic, when there is none).
    pub bytes_read: u64,
    /// Length of the file.
    pub bytes_total: u64,
    /// The record the file ends in (None: it ends between two records).
    pub cut_record: Option<CutRecord>,
    /// The data section's end record was read: every message is there, only the summary (or
    /// the footer) is cut.
    pub data_complete: bool,
}

/// A file of a log that was cut before it was closed, as the reader used it.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Truncation {
    /// The cut file.
    pub file: PathBuf,
    /// Messages of that file read whole (and used).
    pub complete_messages: u64,
    /// End of its last whole top-level record: everything before was read; of the record after
    /// it, only the messages decompressed whole.
    pub bytes_read: u64,
    /// Its length: where it was cut.
    pub bytes_total: u64,
    /// The record it ends in.
    pub cut_record: Option<CutRecord>,
    /// Every message was written; only the summary or footer is missing.
    pub data_complete: bool,
}

impl Truncation {
    /// From the file's [`CutPoint`] and the messages read from it.
    pub fn new(file: &Path, complete_messages: u64, at: CutPoint) -> Self {
        Truncation {
            file: file.to_path_buf(),
            complete_messages,
            bytes_read: at.bytes_read,
            bytes_total: at.bytes_total,
            cut_record: at.cut_record,
            data_complete: at.data_complete,
        }
    }

    /// One line: which file, where it ends and what was used.
    pub fn describe(&self) -> String {
        let inside = match &self.cut_record {
            None => "between two records".to_string(),
            Some(r) => match r.bytes {
                Some(b) => format!(
                    "inside a {} of {b} bytes at byte {} ({} of them present)",
                    r.kind,
                    r.offset,
                    self.bytes_total - r.offset
                ),
                None => format!(
                    "inside the length field of a {} at byte {}",
                    r.kind, r.offset
                ),
            },
        };
        let what = if self.data_complete {
            "every message was written, only the summary is missing"
        } else {
            "the messages after the cut are lost"
        };
        format!(
            "{} was cut at byte {} {inside}, before the bag was closed: {} complete messages \
             used, whole records up to byte {} ({what})",
            self.file.display(),
            self.bytes_total,
            self.complete_messages,
            self.bytes_read
        )
    }
}

/// The MCAP magic at both ends of a file.
const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";
/// Opcode and length of every record.
pub(crate) const RECORD_HEAD: u64 = 1 + 8;
pub(crate) const FOOTER: u8 = 0x02;
const DATA_END: u8 = 0x0f;

/// The name of a record type (MCAP specification, "Records").
fn record_kind(opcode: u8) -> String {
    match opcode {
        0x01 => "header",
        0x02 => "footer",
        0x03 => "schema",
        0x04 => "channel",
        0x05 => "message",
        0x06 => "chunk",
        0x07 => "message index",
        0x08 => "chunk index",
        0x09 => "attachment",
        0x0a => "attachment index",
        0x0b => "statistics",
        0x0c => "metadata",
        0x0d => "metadata index",
        0x0e => "summary offset",
        0x0f => "data end",
        _ => return format!("record (opcode 0x{opcode:02x})"),
    }
    .to_string()
}

/// Where the MCAP file at `path` ends (see [`walk`]).
pub fn cut_point(path: &Path) -> Result<CutPoint> {
    let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let len = file.metadata().map_err(|e| Error::io(path, e))?.len();
    walk(std::io::BufReader::new(file), len).map_err(|e| Error::io(path, e))
}

/// Walk the top-level records of an MCAP stream of `len` bytes (opcode, length, skip the
/// body) from after its magic to where it ends; the stream's magic is not checked here.
pub fn walk<R: Read + Seek>(mut r: R, len: u64) -> std::io::Result<CutPoint> {
    let mut framing = Framing::after_magic();
    r.seek(SeekFrom::Start(framing.pos()))?;
    loop {
        match framing.next(&mut r, len)? {
            (Framed::Record { end, .. }, _) => {
                // `end` ≤ `len`, so the body fits in an i64 seek
                r.seek(SeekFrom::Start(end))?;
            }
            (Framed::End(at), _) => return Ok(at),
        }
    }
}

/// The walk of [`walk`] one top-level record at a time, so that a reader of a growing file can
/// go on from the last whole record ([`super::growing`]): where the next record starts and
/// what the records before it said.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Framing {
    /// Offset of the next record.
    pos: u64,
    /// The data end record was passed.
    data_complete: bool,
    /// The footer was passed: the end magic comes next.
    after_footer: bool,
}

/// One step of a [`Framing`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) enum Framed {
    /// A whole record: `[offset, end)`, opcode and length included.
    Record {
        /// Where it starts.
        offset: u64,
        /// Its opcode.
        opcode: u8,
        /// Where it ends.
        end: u64,
    },
    /// The stream ends here: after its last whole record, inside a record or inside the end
    /// magic (or, after the end magic, wherever).
    End(CutPoint),
}

impl Framing {
    /// At the first record, after the magic.
    pub(crate) fn after_magic() -> Self {
        Framing {
            pos: MAGIC.len() as u64,
            data_complete: false,
            after_footer: false,
        }
    }

    /// Offset of the next record.
    pub(crate) fn pos(&self) -> u64 {
        self.pos
    }

    /// The next record of a stream of `len` bytes, its head (opcode and length, as many of
    /// the 9 bytes as there are) read from `r`, which stands at [`Framing::pos`]; the caller
    /// reads or skips the body before the next call. Returns the head bytes read too.
    pub(crate) fn next<R: Read>(
        &mut self,
        r: &mut R,
        len: u64,
    ) -> std::io::Result<(Framed, ([u8; RECORD_HEAD as usize], usize))> {
        let magic = MAGIC.len() as u64;
        let mut head = [0u8; RECORD_HEAD as usize];
        let mut at = CutPoint {
            bytes_read: self.pos.min(len),
            bytes_total: len,
            cut_record: None,
            data_complete: self.data_complete,
        };
        if len < magic {
            at.cut_record = Some(CutRecord {
                kind: "magic".into(),
                offset: 0,
                bytes: Some(magic),
            });
            return Ok((Framed::End(at), (head, 0)));
        }
        let pos = self.pos;
        if pos >= len {
            return Ok((Framed::End(at), (head, 0)));
        }
        if self.after_footer {
            if len - pos < magic {
                at.cut_record = Some(CutRecord {
                    kind: "end magic".into(),
                    offset: pos,
                    bytes: Some(magic),
                });
            } else {
                at.bytes_read = pos + magic;
            }
            return Ok((Framed::End(at), (head, 0)));
        }
        let rest = len - pos;
        let have = rest.min(RECORD_HEAD) as usize;
        r.read_exact(&mut head[..have])?;
        if rest < RECORD_HEAD {
            at.cut_record = Some(CutRecord {
                kind: record_kind(head[0]),
                offset: pos,
                bytes: None,
            });
            return Ok((Framed::End(at), (head, have)));
        }
        let body = u64::from_le_bytes(head[1..].try_into().expect("8 bytes"));
        let end = pos.saturating_add(RECORD_HEAD).saturating_add(body);
        if end > len {
            at.cut_record = Some(CutRecord {
                kind: record_kind(head[0]),
                offset: pos,
                bytes: Some(RECORD_HEAD.saturating_add(body)),
            });
            return Ok((Framed::End(at), (head, have)));
        }
        match head[0] {
            DATA_END => self.data_complete = true,
            FOOTER => self.after_footer = true,
            _ => {}
        }
        self.pos = end;
        Ok((
            Framed::Record {
                offset: pos,
                opcode: head[0],
                end,
            },
            (head, have),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Cursor;

    /// An MCAP of `n` messages of 100 bytes, uncompressed: a chunk of the channel record, then
    /// one chunk per message.
    fn small_mcap(n: u64) -> Vec<u8> {
        let mut out = Cursor::new(Vec::new());
        let mut w = mcap::WriteOptions::new()
            .compression(None)
            .chunk_size(Some(1))
            .create(&mut out)
            .unwrap();
        let ch = w.add_channel(0, "/x", "cdr", &Default::default()).unwrap();
        for i in 0..n {
            w.write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id: ch,
                    sequence: i as u32,
                    log_time: i,
                    publish_time: i,
                },
                &[i as u8; 100],
            )
            .unwrap();
        }
        w.finish().unwrap();
        drop(w);
        out.into_inner()
    }

    /// (start, length) of every chunk, from the file's own summary (chunk indexes).
    fn chunks(bytes: &[u8]) -> Vec<(u64, u64)> {
        let summary = mcap::Summary::read(bytes).unwrap().unwrap();
        summary
            .chunk_indexes
            .iter()
            .map(|c| (c.chunk_start_offset, c.chunk_length))
            .collect()
    }

    fn at(bytes: &[u8], cut: usize) -> CutPoint {
        walk(Cursor::new(&bytes[..cut]), cut as u64).unwrap()
    }

    #[test]
    fn a_whole_file_ends_after_its_end_magic() {
        let bytes = small_mcap(5);
        let p = at(&bytes, bytes.len());
        assert_eq!(p.bytes_read, bytes.len() as u64);
        assert_eq!((p.cut_record, p.data_complete), (None, true));
    }

    #[test]
    fn a_cut_inside_a_chunk_names_that_chunk() {
        let bytes = small_mcap(5);
        let chunks = chunks(&bytes);
        assert_eq!(chunks.len(), 6);
        for (k, &(start, length)) in chunks.iter().enumerate() {
            // one byte in, half way, one byte short of its end
            for cut in [start + 1, start + length / 2, start + length - 1] {
                let p = at(&bytes, cut as usize);
                assert_eq!(p.bytes_read, start, "chunk {k}, cut {cut}");
                assert_eq!(p.bytes_total, cut);
                let r = p.cut_record.expect("cut inside a record");
                assert_eq!(r.offset, start);
                assert!(!p.data_complete);
                if cut - start >= RECORD_HEAD {
                    assert_eq!((r.kind.as_str(), r.bytes), ("chunk", Some(length)));
                } else {
                    assert_eq!((r.kind.as_str(), r.bytes), ("chunk", None));
                }
            }
            // exactly at its end: between two records
            let p = at(&bytes, (start + length) as usize);
            assert_eq!((p.bytes_read, p.cut_record), (start + length, None));
        }
    }

    #[test]
    fn a_cut_in_the_summary_keeps_every_message() {
        let bytes = small_mcap(3);
        let (start, length) = *chunks(&bytes).last().unwrap();
        let footer = mcap::read::footer(&bytes).unwrap();
        let summary = footer.summary_start;
        assert!(summary > start + length);
        let p = at(&bytes, summary as usize + 3);
        assert!(p.data_complete);
        assert_eq!(p.bytes_read, summary);
        // the footer's 8 bytes of end magic cut short
        let p = at(&bytes, bytes.len() - 3);
        assert_eq!(p.cut_record.unwrap().kind, "end magic");
    }

    #[test]
    fn a_cut_inside_the_magic_is_the_magic() {
        let bytes = small_mcap(1);
        for cut in 0..8 {
            let p = at(&bytes, cut);
            assert_eq!(p.cut_record.unwrap().kind, "magic", "{cut}");
            assert_eq!(p.bytes_read, cut as u64);
        }
        assert_eq!(at(&bytes, 8).cut_record, None);
        assert_eq!(at(&bytes, 8).bytes_read, 8);
    }
}
