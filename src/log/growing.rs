//! Reading a log that is still being written (`surfmap fuse --follow`) from where the last read
//! stopped, instead of from its start. A file being recorded only grows, and a top-level MCAP
//! record (a chunk, a message index, ...) does not change once it is whole, so [`GrowingLog`]
//! keeps, between two reads, pass one's state (`reader::PassOne`) and where the MCAP
//! stream stood (`FileCursor`: the offset of the first record that was not whole, the
//! channels and schemas read before it, the messages counted) as of the end of the last whole
//! record. The next read goes on from there: it reads the records that became whole into that
//! state, and the complete messages of the record the file now ends in (of a zstd or lz4
//! chunk, those up to its last whole compressed block, as [`super::truncation`] describes)
//! into a copy of it, which gives this read's [`InspectionLog`]. So one read costs the bytes
//! written since the last whole record before the previous cut, plus copying and sorting the
//! small per-message state (stamps, camera infos, joint samples), not the file. Files of a bag
//! folder before the last are closed: they are read once. The result is what
//! [`InspectionLog::open_with`] with [`super::TruncatedLog::UseCompleteMessages`] gives of the
//! file as it is then: the same messages go through the same pass one in the same order (the
//! MCAP reader is the mcap crate's `LinearReader`, fed the same bytes, with the checks of its
//! `MessageReader`: channel and schema records, chunk CRCs, the record length limit), and
//! where the file ends is found by the same record walk ([`super::truncation::walk`], one
//! record at a time). If the files are not the ones read before (a file shorter than where the
//! last read stopped, another list of files), or a read fails, the next read starts again from
//! the start.
//!
//! The second pass (the images of the frames a read decided, [`InspectionLog::frames`]) also
//! starts at the first record holding an image it needs rather than at the start of the log:
//! the log a read gives carries, per image message, the record it is in, with the stream's
//! state there (`ImagePositions`). Offsets and counts are bytes and messages of the files.

