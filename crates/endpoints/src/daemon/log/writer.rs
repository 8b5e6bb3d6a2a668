//! The log's own thread: records come in on a bounded queue ([`LogHandle::record`] never
//! blocks: a full queue drops the record and counts it), a [`RotatingFile`] writes them.
//!
//! When the file system fails (a full disk, a read-only or deleted directory) the log goes
//! **down**: one [`LogEvent::Stopped`] is queued for the service loop (which says it once on
//! STATUSTEXT and in the journal), records are dropped and counted, and every
//! [`RETRY_PERIOD`] the set is opened again; the first records written out after that make it
//! **up** again ([`LogEvent::Resumed`], with the number lost meanwhile).

use super::LogLimits;
use super::rotate::{Opener, RealFs, RotatingFile};
use std::collections::VecDeque;
use std::io;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, SyncSender, TrySendError};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Records queued for the log thread before new ones are dropped.
pub const QUEUE_RECORDS: usize = 16_384;
/// How often a log that is down is tried again (and a log that is up flushed), s.
pub const RETRY_PERIOD: Duration = Duration::from_secs(1);

/// A change of a log's state, for the service loop to say.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LogEvent {
    /// The log stopped writing.
    Stopped {
        /// Which log (`tlog`, `text`).
        log: &'static str,
        /// Why, short (for a STATUSTEXT): `NO SPACE`, `READ-ONLY`, `DIR GONE`, …
        short: &'static str,
        /// Why, in full (the error).
        reason: String,
    },
    /// It writes again.
    Resumed {
        /// Which log.
        log: &'static str,
        /// Records dropped while it was down.
        lost: u64,
    },
}

/// Counters and state of one log.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct LogStats {
    /// Records written out.
    pub records: u64,
    /// Bytes written out.
    pub bytes: u64,
    /// Records dropped because the queue was full.
    pub dropped_queue: u64,
    /// Records dropped while the log was down.
    pub dropped_down: u64,
    /// Rotations.
    pub rotations: u64,
    /// Old files deleted to keep the limits.
    pub files_deleted: u64,
    /// Times the log went down.
    pub stops: u64,
    /// Times it came back.
    pub resumes: u64,
    /// Bytes on disk (all the set's files) at the last update.
    pub bytes_on_disk: u64,
    /// Files on disk at the last update.
    pub files_on_disk: u64,
    /// Whether it is writing.
    pub up: bool,
}

#[derive(Debug, Default)]
struct Shared {
    records: AtomicU64,
    bytes: AtomicU64,
    dropped_queue: AtomicU64,
    dropped_down: AtomicU64,
    rotations: AtomicU64,
    files_deleted: AtomicU64,
    stops: AtomicU64,
    resumes: AtomicU64,
    bytes_on_disk: AtomicU64,
    files_on_disk: AtomicU64,
    up: AtomicBool,
    events: Mutex<VecDeque<LogEvent>>,
}

enum Msg {
    Record(Vec<u8>),
    Flush,
    Limits(LogLimits),
    Stop,
}

/// A log written on its own thread (see the module docs).
#[derive(Debug)]
pub struct LogHandle {
    name: &'static str,
    path: PathBuf,
    tx: SyncSender<Msg>,
    shared: Arc<Shared>,
    thread: Mutex<Option<std::thread::JoinHandle<()>>>,
}

/// The short reason of an I/O error, for a STATUSTEXT.
pub fn short_reason(e: &io::Error) -> &'static str {
    match e.kind() {
        io::ErrorKind::StorageFull | io::ErrorKind::QuotaExceeded => "NO SPACE",
        io::ErrorKind::ReadOnlyFilesystem => "READ-ONLY",
        io::ErrorKind::PermissionDenied => "NO PERMISSION",
        io::ErrorKind::NotFound => "DIR GONE",
        io::ErrorKind::IsADirectory | io::ErrorKind::NotADirectory => "BAD PATH",
        _ => "I/O ERROR",
    }
}

impl LogHandle {
    /// Start the log `name` whose active file is `path` on the real file system.
    ///
    /// # Errors
    /// Only when the thread cannot be started; a file system failure starts the log down.
    pub fn spawn(name: &'static str, path: &Path, limits: LogLimits) -> io::Result<Arc<Self>> {
        Self::spawn_with(name, path, limits, Box::new(RealFs))
    }

