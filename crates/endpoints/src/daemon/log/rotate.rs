//! A set of rotated log files: the active file `NAME.EXT` and, oldest first, `NAME.000001.EXT`,
//! `NAME.000002.EXT`, … (zero-padded so a directory listing is in age order). Plain blocking
//! `std::fs` I/O: it runs on the log's own thread ([`super::writer`]), never on the loop's.
//!
//! - **Records are whole.** The writer hands whole records (one `.tlog` record: timestamp and
//!   frame; one text-log line); a file is cut only between records, so each file is a valid
//!   `.tlog` (or text log) on its own.
//! - **Size and count.** A record that would take the active file past `max_bytes` first
//!   rotates it (renamed to the next number); then the oldest files are deleted while more than
//!   `max_files` files or more than `total_bytes` bytes are kept (the active one counts).
//! - **Nothing already written is lost.** A start that finds an active file from an earlier run
//!   rotates it out instead of truncating it.
//! - **Failures keep whole records.** Records are buffered and written together; a write that
//!   fails part-way (a full disk) truncates the file back to its last whole record, so a full
//!   disk never leaves a cut record behind.
//!
//! Hand-written: log crates rotate by time or cut at byte counts; none rotates on record
//! boundaries, keeps a size-and-count-and-total budget and rolls back a partial write.

use super::LogLimits;
use std::collections::VecDeque;
use std::fs::{File, OpenOptions};
use std::io::{self, Write};
use std::path::{Path, PathBuf};

/// Buffered bytes written out at once (or at each flush).
pub const BUFFER_BYTES: usize = 64 * 1024;

/// A log file as [`RotatingFile`] uses it (a [`File`], or a test's stand-in).
pub trait LogFile: Send {
    /// Write all of `buf` (or fail, having written a prefix).
    fn write_all(&mut self, buf: &[u8]) -> io::Result<()>;
    /// Cut the file to `len` bytes.
    fn set_len(&mut self, len: u64) -> io::Result<()>;
}

impl LogFile for File {
    fn write_all(&mut self, buf: &[u8]) -> io::Result<()> {
        Write::write_all(self, buf)
    }
    fn set_len(&mut self, len: u64) -> io::Result<()> {
        File::set_len(self, len)
    }
}

/// How files are created (a test puts a full disk behind it).
pub trait Opener: Send {
    /// Create `path` (truncated: it is new or empty) for appending.
    ///
    /// # Errors
    /// The file system's.
    fn create(&mut self, path: &Path) -> io::Result<Box<dyn LogFile>>;
}

/// The real file system.
#[derive(Debug, Default, Clone, Copy)]
pub struct RealFs;

impl Opener for RealFs {
    fn create(&mut self, path: &Path) -> io::Result<Box<dyn LogFile>> {
        let f = OpenOptions::new()
            .create(true)
            .write(true)
            .truncate(true)
            .open(path)?;
        Ok(Box::new(f))
    }
}

/// A rotated file on disk.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Rotated {
    /// Its number (larger is newer).
    pub seq: u64,
    /// Its path.
    pub path: PathBuf,
    /// Its size, bytes.
    pub bytes: u64,
}

/// Counters of a [`RotatingFile`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct RotateCounters {
    /// Rotations (the active file renamed to a number).
    pub rotations: u64,
    /// Old files deleted to keep the limits.
    pub files_deleted: u64,
    /// Records written out.
    pub records: u64,
    /// Bytes written out.
    pub bytes: u64,
    /// Records discarded: buffered when a write failed, or when the set was closed or opened
    /// again.
    pub lost: u64,
}

/// The active file and its rotated predecessors (see the module docs).
pub struct RotatingFile {
    path: PathBuf,
    stem: String,
    ext: String,
    limits: LogLimits,
    opener: Box<dyn Opener>,
    file: Option<Box<dyn LogFile>>,
    /// Bytes of the active file on disk (whole records).
    on_disk: u64,
    buf: Vec<u8>,
    buf_records: u64,
    rotated: VecDeque<Rotated>,
    /// Bytes of the rotated files.
    rotated_bytes: u64,
    next_seq: u64,
    /// Counters.
    pub counters: RotateCounters,
}

