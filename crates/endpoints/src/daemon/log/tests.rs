use super::rotate::{LogFile, Opener, RealFs, RotatingFile};
use super::*;
use shearguard_link::tlog::{TlogItem, TlogReader};
use shearguard_link::{MavHeader, MavMessage, dialect};
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

fn temp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("sg-log-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Record `k`: a HEARTBEAT framed as MAVLink 2 with `custom_mode = k`, timestamp `k` ms.
fn record(k: u32) -> Vec<u8> {
    let m = MavMessage::HEARTBEAT(dialect::HEARTBEAT_DATA {
        custom_mode: k,
        mavtype: dialect::MavType::MAV_TYPE_FIXED_WING,
        autopilot: dialect::MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
        base_mode: dialect::MavModeFlag::empty(),
        system_status: dialect::MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    });
    let mut frame = Vec::new();
    mavlink::write_v2_msg(
        &mut frame,
        MavHeader {
            system_id: 1,
            component_id: 1,
            sequence: (k % 256) as u8,
        },
        &m,
    )
    .unwrap();
    let mut r = (1_700_000_000_000_000u64 + u64::from(k) * 1000)
        .to_be_bytes()
        .to_vec();
    r.extend_from_slice(&frame);
    r
}

/// The `custom_mode`s of a `.tlog`, asserting every record is whole and valid.
fn read_all(p: &Path) -> Vec<u32> {
    let mut r = TlogReader::open(p).unwrap();
    let mut out = Vec::new();
    for item in r.by_ref() {
        match item.unwrap() {
            TlogItem::Record(rec) => match rec.frame.message {
                MavMessage::HEARTBEAT(h) => out.push(h.custom_mode),
                m => panic!("{m:?}"),
            },
            TlogItem::Bad(b) => panic!("{}: a bad record {b:?}", p.display()),
        }
    }
    out
}

fn limits(max_bytes: u64, max_files: u32, total_bytes: u64) -> LogLimits {
    LogLimits {
        max_bytes,
        max_files,
        total_bytes,
    }
}

/// The kept files, oldest first, the active one last.
fn files_of(f: &RotatingFile) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = f.rotated().map(|r| r.path.clone()).collect();
    v.push(f.path().to_path_buf());
    v
}

#[test]
fn rotates_by_size_and_count_oldest_first_each_file_whole() {
    let dir = temp_dir("rotate");
    let path = dir.join("flight.tlog");
    let rec_len = record(0).len() as u64;
    // 10 records per file, 4 files.
    let lim = limits(10 * rec_len, 4, 1 << 30);
    let mut f = RotatingFile::open(&path, lim, Box::new(RealFs)).unwrap();
    for k in 0..105 {
        f.write_record(&record(k)).unwrap();
    }
    f.flush().unwrap();
    let files = files_of(&f);
    assert_eq!(files.len(), 4, "{files:?}");
    // On disk: exactly these (the older ones deleted).
    let mut on_disk: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    on_disk.sort();
    let mut want = files.clone();
    want.sort();
    assert_eq!(on_disk, want);
    // The newest 35 records, in order, across the kept files; each file at most max_bytes.
    let mut all = Vec::new();
    for p in &files {
        assert!(std::fs::metadata(p).unwrap().len() <= lim.max_bytes);
        all.extend(read_all(p));
    }
    assert_eq!(all, (70..105).collect::<Vec<_>>());
    assert_eq!(f.counters.rotations, 10);
    assert_eq!(f.counters.files_deleted, 7);
    // Names: numbered, oldest lowest.
    assert_eq!(
        files[0].file_name().unwrap().to_str().unwrap(),
        "flight.000008.tlog"
    );
}

#[test]
fn the_total_cap_deletes_the_oldest() {
    let dir = temp_dir("total");
    let path = dir.join("t.tlog");
    let rec_len = record(0).len() as u64;
    let lim = limits(10 * rec_len, 100, 25 * rec_len);
    let mut f = RotatingFile::open(&path, lim, Box::new(RealFs)).unwrap();
    for k in 0..200 {
        f.write_record(&record(k)).unwrap();
        assert!(f.bytes() <= lim.total_bytes + rec_len, "{}", f.bytes());
    }
    f.flush().unwrap();
    assert!(f.bytes() <= lim.total_bytes);
    let all: Vec<u32> = files_of(&f).iter().flat_map(|p| read_all(p)).collect();
    assert_eq!(*all.last().unwrap(), 199);
    assert!(all.windows(2).all(|w| w[1] == w[0] + 1), "contiguous");
}