    /// [`Self::spawn`] with files created by `opener` (tests: a full disk).
    ///
    /// # Errors
    /// Only when the thread cannot be started.
    pub fn spawn_with(
        name: &'static str,
        path: &Path,
        limits: LogLimits,
        opener: Box<dyn Opener>,
    ) -> io::Result<Arc<Self>> {
        let (tx, rx) = std::sync::mpsc::sync_channel(QUEUE_RECORDS);
        let shared = Arc::new(Shared::default());
        let s = shared.clone();
        let p = path.to_path_buf();
        let thread = std::thread::Builder::new()
            .name(format!("log-{name}"))
            .spawn(move || run(name, &p, limits, opener, &rx, &s))?;
        Ok(Arc::new(Self {
            name,
            path: path.to_path_buf(),
            tx,
            shared,
            thread: Mutex::new(Some(thread)),
        }))
    }

    /// Which log.
    pub fn name(&self) -> &'static str {
        self.name
    }

    /// The active file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Queue one whole record (never blocks; a full queue drops it and counts it).
    pub fn record(&self, bytes: Vec<u8>) {
        match self.tx.try_send(Msg::Record(bytes)) {
            Ok(()) => {}
            Err(TrySendError::Full(_) | TrySendError::Disconnected(_)) => {
                self.shared.dropped_queue.fetch_add(1, Ordering::Relaxed);
            }
        }
    }

    /// Ask for a flush (never blocks).
    pub fn request_flush(&self) {
        let _ = self.tx.try_send(Msg::Flush);
    }

    /// New limits (a reload; never blocks).
    pub fn set_limits(&self, limits: LogLimits) {
        let _ = self.tx.try_send(Msg::Limits(limits));
    }

    /// The state changes since the last call.
    pub fn take_events(&self) -> Vec<LogEvent> {
        let mut q = self
            .shared
            .events
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        q.drain(..).collect()
    }

    /// The counters now.
    pub fn stats(&self) -> LogStats {
        let g = |a: &AtomicU64| a.load(Ordering::Relaxed);
        let s = &self.shared;
        LogStats {
            records: g(&s.records),
            bytes: g(&s.bytes),
            dropped_queue: g(&s.dropped_queue),
            dropped_down: g(&s.dropped_down),
            rotations: g(&s.rotations),
            files_deleted: g(&s.files_deleted),
            stops: g(&s.stops),
            resumes: g(&s.resumes),
            bytes_on_disk: g(&s.bytes_on_disk),
            files_on_disk: g(&s.files_on_disk),
            up: s.up.load(Ordering::Relaxed),
        }
    }

    /// Flush and end the thread, waiting at most `wait` for it (a hung file system must not
    /// hang the shutdown). Returns whether it ended.
    pub fn close(&self, wait: Duration) -> bool {
        // A blocking send: the stop must not be lost behind a full queue (bounded by `wait`
        // below only when the thread itself is stuck).
        let tx = self.tx.clone();
        let _ = std::thread::Builder::new()
            .name("log-stop".into())
            .spawn(move || {
                let _ = tx.send(Msg::Stop);
            });
        let Some(t) = self
            .thread
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .take()
        else {
            return true;
        };
        let until = Instant::now() + wait;
        while !t.is_finished() && Instant::now() < until {
            std::thread::sleep(Duration::from_millis(2));
        }
        if t.is_finished() {
            let _ = t.join();
            true
        } else {
            false
        }
    }
}

impl shearguard_link::transport::TlogSink for LogHandle {
    fn record(&self, timestamp_us: u64, frame: &[u8]) {
        let mut r = Vec::with_capacity(8 + frame.len());
        r.extend_from_slice(&timestamp_us.to_be_bytes());
        r.extend_from_slice(frame);
        LogHandle::record(self, r);
    }

    fn flush(&self) {
        self.request_flush();
    }
}

struct State<'a> {
    name: &'static str,
    shared: &'a Shared,
    file: Option<RotatingFile>,
    path: PathBuf,
    limits: LogLimits,
    opener: Option<Box<dyn Opener>>,
    /// Whether the log is down (its stop said, once per outage).
    down: bool,
    /// Records lost in this outage.
    lost: u64,
    last_counters: super::rotate::RotateCounters,
}