use std::borrow::Cow;
use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::{BufReader, Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

use mcap::records::{op, Record};
use mcap::sans_io::{LinearReadEvent, LinearReader};
use mcap::{Channel, McapError, Message, Schema};
use serde::Serialize;

use super::bag::{judge_cut, log_files, mcap_error, reader_options};
use super::reader::{InspectionLog, PassOne};
use super::sync::SyncPlan;
use super::topics::Topics;
use super::truncation::{CutPoint, Framed, Framing, TruncatedLog, FOOTER};
use crate::error::{Error, Result};

/// The schemas and channels an MCAP stream has defined, with the checks of the mcap crate's
/// `ChannelAccumulator` (schema id 0 is invalid, a redefinition must equal the first, a
/// channel's schema must be known), which cannot be copied.
#[derive(Debug, Clone, Default)]
struct Channels {
    schemas: HashMap<u16, Arc<Schema<'static>>>,
    channels: HashMap<u16, Arc<Channel<'static>>>,
}

impl Channels {
    fn add_schema(
        &mut self,
        header: mcap::records::SchemaHeader,
        data: &[u8],
    ) -> std::result::Result<(), McapError> {
        if header.id == 0 {
            return Err(McapError::InvalidSchemaId);
        }
        match self.schemas.get(&header.id) {
            Some(s) if s.name == header.name && s.encoding == header.encoding => {
                if s.data.as_ref() == data {
                    Ok(())
                } else {
                    Err(McapError::ConflictingSchemas(header.name))
                }
            }
            Some(_) => Err(McapError::ConflictingSchemas(header.name)),
            None => {
                let schema = Schema {
                    id: header.id,
                    name: header.name,
                    encoding: header.encoding,
                    data: Cow::Owned(data.to_vec()),
                };
                self.schemas.insert(schema.id, Arc::new(schema));
                Ok(())
            }
        }
    }

    fn add_channel(&mut self, chan: mcap::records::Channel) -> std::result::Result<(), McapError> {
        let schema = if chan.schema_id == 0 {
            None
        } else {
            match self.schemas.get(&chan.schema_id) {
                Some(s) => Some(s.clone()),
                None => return Err(McapError::UnknownSchema(chan.topic, chan.schema_id)),
            }
        };
        match self.channels.get(&chan.id) {
            Some(c) => {
                let same = c.topic == chan.topic
                    && c.schema.as_ref().map_or(0, |s| s.id) == chan.schema_id
                    && c.message_encoding == chan.message_encoding
                    && c.metadata == chan.metadata;
                if same {
                    Ok(())
                } else {
                    Err(McapError::ConflictingChannels(chan.topic))
                }
            }
            None => {
                let channel = Channel {
                    id: chan.id,
                    topic: chan.topic,
                    schema,
                    message_encoding: chan.message_encoding,
                    metadata: chan.metadata,
                };
                self.channels.insert(channel.id, Arc::new(channel));
                Ok(())
            }
        }
    }
}

/// Where the MCAP stream of one file stands between two top-level records: everything a reader
/// needs to go on from there as if it had read the file from its start.
#[derive(Debug, Clone)]
pub(crate) struct FileCursor {
    /// The magic was read: the stream goes on at a record.
    started: bool,
    /// The record walk: where the next record starts.
    framing: Framing,
    /// Shared until a record adds to them (a copy per record would cost a map per record).
    channels: Arc<Channels>,
    /// Messages of the file before this point.
    messages: u64,
    /// The data end record was read (the summary's records are not checked).
    past_data_end: bool,
}

impl FileCursor {
    /// At the start of a file.
    fn new() -> Self {
        FileCursor {
            started: false,
            framing: Framing::after_magic(),
            channels: Arc::default(),
            messages: 0,
            past_data_end: false,
        }
    }

    /// Offset of the next record (0 before the magic).
    fn offset(&self) -> u64 {
        if self.started {
            self.framing.pos()
        } else {
            0
        }
    }
}

/// How a file's stream ended.
#[derive(Debug, Clone, PartialEq)]
enum FileEnd {
    /// After its end magic: the file is closed.
    Closed,
    /// Where the file ends now, before it was closed.
    Cut(CutPoint),
}

/// What is given to the MCAP reader next.
#[derive(Debug, Clone, Copy)]
enum Feed {
    /// The magic.
    Magic,
    /// The whole record ending at `end`.
    Record { end: u64 },
    /// The bytes from where the record walk ended to the end of the file.
    Tail,
    /// Nothing: the end of the file.
    Eof,
}

/// A message with where it came from.
struct Item {
    message: Message<'static>,
    /// Offset of the top-level record it is in.
    record: u64,
    /// It is in a whole record, before where the next read starts.
    committed: bool,
}

/// The messages of one file from a [`FileCursor`] to `len`, fed to the MCAP reader one
/// top-level record at a time (so that a record inside a chunk is known as such, as the mcap
/// crate's `MessageReader` knows it).
struct FileStream {
    path: PathBuf,
    file: BufReader<File>,
    /// Next byte of the file for the reader.
    at: u64,
    len: u64,
    reader: LinearReader,
    /// The stream's state, as the records pass.
    live: FileCursor,
    /// The state at the start of the current record.
    record_start: FileCursor,
    /// Where the next read starts, once the stream has passed it: before the record the file
    /// ends in, or before the footer.
    resume: Option<FileCursor>,
    in_chunk: bool,
    feed: Feed,
    /// Head bytes of the current record read by the walk, not given to the reader yet.
    pending: Vec<u8>,
    cut: Option<CutPoint>,
    end: Option<FileEnd>,
    done: bool,
    /// Bytes given to the reader.
    bytes: Arc<AtomicU64>,
}

impl FileStream {
    fn open(path: &Path, cursor: FileCursor, len: u64, bytes: Arc<AtomicU64>) -> Result<Self> {
        let mut file = File::open(path).map_err(|e| Error::io(path, e))?;
        let at = cursor.offset();
        file.seek(SeekFrom::Start(at))
            .map_err(|e| Error::io(path, e))?;
        let reader = LinearReader::new_with_options(
            reader_options()
                .with_skip_start_magic(cursor.started)
                .with_emit_chunks(false),
        );
        Ok(FileStream {
            path: path.to_path_buf(),
            file: BufReader::with_capacity(1 << 20, file),
            at,
            len,
            reader,
            record_start: cursor.clone(),
            feed: if cursor.started {
                // the record before the cursor is done: the walk goes on
                Feed::Record { end: at }
            } else {
                Feed::Magic
            },
            live: cursor,
            resume: None,
            in_chunk: false,
            pending: Vec::new(),
            cut: None,
            end: None,
            done: false,
            bytes,
        })
    }

    /// Where the next read of the file starts (once the stream has ended).
    fn resume(&self) -> FileCursor {
        self.resume.clone().unwrap_or_else(|| self.live.clone())
    }

    /// The walk's next record (or the end), after the magic or a whole record.
    fn next_record(&mut self) -> Result<()> {
        self.live.started = true;
        let before = self.live.clone();
        let (framed, (head, have)) = self
            .live
            .framing
            .next(&mut self.file, self.len)
            .map_err(|e| Error::io(&self.path, e))?;
        self.at += have as u64;
        self.pending = head[..have].to_vec();
        self.in_chunk = have > 0 && head[0] == op::CHUNK;
        match framed {
            Framed::Record { opcode, end, .. } => {
                if opcode == FOOTER && self.resume.is_none() {
                    self.resume = Some(before.clone());
                }
                self.feed = Feed::Record { end };
            }
            Framed::End(at) => {
                if self.resume.is_none() {
                    self.resume = Some(before.clone());
                }
                self.cut = Some(at);
                self.feed = Feed::Tail;
            }
        }
        self.record_start = before;
        Ok(())
    }

    /// Answer the reader's request for `need` more bytes.
    fn give(&mut self, need: usize) -> Result<()> {
        loop {
            let limit = match self.feed {
                Feed::Magic => self.len.min(8),
                Feed::Record { end } => end,
                Feed::Tail => self.len,
                Feed::Eof => {
                    self.reader.notify_read(0);
                    return Ok(());
                }
            };
            if !self.pending.is_empty() {
                let n = need.min(self.pending.len());
                self.reader.insert(n).copy_from_slice(&self.pending[..n]);
                self.reader.notify_read(n);
                self.pending.drain(..n);
                self.bytes.fetch_add(n as u64, Ordering::Relaxed);
                return Ok(());
            }
            if self.at < limit {
                let n = need.min((limit - self.at) as usize).max(1);
                let read = loop {
                    match self.file.read(self.reader.insert(n)) {
                        Ok(k) => break k,
                        Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                        Err(e) => return Err(Error::io(&self.path, e)),
                    }
                };
                if read == 0 {
                    // the file is shorter than it was: its end
                    self.feed = Feed::Eof;
                }
                self.reader.notify_read(read);
                self.at += read as u64;
                self.bytes.fetch_add(read as u64, Ordering::Relaxed);
                return Ok(());
            }
            match self.feed {
                Feed::Magic | Feed::Record { .. } => self.next_record()?,
                Feed::Tail => self.feed = Feed::Eof,
                Feed::Eof => unreachable!("handled above"),
            }
        }
    }

    fn fail(&mut self, e: McapError) -> Option<Result<Item>> {
        self.done = true;
        Some(Err(mcap_error(&self.path, self.live.messages, e)))
    }
}

impl Iterator for FileStream {
    type Item = Result<Item>;

    /// The next message, as the mcap crate's `MessageReader` links it.
    fn next(&mut self) -> Option<Self::Item> {
        if self.done {
            return None;
        }
        loop {
            let event = match self.reader.next_event() {
                None => {
                    self.done = true;
                    self.end = Some(FileEnd::Closed);
                    return None;
                }
                Some(Err(McapError::UnexpectedEof)) if matches!(self.feed, Feed::Eof) => {
                    self.done = true;
                    let at = self.cut.take().expect("the walk ended before the stream");
                    self.end = Some(FileEnd::Cut(at));
                    return None;
                }
                Some(Err(e)) => return self.fail(e),
                Some(Ok(event)) => event,
            };
            let (opcode, data) = match event {
                LinearReadEvent::ReadRequest(need) => {
                    if let Err(e) = self.give(need) {
                        self.done = true;
                        return Some(Err(e));
                    }
                    continue;
                }
                LinearReadEvent::Record { opcode, data } => (opcode, data),
            };
            // a chunk may not hold a data end record: one inside a chunk is skipped
            if opcode == op::DATA_END {
                if !self.in_chunk {
                    self.live.past_data_end = true;
                }
                continue;
            }
            let record = match mcap::parse_record(opcode, data) {
                Ok(r) => r,
                Err(e) => return self.fail(e),
            };
            // the summary repeats schemas and channels: not checked again
            if self.live.past_data_end {
                continue;
            }
            let added = match record {
                Record::Schema { header, data } => {
                    Arc::make_mut(&mut self.live.channels).add_schema(header, &data)
                }
                Record::Channel(channel) => {
                    Arc::make_mut(&mut self.live.channels).add_channel(channel)
                }
                Record::Message { header, data } => {
                    let Some(channel) = self.live.channels.channels.get(&header.channel_id) else {
                        let e = McapError::UnknownChannel(header.sequence, header.channel_id);
                        return self.fail(e);
                    };
                    let message = Message {
                        channel: channel.clone(),
                        sequence: header.sequence,
                        log_time: header.log_time,
                        publish_time: header.publish_time,
                        data: Cow::Owned(data.into_owned()),
                    };
                    self.live.messages += 1;
                    return Some(Ok(Item {
                        message,
                        record: self.record_start.offset(),
                        committed: self.resume.is_none(),
                    }));
                }
                _ => Ok(()),
            };
            if let Err(e) = added {
                return self.fail(e);
            }
        }
    }
}

/// The stream's state at the start of a record holding image messages, and how many messages
/// of each image topic came before it.
#[derive(Debug)]
struct Checkpoint {
    /// Index of the file among the log's.
    file: usize,
    cursor: FileCursor,
    counts: BTreeMap<String, usize>,
}

/// Where the image messages of a log read by a [`GrowingLog`] are: for each image topic (asked
/// for, or image_transport's compressed fallback) the record of each of its messages, by
/// ordinal, with the stream's state there.
#[derive(Debug, Clone, Default)]
pub(crate) struct ImagePositions {
    /// The log's files and their lengths when it was read.
    files: Vec<(PathBuf, u64)>,
    checkpoints: Vec<Arc<Checkpoint>>,
    /// Checkpoint of each message of an image topic, by ordinal.
    by_topic: BTreeMap<String, Vec<u32>>,
    /// Bytes the second passes over the log read (shared with the [`GrowingLog`]).
    bytes: Arc<AtomicU64>,
}

impl ImagePositions {
    /// Note `item` of file `file`, at a record that started at `start`.
    fn note(&mut self, file: usize, item: &Item, start: &FileCursor, topics: &Topics) {
        let topic = &item.message.channel.topic;
        if !topics.is_image_topic(topic) {
            return;
        }
        let at = (file, item.record);
        if self
            .checkpoints
            .last()
            .is_none_or(|c| (c.file, c.cursor.offset()) != at)
        {
            let counts = self
                .by_topic
                .iter()
                .map(|(t, v)| (t.clone(), v.len()))
                .collect();
            self.checkpoints.push(Arc::new(Checkpoint {
                file,
                cursor: start.clone(),
                counts,
            }));
        }
        let k = (self.checkpoints.len() - 1) as u32;
        self.by_topic.entry(topic.clone()).or_default().push(k);
    }

    /// The messages the second pass over `log` needs for `plan`: from the first record holding
    /// one of its images, with the count of messages of the colour, depth and label topics
    /// before it.
    pub(crate) fn messages_for(
        &self,
        log: &InspectionLog,
        plan: &SyncPlan,
    ) -> (super::frames::MessageIter, [usize; 3]) {
        let t = &log.topics;
        let at = |topic: &str, ordinal: usize| {
            self.by_topic
                .get(topic)
                .and_then(|v| v.get(ordinal))
                .copied()
        };
        let first = plan
            .frames
            .iter()
            .flat_map(|f| {
                [
                    at(&t.color, f.color_ordinal),
                    at(&t.depth, f.depth_ordinal),
                    f.labels_ordinal.and_then(|l| at(&t.labels, l)),
                ]
            })
            .flatten()
            .min();
        let (file, cursor, counts) = match first {
            Some(k) => {
                let c = &self.checkpoints[k as usize];
                let n = |topic: &str| c.counts.get(topic).copied().unwrap_or(0);
                (
                    c.file,
                    c.cursor.clone(),
                    [n(&t.color), n(&t.depth), n(&t.labels)],
                )
            }
            // no image of the plan was noted (an empty plan): from the start
            None => (0, FileCursor::new(), [0; 3]),
        };
        let messages = PositionedMessages {
            files: self.files[file.min(self.files.len())..].to_vec(),
            first: Some(cursor),
            stream: None,
            bytes: self.bytes.clone(),
            failed: false,
        };
        (Box::new(messages), counts)
    }
}

/// The messages of a log's files from a cursor in the first of them.
struct PositionedMessages {
    files: Vec<(PathBuf, u64)>,
    first: Option<FileCursor>,
    stream: Option<FileStream>,
    bytes: Arc<AtomicU64>,
    failed: bool,
}

impl Iterator for PositionedMessages {
    type Item = Result<Message<'static>>;

    fn next(&mut self) -> Option<Self::Item> {
        while !self.failed {
            if let Some(s) = &mut self.stream {
                match s.next() {
                    Some(Ok(item)) => return Some(Ok(item.message)),
                    Some(Err(e)) => {
                        self.failed = true;
                        return Some(Err(e));
                    }
                    None => self.stream = None,
                }
            }
            if self.files.is_empty() {
                return None;
            }
            let (path, len) = self.files.remove(0);
            let cursor = self.first.take().unwrap_or_else(FileCursor::new);
            match FileStream::open(&path, cursor, len, self.bytes.clone()) {
                Ok(s) => self.stream = Some(s),
                Err(e) => {
                    self.failed = true;
                    return Some(Err(e));
                }
            }
        }
        None
    }
}

/// What one read of a [`GrowingLog`] took from its files.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct ReadCount {
    /// Bytes given to the MCAP reader.
    pub bytes: u64,
    /// Messages read.
    pub messages: u64,
}