#[test]
fn a_restart_rotates_the_old_active_file_out_instead_of_truncating_it() {
    let dir = temp_dir("restart");
    let path = dir.join("d.tlog");
    let lim = LogLimits::default();
    {
        let mut f = RotatingFile::open(&path, lim, Box::new(RealFs)).unwrap();
        for k in 0..5 {
            f.write_record(&record(k)).unwrap();
        }
        f.flush().unwrap();
    }
    let mut f = RotatingFile::open(&path, lim, Box::new(RealFs)).unwrap();
    f.write_record(&record(5)).unwrap();
    f.flush().unwrap();
    assert_eq!(read_all(&dir.join("d.000001.tlog")), vec![0, 1, 2, 3, 4]);
    assert_eq!(read_all(&path), vec![5]);
    // A directory that does not exist yet is created.
    let deep = dir.join("a/b/c.tlog");
    RotatingFile::open(&deep, lim, Box::new(RealFs)).unwrap();
    assert!(deep.is_file());
}

/// A disk with `free` bytes: a write that does not fit writes what fits and fails with ENOSPC,
/// as a real full disk does.
#[derive(Clone)]
struct SmallDisk {
    free: Arc<AtomicU64>,
}

struct SmallFile {
    f: std::fs::File,
    free: Arc<AtomicU64>,
}

impl LogFile for SmallFile {
    fn write_all(&mut self, buf: &[u8]) -> io::Result<()> {
        let free = self.free.load(Ordering::SeqCst);
        let n = (buf.len() as u64).min(free) as usize;
        Write::write_all(&mut self.f, &buf[..n])?;
        self.free.fetch_sub(n as u64, Ordering::SeqCst);
        if n < buf.len() {
            return Err(io::Error::from_raw_os_error(28)); // ENOSPC
        }
        Ok(())
    }
    fn set_len(&mut self, len: u64) -> io::Result<()> {
        let before = self.f.metadata()?.len();
        self.f.set_len(len)?;
        self.free
            .fetch_add(before.saturating_sub(len), Ordering::SeqCst);
        Ok(())
    }
}

impl Opener for SmallDisk {
    fn create(&mut self, path: &Path) -> io::Result<Box<dyn LogFile>> {
        let f = std::fs::File::create(path)?;
        Ok(Box::new(SmallFile {
            f,
            free: self.free.clone(),
        }))
    }
}