impl std::fmt::Debug for RotatingFile {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RotatingFile")
            .field("path", &self.path)
            .field("on_disk", &self.on_disk)
            .field("rotated", &self.rotated.len())
            .finish_non_exhaustive()
    }
}

/// `(stem, ext)` of `flight.tlog` → `("flight", ".tlog")`; no extension → `""`.
fn split_name(path: &Path) -> (String, String) {
    let name = path
        .file_name()
        .map_or_else(|| "log".into(), |n| n.to_string_lossy().into_owned());
    match name.rfind('.') {
        Some(i) if i > 0 => (name[..i].to_string(), name[i..].to_string()),
        _ => (name, String::new()),
    }
}

impl RotatingFile {
    /// Open the set whose active file is `path` (its directory created if missing): the rotated
    /// files found are taken over, an active file left by an earlier run is rotated out, the
    /// limits applied.
    ///
    /// # Errors
    /// The file system's (the directory cannot be made or read, the file cannot be created).
    pub fn open(path: &Path, limits: LogLimits, opener: Box<dyn Opener>) -> io::Result<Self> {
        let (stem, ext) = split_name(path);
        let mut r = Self {
            path: path.to_path_buf(),
            stem,
            ext,
            limits,
            opener,
            file: None,
            on_disk: 0,
            buf: Vec::with_capacity(BUFFER_BYTES),
            buf_records: 0,
            rotated: VecDeque::new(),
            rotated_bytes: 0,
            next_seq: 1,
            counters: RotateCounters::default(),
        };
        r.reopen()?;
        Ok(r)
    }

    /// The directory.
    pub fn dir(&self) -> PathBuf {
        match self.path.parent() {
            Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
            _ => PathBuf::from("."),
        }
    }

    /// The active file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The rotated files kept, oldest first.
    pub fn rotated(&self) -> impl Iterator<Item = &Rotated> {
        self.rotated.iter()
    }

    /// Files kept (the active one included).
    pub fn files(&self) -> u64 {
        self.rotated.len() as u64 + u64::from(self.file.is_some())
    }

    /// Bytes kept on disk (and buffered).
    pub fn bytes(&self) -> u64 {
        self.rotated_bytes + self.on_disk + self.buf.len() as u64
    }

    /// Whether the active file is open.
    pub fn is_open(&self) -> bool {
        self.file.is_some()
    }

    /// The path of rotated file `seq`.
    pub fn rotated_path(&self, seq: u64) -> PathBuf {
        self.dir()
            .join(format!("{}.{seq:06}{}", self.stem, self.ext))
    }

    /// (Re)open: the directory made if missing, the rotated files listed again, an active file
    /// already there rotated out, a new active file created, the limits applied. Buffered
    /// records are dropped (the caller counts them).
    ///
    /// # Errors
    /// The file system's.
    pub fn reopen(&mut self) -> io::Result<()> {
        self.close();
        self.on_disk = 0;
        let dir = self.dir();
        std::fs::create_dir_all(&dir)?;
        self.rotated.clear();
        let prefix = format!("{}.", self.stem);
        for e in std::fs::read_dir(&dir)? {
            let Ok(e) = e else { continue };
            let name = e.file_name().to_string_lossy().into_owned();
            let Some(mid) = name
                .strip_prefix(&prefix)
                .and_then(|r| r.strip_suffix(&self.ext))
            else {
                continue;
            };
            if mid.is_empty() || !mid.bytes().all(|b| b.is_ascii_digit()) {
                continue;
            }
            let Ok(seq) = mid.parse::<u64>() else {
                continue;
            };
            let bytes = e.metadata().map_or(0, |m| m.len());
            self.rotated.push_back(Rotated {
                seq,
                path: e.path(),
                bytes,
            });
        }
        self.rotated.make_contiguous().sort_by_key(|r| r.seq);
        self.rotated_bytes = self.rotated.iter().map(|r| r.bytes).sum();
        self.next_seq = self.rotated.back().map_or(1, |r| r.seq + 1);
        match std::fs::metadata(&self.path) {
            Ok(m) if m.is_dir() => {
                return Err(io::Error::new(
                    io::ErrorKind::IsADirectory,
                    format!("{} is a directory", self.path.display()),
                ));
            }
            Ok(m) if m.len() > 0 => self.rename_active(m.len())?,
            _ => {}
        }
        self.file = Some(self.opener.create(&self.path)?);
        self.enforce();
        Ok(())
    }