/// A log (a file or a bag folder) that is still being written, read again and again from where
/// the last read stopped (see the module documentation). A clone goes on from the same point
/// (and adds to the same count of the second passes' bytes).
#[derive(Debug, Clone)]
pub struct GrowingLog {
    path: PathBuf,
    topics: Topics,
    /// Files read to their end (closed), with their lengths.
    done: Vec<(PathBuf, u64)>,
    /// The file being read and where its last read stopped.
    current: Option<(PathBuf, FileCursor)>,
    /// Pass one's state, and the images' positions, where the last read stopped.
    pass: PassOne,
    positions: ImagePositions,
    last: ReadCount,
    total: ReadCount,
    pass_two_bytes: Arc<AtomicU64>,
}

impl GrowingLog {
    /// Follow the log at `path`, reading `topics`; nothing is read yet.
    pub fn new(path: &Path, topics: &Topics) -> Self {
        let pass_two_bytes = Arc::new(AtomicU64::new(0));
        GrowingLog {
            path: path.to_path_buf(),
            topics: topics.clone(),
            done: Vec::new(),
            current: None,
            pass: PassOne::new(path, topics, TruncatedLog::UseCompleteMessages),
            positions: ImagePositions {
                bytes: pass_two_bytes.clone(),
                ..Default::default()
            },
            last: ReadCount::default(),
            total: ReadCount::default(),
            pass_two_bytes,
        }
    }