fn wait_for(what: &str, mut ok: impl FnMut() -> bool) {
    let until = Instant::now() + Duration::from_secs(10);
    while !ok() {
        assert!(Instant::now() < until, "timed out waiting for {what}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn a_full_disk_stops_the_log_once_keeps_whole_records_and_resumes_when_space_returns() {
    let dir = temp_dir("enospc");
    let path = dir.join("full.tlog");
    let rec_len = record(0).len() as u64;
    // Room for 20.5 records.
    let free = Arc::new(AtomicU64::new(20 * rec_len + rec_len / 2));
    let disk = SmallDisk { free: free.clone() };
    let h = LogHandle::spawn_with("tlog", &path, LogLimits::default(), Box::new(disk)).unwrap();
    let mut events = Vec::new();
    for k in 0..200 {
        h.record(record(k));
        if k % 20 == 0 {
            h.request_flush();
            std::thread::sleep(Duration::from_millis(5));
        }
    }
    h.request_flush();
    wait_for("the stop", || {
        events.extend(h.take_events());
        !events.is_empty()
    });
    // The rest of the disk fills up (what the cut-back write gave back, too).
    free.store(0, Ordering::SeqCst);
    std::thread::sleep(Duration::from_millis(1500));
    for k in 200..300 {
        h.record(record(k));
    }
    std::thread::sleep(Duration::from_millis(1200));
    events.extend(h.take_events());
    assert_eq!(
        events,
        vec![LogEvent::Stopped {
            log: "tlog",
            short: "NO SPACE",
            reason: events
                .first()
                .map(|e| match e {
                    LogEvent::Stopped { reason, .. } => reason.clone(),
                    LogEvent::Resumed { .. } => String::new(),
                })
                .unwrap(),
        }],
        "said once, however many records fail"
    );
    let s = h.stats();
    assert!(!s.up && s.stops == 1 && s.dropped_down > 0, "{s:?}");
    // Every file on disk holds whole records only (the partial write was cut back).
    for e in std::fs::read_dir(&dir).unwrap() {
        read_all(&e.unwrap().path());
    }
    // Space returns: the log resumes by itself and says so once.
    free.store(1 << 30, Ordering::SeqCst);
    let mut k = 300;
    wait_for("the resume", || {
        h.record(record(k));
        k += 1;
        h.request_flush();
        events.extend(h.take_events());
        events.len() == 2
    });
    assert!(
        matches!(events[1], LogEvent::Resumed { log: "tlog", lost } if lost > 0),
        "{events:?}"
    );
    assert!(h.close(Duration::from_secs(5)));
    let s = h.stats();
    assert!(s.up && s.resumes == 1, "{s:?}");
    // Records written + dropped = records sent.
    assert_eq!(s.records + s.dropped_down + s.dropped_queue, u64::from(k));
    let mut kept = Vec::new();
    for e in std::fs::read_dir(&dir).unwrap() {
        kept.extend(read_all(&e.unwrap().path()));
    }
    assert_eq!(kept.len() as u64, s.records);
    assert!(
        kept.contains(&(k - 1)),
        "the last record after the resume is on disk"
    );
}

#[test]
fn a_deleted_directory_stops_the_log_and_it_resumes_in_a_new_one() {
    let dir = temp_dir("deleted");
    let path = dir.join("sub/d.tlog");
    let h = LogHandle::spawn("tlog", &path, LogLimits::default()).unwrap();
    for k in 0..10 {
        h.record(record(k));
    }
    h.request_flush();
    wait_for("the first records", || h.stats().records == 10);
    std::fs::remove_dir_all(dir.join("sub")).unwrap();
    let mut events = Vec::new();
    let mut k = 10;
    wait_for("stop and resume", || {
        h.record(record(k));
        k += 1;
        h.request_flush();
        std::thread::sleep(Duration::from_millis(30));
        events.extend(h.take_events());
        events.len() >= 2
    });
    assert!(
        matches!(
            &events[0],
            LogEvent::Stopped {
                short: "DIR GONE",
                ..
            }
        ),
        "{events:?}"
    );
    assert!(matches!(events[1], LogEvent::Resumed { .. }), "{events:?}");
    assert!(h.close(Duration::from_secs(5)));
    assert!(!read_all(&path).is_empty());
}

#[test]
fn bad_log_settings_are_refused_naming_the_field() {
    let file = Path::new("x.toml");
    let dir = temp_dir("cfg");
    let a_file = dir.join("plain");
    std::fs::write(&a_file, "x").unwrap();
    let cases: Vec<(RawLog, &str)> = vec![
        (
            RawLog {
                max_bytes: Some(0),
                ..RawLog::default()
            },
            "log.max_bytes",
        ),
        (
            RawLog {
                max_bytes: Some(-5),
                ..RawLog::default()
            },
            "log.max_bytes",
        ),
        (
            RawLog {
                max_bytes: Some(i64::MAX),
                ..RawLog::default()
            },
            "log.max_bytes",
        ),
        (
            RawLog {
                max_files: Some(0),
                ..RawLog::default()
            },
            "log.max_files",
        ),
        (
            RawLog {
                max_files: Some(10_000_000),
                ..RawLog::default()
            },
            "log.max_files",
        ),
        (
            RawLog {
                total_bytes: Some(0),
                ..RawLog::default()
            },
            "log.total_bytes",
        ),
        (
            RawLog {
                max_bytes: Some(1 << 20),
                total_bytes: Some(1 << 19),
                ..RawLog::default()
            },
            "log.total_bytes",
        ),
        (
            RawLog {
                text: Some(String::new()),
                ..RawLog::default()
            },
            "log.text",
        ),
        (
            RawLog {
                text: Some(dir.display().to_string()),
                ..RawLog::default()
            },
            "log.text",
        ),
        (
            RawLog {
                text: Some(a_file.join("d.log").display().to_string()),
                ..RawLog::default()
            },
            "log.text",
        ),
    ];
    for (raw, field) in cases {
        let e = LogConfig::from_raw(&raw, file).unwrap_err();
        assert_eq!(e.field(), Some(field), "{raw:?}: {e}");
        assert!(e.to_string().contains("x.toml"), "{e}");
    }
    // The defaults and a sensible setting pass.
    assert_eq!(
        LogConfig::from_raw(&RawLog::default(), file).unwrap(),
        LogConfig::default()
    );
    let ok = RawLog {
        max_bytes: Some(1 << 20),
        max_files: Some(5),
        total_bytes: Some(4 << 20),
        text: Some(dir.join("logs/daemon.log").display().to_string()),
    };
    assert_eq!(
        LogConfig::from_raw(&ok, file).unwrap().limits,
        limits(1 << 20, 5, 4 << 20)
    );
}