    fn rename_active(&mut self, bytes: u64) -> io::Result<()> {
        let seq = self.next_seq;
        let to = self.rotated_path(seq);
        std::fs::rename(&self.path, &to)?;
        self.next_seq += 1;
        self.rotated_bytes += bytes;
        self.rotated.push_back(Rotated {
            seq,
            path: to,
            bytes,
        });
        self.counters.rotations += 1;
        Ok(())
    }

    /// New limits (a reload): applied at once.
    pub fn set_limits(&mut self, limits: LogLimits) {
        self.limits = limits;
        self.enforce();
    }

    /// Delete the oldest rotated files while the count or the total is over its limit.
    fn enforce(&mut self) {
        let active = self.on_disk + self.buf.len() as u64;
        while let Some(old) = self.rotated.front() {
            let files = self.rotated.len() as u64 + 1;
            let total = self.rotated_bytes + active;
            if files <= u64::from(self.limits.max_files) && total <= self.limits.total_bytes {
                break;
            }
            // A file already gone (deleted by hand) is as good as deleted.
            match std::fs::remove_file(&old.path) {
                Ok(()) => self.counters.files_deleted += 1,
                Err(e) if e.kind() == io::ErrorKind::NotFound => {}
                Err(_) => break,
            }
            self.rotated_bytes -= old.bytes;
            self.rotated.pop_front();
        }
    }

    /// Add one whole record: rotates first if it would take the active file past `max_bytes`.
    ///
    /// # Errors
    /// The file system's (the set is then closed: [`Self::reopen`] to go on).
    pub fn write_record(&mut self, record: &[u8]) -> io::Result<()> {
        if self.file.is_none() {
            return Err(io::Error::other("log closed"));
        }
        let active = self.on_disk + self.buf.len() as u64;
        if active > 0 && active + record.len() as u64 > self.limits.max_bytes {
            self.rotate()?;
        }
        self.buf.extend_from_slice(record);
        self.buf_records += 1;
        if self.rotated_bytes + self.on_disk + self.buf.len() as u64 > self.limits.total_bytes {
            self.enforce();
        }
        if self.buf.len() >= BUFFER_BYTES {
            self.flush()?;
        }
        Ok(())
    }

    /// Rotate now: flush, rename the active file to the next number, start a new one, apply
    /// the limits.
    ///
    /// # Errors
    /// The file system's (the set is then closed).
    pub fn rotate(&mut self) -> io::Result<()> {
        self.flush()?;
        self.file = None;
        let bytes = self.on_disk;
        self.on_disk = 0;
        let r = self
            .rename_active(bytes)
            .and_then(|()| self.opener.create(&self.path));
        match r {
            Ok(f) => {
                self.file = Some(f);
                self.enforce();
                Ok(())
            }
            Err(e) => Err(e),
        }
    }

    /// Write the buffered records out. On a failure the file is cut back to its last whole
    /// record and the set closed.
    ///
    /// # Errors
    /// The file system's; also `NotFound` when the active file was deleted under us (a deleted
    /// directory: the data would go to an unlinked inode).
    pub fn flush(&mut self) -> io::Result<()> {
        let Some(f) = self.file.as_mut() else {
            return Err(io::Error::other("log closed"));
        };
        if self.buf.is_empty() {
            return Ok(());
        }
        match f.write_all(&self.buf) {
            Ok(()) => {
                self.on_disk += self.buf.len() as u64;
                self.counters.bytes += self.buf.len() as u64;
                self.counters.records += self.buf_records;
                self.buf.clear();
                self.buf_records = 0;
                Ok(())
            }
            Err(e) => {
                let _ = f.set_len(self.on_disk);
                self.close();
                Err(e)
            }
        }
    }

    /// Close the active file, discarding (and counting) what is buffered.
    pub fn close(&mut self) {
        self.file = None;
        self.counters.lost += self.buf_records;
        self.buf.clear();
        self.buf_records = 0;
    }

    /// Records buffered (not yet written out).
    pub fn buffered_records(&self) -> u64 {
        self.buf_records
    }

    /// Whether the active file is still where it should be (not deleted, not moved away).
    pub fn active_present(&self) -> bool {
        self.path.is_file()
    }
}