    /// Start again from the start of the log at the next read.
    fn restart(&mut self) {
        let mut fresh = GrowingLog::new(&self.path, &self.topics);
        fresh.total = self.total;
        fresh.pass_two_bytes = self.pass_two_bytes.clone();
        fresh.positions.bytes = self.pass_two_bytes.clone();
        *self = fresh;
    }

    /// The log as it is now: what [`InspectionLog::open_with`] with
    /// [`TruncatedLog::UseCompleteMessages`] gives, read from where the last read stopped. Its
    /// second pass ([`InspectionLog::frames`]) starts at the first record it needs. On an error
    /// the next read starts from the start of the log.
    pub fn read(&mut self) -> Result<InspectionLog> {
        let r = self.read_on();
        if r.is_err() {
            self.restart();
        }
        r
    }

    /// What the last read took.
    pub fn last_read(&self) -> ReadCount {
        self.last
    }

    /// What every read took, in all (pass one).
    pub fn total_read(&self) -> ReadCount {
        self.total
    }

    /// Bytes the second passes over the logs this one gave have read, in all.
    pub fn pass_two_bytes(&self) -> u64 {
        self.pass_two_bytes.load(Ordering::Relaxed)
    }

    fn read_on(&mut self) -> Result<InspectionLog> {
        let files = log_files(&self.path)?;
        let same_files =
            files.len() >= self.done.len()
                && self.done.iter().zip(&files).all(|((d, len), f)| {
                    d == f && std::fs::metadata(f).is_ok_and(|m| m.len() == *len)
                })
                && self.current.as_ref().is_none_or(|(p, c)| {
                    files.get(self.done.len()) == Some(p)
                        && std::fs::metadata(p).is_ok_and(|m| m.len() >= c.offset())
                });
        if !same_files {
            self.restart();
        }
        let bytes = Arc::new(AtomicU64::new(0));
        let mut messages = 0;
        let mut tail: Option<(PassOne, ImagePositions)> = None;
        let mut truncation = None;
        let mut lengths: Vec<(PathBuf, u64)> = self.done.clone();
        for (i, file) in files.iter().enumerate().skip(self.done.len()) {
            let len = std::fs::metadata(file)
                .map_err(|e| Error::io(file, e))?
                .len();
            lengths.push((file.clone(), len));
            let cursor = match self.current.take() {
                Some((p, c)) if &p == file => c,
                _ => FileCursor::new(),
            };
            let mut stream = FileStream::open(file, cursor, len, bytes.clone())?;
            while let Some(item) = stream.next() {
                let item = item?;
                messages += 1;
                let (pass, positions) = match (&mut tail, item.committed) {
                    (None, true) => (&mut self.pass, &mut self.positions),
                    (t, _) => {
                        let t =
                            t.get_or_insert_with(|| (self.pass.clone(), self.positions.clone()));
                        (&mut t.0, &mut t.1)
                    }
                };
                positions.note(i, &item, &stream.record_start, pass.topics());
                pass.add(&item.message)?;
            }
            match stream.end.clone() {
                Some(FileEnd::Closed) => self.done.push((file.clone(), len)),
                Some(FileEnd::Cut(at)) => {
                    let next = files.get(i + 1).map(PathBuf::as_path);
                    // `total` only counts for a refused cut
                    let policy = TruncatedLog::UseCompleteMessages;
                    truncation = judge_cut(file, stream.live.messages, at, next, policy, 0)?;
                    self.current = Some((file.clone(), stream.resume()));
                    break;
                }
                None => unreachable!("a stream ends closed, cut or with an error"),
            }
        }
        let (pass, mut positions) =
            tail.unwrap_or_else(|| (self.pass.clone(), self.positions.clone()));
        positions.files = lengths;
        let mut log = pass.finish(truncation)?;
        log.positions = Some(Arc::new(positions));
        self.last = ReadCount {
            bytes: bytes.load(Ordering::Relaxed),
            messages,
        };
        self.total.bytes += self.last.bytes;
        self.total.messages += self.last.messages;
        Ok(log)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frame::{CameraIntrinsics, DepthImage, LabelImage, RgbImage};
    use crate::log::tf::TransformStampedMsg;
    use crate::log::writer::ChunkCompression;
    use crate::log::{DepthEncoding, LogWriter, SyncOptions};
    use crate::robot::JointPositions;

    const T0: i64 = 1_700_000_000_000_000_000;

    /// A recording of `n` frames of 16×12 (colour, depth, labels, camera info, joints at 50 Hz,
    /// a static and a dynamic transform) in time order, in chunks of `chunk` bytes; its bytes.
    fn recording(dir: &Path, n: usize, compression: ChunkCompression, chunk: u64) -> Vec<u8> {
        let path = dir.join("whole.mcap");
        let topics = Topics::default();
        let mut w = LogWriter::create_with_chunk_size(&path, &topics, compression, chunk).unwrap();
        let (cw, ch) = (16usize, 12usize);
        let cam = CameraIntrinsics::centred(cw as u32, ch as u32, 12.0);
        let base = nalgebra::Isometry3::translation(0.0, -0.8, 0.0);
        let time = crate::log::header::Time::from_nanos(T0);
        let tf = TransformStampedMsg::new("world", "base_link", &base, time);
        w.write_tf(T0, vec![tf], true).unwrap();
        for step in 0..(n * 50 + 10) {
            let t = T0 + step as i64 * 20_000_000;
            let q = JointPositions::from_pairs([("a", 0.1), ("b", 0.2)]);
            w.write_joint_state(t, &q).unwrap();
            if step % 50 == 25 && step / 50 < n {
                let k = step / 50;
                let mut rgb = RgbImage::new(cw, ch);
                for (i, b) in rgb.data.iter_mut().enumerate() {
                    *b = (i * 7 + k * 13) as u8;
                }
                let mut depth = DepthImage::new(cw, ch);
                depth
                    .data
                    .iter_mut()
                    .for_each(|z| *z = 0.5 + 0.01 * k as f32);
                let mut labels = LabelImage::new(cw, ch);
                labels.data.iter_mut().for_each(|l| *l = (k % 3) as u8);
                w.write_camera_info(t, &cam, "c").unwrap();
                w.write_color(t, &rgb, "c").unwrap();
                w.write_labels(t, &labels, "c").unwrap();
                w.write_depth(t + 2_000_000, &depth, DepthEncoding::Millimetres16, "c")
                    .unwrap();
                let moved = TransformStampedMsg::new(
                    "world",
                    "tool",
                    &base,
                    crate::log::header::Time::from_nanos(t),
                );
                w.write_tf(t, vec![moved], false).unwrap();
            }
        }
        w.finish().unwrap();
        std::fs::read(&path).unwrap()
    }

    /// The log as text, without where its images are (only a growing read knows that) and
    /// its transforms (a map: compared apart).
    fn text(mut log: InspectionLog) -> String {
        log.positions = None;
        log.tf = Default::default();
        format!("{log:?}")
    }

    /// The frames of `plan`'s last `k` frames, as the follower's second pass reads them.
    fn frames(log: &InspectionLog, k: usize) -> Vec<crate::log::SyncedFrame> {
        let Ok(plan) = log.synchronise(&SyncOptions::default()) else {
            return Vec::new();
        };
        let from = plan.frames.len().saturating_sub(k);
        let tail = SyncPlan {
            frames: plan.frames[from..].to_vec(),
            dropped: Vec::new(),
        };
        log.frames(&tail).unwrap().map(|f| f.unwrap()).collect()
    }

    /// Grow the file `path` through `cuts` of `bytes`, one read each, and check every read
    /// against a read of the whole file as it is; the bytes of every read.
    fn follow(path: &Path, bytes: &[u8], cuts: &[usize]) -> Vec<u64> {
        let topics = Topics::default();
        let mut growing = GrowingLog::new(path, &topics);
        let mut read = Vec::new();
        for &cut in cuts {
            std::fs::write(path, &bytes[..cut]).unwrap();
            let want = InspectionLog::open_with(path, &topics, TruncatedLog::UseCompleteMessages);
            let got = growing.read();
            match (want, got) {
                (Ok(want), Ok(got)) => {
                    assert_eq!(frames(&want, 2), frames(&got, 2), "frames at {cut}");
                    assert!(got.positions.is_some());
                    assert!(want.tf == got.tf, "transforms at {cut}");
                    let (want, got) = (text(want), text(got));
                    assert!(want == got, "cut at byte {cut}:\n{want}\n{got}");
                }
                (Err(want), Err(got)) => {
                    assert_eq!(want.to_string(), got.to_string(), "cut at byte {cut}")
                }
                (want, got) => panic!(
                    "cut at byte {cut}: {:?} against {:?}",
                    want.err(),
                    got.err()
                ),
            }
            read.push(growing.last_read().bytes);
        }
        read
    }

    #[test]
    fn every_cut_of_a_growing_file_reads_as_the_whole_file_read_again() {
        let dir = tempfile::tempdir().unwrap();
        for (compression, chunk) in [
            (ChunkCompression::None, 2 << 10),
            (ChunkCompression::Zstd, 3 << 10),
            (ChunkCompression::Lz4, 1 << 10),
        ] {
            let bytes = recording(dir.path(), 5, compression, chunk);
            let path = dir.path().join("live.mcap");
            // every 97 bytes, every record boundary of the first kilobytes, and the end
            let mut cuts: Vec<usize> = (0..bytes.len()).step_by(97).collect();
            cuts.extend(0..40);
            cuts.extend(bytes.len() - 20..=bytes.len());
            cuts.sort();
            cuts.dedup();
            follow(&path, &bytes, &cuts);
        }
    }

    #[test]
    fn a_read_takes_the_new_bytes_and_the_record_the_file_ended_in() {
        let dir = tempfile::tempdir().unwrap();
        let chunk = 2 << 10;
        let bytes = recording(dir.path(), 8, ChunkCompression::None, chunk);
        let path = dir.path().join("live.mcap");
        let cuts: Vec<usize> = (1..=40).map(|k| bytes.len() * k / 40).collect();
        let read = follow(&path, &bytes, &cuts);
        // no record of this file is longer than a chunk holding one image plus its head
        let largest = mcap::Summary::read(&bytes)
            .unwrap()
            .unwrap()
            .chunk_indexes
            .iter()
            .map(|c| c.chunk_length)
            .max()
            .unwrap();
        let mut before = 0u64;
        for (k, (&cut, &n)) in cuts.iter().zip(&read).enumerate() {
            let new = cut as u64 - before;
            assert!(
                n <= new + largest,
                "read {k}: {n} bytes for {new} new bytes (largest record {largest})"
            );
            before = cut as u64;
        }
        let total: u64 = read.iter().sum();
        // a read from the start every time would have taken the sum of the lengths
        let again: u64 = cuts.iter().map(|&c| c as u64).sum();
        assert!(total >= bytes.len() as u64, "{total}");
        assert!(
            total <= bytes.len() as u64 + cuts.len() as u64 * largest,
            "{total} bytes over {} reads of a {}-byte file",
            cuts.len(),
            bytes.len()
        );
        eprintln!(
            "40 reads of a growing {}-byte file: {total} bytes read in all, {again} if each \
             read had started from the start",
            bytes.len()
        );
    }

    #[test]
    fn a_file_shorter_than_the_last_read_is_read_from_its_start() {
        let dir = tempfile::tempdir().unwrap();
        let bytes = recording(dir.path(), 4, ChunkCompression::Zstd, 2 << 10);
        let path = dir.path().join("live.mcap");
        let half = bytes.len() / 2;
        let read = follow(&path, &bytes, &[half, bytes.len(), half / 2, half]);
        assert!(read[2] <= half as u64 / 2 && read[2] > 0, "{read:?}");
    }
}