impl State<'_> {
    fn event(&self, e: LogEvent) {
        self.shared
            .events
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .push_back(e);
    }

    fn writable(&self) -> bool {
        self.file.as_ref().is_some_and(RotatingFile::is_open)
    }

    /// A failure: the set closed; down (said once per outage).
    fn fail(&mut self, e: &io::Error) {
        if let Some(f) = self.file.as_mut() {
            f.close();
        }
        if !self.down {
            self.down = true;
            self.shared.stops.fetch_add(1, Ordering::Relaxed);
            self.shared.up.store(false, Ordering::Relaxed);
            self.event(LogEvent::Stopped {
                log: self.name,
                short: short_reason(e),
                reason: format!("{}: {e}", self.path.display()),
            });
        }
        self.sync();
    }

    /// Records written out after an outage: up.
    fn up_again(&mut self) {
        if self.down {
            self.down = false;
            self.shared.resumes.fetch_add(1, Ordering::Relaxed);
            self.shared.up.store(true, Ordering::Relaxed);
            self.event(LogEvent::Resumed {
                log: self.name,
                lost: self.lost,
            });
            self.lost = 0;
        }
    }

    /// A record dropped while down.
    fn drop_record(&mut self) {
        self.lost += 1;
        self.shared.dropped_down.fetch_add(1, Ordering::Relaxed);
    }

    fn sync(&mut self) {
        let Some(f) = &self.file else { return };
        let c = f.counters;
        let l = self.last_counters;
        let s = self.shared;
        s.records
            .fetch_add(c.records - l.records, Ordering::Relaxed);
        s.bytes.fetch_add(c.bytes - l.bytes, Ordering::Relaxed);
        s.rotations
            .fetch_add(c.rotations - l.rotations, Ordering::Relaxed);
        s.files_deleted
            .fetch_add(c.files_deleted - l.files_deleted, Ordering::Relaxed);
        s.dropped_down.fetch_add(c.lost - l.lost, Ordering::Relaxed);
        self.lost += c.lost - l.lost;
        s.bytes_on_disk.store(f.bytes(), Ordering::Relaxed);
        s.files_on_disk.store(f.files(), Ordering::Relaxed);
        self.last_counters = c;
    }

    fn open(&mut self) {
        let r = match self.file.as_mut() {
            Some(f) => f.reopen(),
            None => {
                let opener = self
                    .opener
                    .take()
                    .expect("the opener is kept until the first open");
                RotatingFile::open(&self.path, self.limits, opener).map(|f| {
                    self.last_counters = f.counters;
                    self.file = Some(f);
                })
            }
        };
        match r {
            Ok(()) => self.sync(),
            Err(e) => {
                if self.file.is_none() {
                    // The first open failed before the set existed: keep trying with the
                    // real file system (the opener was consumed).
                    self.opener = Some(Box::new(RealFs));
                }
                self.fail(&e);
            }
        }
    }

    fn write(&mut self, r: &[u8]) {
        if !self.writable() {
            self.drop_record();
            return;
        }
        let res = self.file.as_mut().map_or(Ok(()), |f| f.write_record(r));
        match res {
            Err(e) => {
                self.drop_record();
                self.fail(&e);
            }
            // Opened again after an outage: prove it with a write-out.
            Ok(()) if self.down => self.flush(),
            Ok(()) => {}
        }
    }

    fn flush(&mut self) {
        if !self.writable() {
            return;
        }
        let present = self.file.as_ref().is_some_and(RotatingFile::active_present);
        let r = if present {
            self.file.as_mut().map_or(Ok(()), RotatingFile::flush)
        } else {
            // The directory (or the file) was deleted: the data would go to an unlinked file.
            Err(io::Error::new(
                io::ErrorKind::NotFound,
                "the log file or its directory was deleted",
            ))
        };
        match r {
            Ok(()) => {
                let wrote = self
                    .file
                    .as_ref()
                    .is_some_and(|f| f.counters.records > self.last_counters.records);
                self.sync();
                if wrote {
                    self.up_again();
                }
            }
            Err(e) => self.fail(&e),
        }
    }
}

fn run(
    name: &'static str,
    path: &Path,
    limits: LogLimits,
    opener: Box<dyn Opener>,
    rx: &Receiver<Msg>,
    shared: &Shared,
) {
    let mut st = State {
        name,
        shared,
        file: None,
        path: path.to_path_buf(),
        limits,
        opener: Some(opener),
        down: false,
        lost: 0,
        last_counters: super::rotate::RotateCounters::default(),
    };
    st.open();
    if !st.down {
        shared.up.store(true, Ordering::Relaxed);
    }
    let mut last_tick = Instant::now();
    loop {
        match rx.recv_timeout(RETRY_PERIOD) {
            Ok(Msg::Record(r)) => st.write(&r),
            Ok(Msg::Flush) => st.flush(),
            Ok(Msg::Limits(l)) => {
                st.limits = l;
                if let Some(f) = st.file.as_mut() {
                    f.set_limits(l);
                }
                st.sync();
            }
            Ok(Msg::Stop) | Err(RecvTimeoutError::Disconnected) => {
                st.flush();
                return;
            }
            Err(RecvTimeoutError::Timeout) => {}
        }
        if last_tick.elapsed() >= RETRY_PERIOD {
            last_tick = Instant::now();
            if !st.writable() {
                // Down: try again (it is up once records are written out).
                st.open();
            } else {
                st.flush();
            }
        }
    }
}
