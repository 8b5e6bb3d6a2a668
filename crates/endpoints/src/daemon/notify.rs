//! The systemd notification protocol (`sd_notify(3)`), hand-written: one datagram per
//! notification on the Unix socket named by `$NOTIFY_SOCKET` (a path, or `@name` for the
//! abstract namespace), carrying newline-separated `KEY=VALUE` assignments (`READY=1`,
//! `WATCHDOG=1`, `STOPPING=1`, `STATUS=…`).
//!
//! Outside systemd (`$NOTIFY_SOCKET` unset) every call does nothing, so the same binary runs
//! from a shell. The watchdog is enabled when `$WATCHDOG_USEC` is set (and `$WATCHDOG_PID`, if
//! set, is this process); the service pings at half that interval, and only while its loop is
//! healthy (`service`).
//!
//! Sending never blocks the caller: the socket is non-blocking, and a failed send (systemd
//! gone, queue full) is counted and otherwise ignored — a notification is advice to the
//! supervisor, never a reason to stop guiding.

use std::io;
use std::os::unix::net::{SocketAddr, UnixDatagram};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

/// Where notifications go.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum NotifyTarget {
    /// A socket path.
    Path(PathBuf),
    /// An abstract-namespace name (`@name` in `$NOTIFY_SOCKET`, without the `@`).
    Abstract(Vec<u8>),
}

impl NotifyTarget {
    /// Parse a `$NOTIFY_SOCKET` value (`None` for an empty or unusable value).
    pub fn parse(s: &str) -> Option<Self> {
        if let Some(name) = s.strip_prefix('@') {
            (!name.is_empty()).then(|| Self::Abstract(name.as_bytes().to_vec()))
        } else if s.starts_with('/') {
            Some(Self::Path(PathBuf::from(s)))
        } else {
            None
        }
    }
}

/// The watchdog interval systemd asks for: `$WATCHDOG_USEC` in µs, when `$WATCHDOG_PID` is
/// unset or names `my_pid` (`None` when disabled, unparsable or zero).
pub fn watchdog_interval(usec: Option<&str>, pid: Option<&str>, my_pid: u32) -> Option<Duration> {
    if let Some(p) = pid
        && p.trim().parse::<u32>().ok() != Some(my_pid)
    {
        return None;
    }
    let us = usec?.trim().parse::<u64>().ok().filter(|&u| u > 0)?;
    Some(Duration::from_micros(us))
}

/// A systemd notifier (a no-op outside systemd).
#[derive(Debug)]
pub struct Notifier {
    target: Option<(UnixDatagram, NotifyTarget)>,
    watchdog: Option<Duration>,
    sent: AtomicU64,
    failed: AtomicU64,
}

impl Notifier {
    /// A notifier that does nothing (not under systemd).
    pub fn disabled() -> Self {
        Self {
            target: None,
            watchdog: None,
            sent: AtomicU64::new(0),
            failed: AtomicU64::new(0),
        }
    }

    /// From the environment: `$NOTIFY_SOCKET`, `$WATCHDOG_USEC`, `$WATCHDOG_PID`. The
    /// variables are left in place (removing them would need `unsafe` env mutation while
    /// threads may run); child processes are not started by the daemon.
    pub fn from_env() -> Self {
        let var = |k: &str| std::env::var(k).ok();
        let target = var("NOTIFY_SOCKET").and_then(|s| NotifyTarget::parse(&s));
        let watchdog = watchdog_interval(
            var("WATCHDOG_USEC").as_deref(),
            var("WATCHDOG_PID").as_deref(),
            std::process::id(),
        );
        Self::new(target, watchdog)
    }

    /// A notifier sending to `target` (if any), with systemd's watchdog interval (if any). A
    /// socket that cannot be created leaves it disabled.
    pub fn new(target: Option<NotifyTarget>, watchdog: Option<Duration>) -> Self {
        let target = target.and_then(|t| {
            let s = UnixDatagram::unbound().ok()?;
            s.set_nonblocking(true).ok()?;
            Some((s, t))
        });
        Self {
            target,
            watchdog,
            ..Self::disabled()
        }
    }

    /// A notifier sending to the socket at `path` (tests, tools).
    pub fn to_path(path: &Path, watchdog: Option<Duration>) -> Self {
        Self::new(Some(NotifyTarget::Path(path.to_path_buf())), watchdog)
    }

    /// Whether notifications go anywhere.
    pub fn enabled(&self) -> bool {
        self.target.is_some()
    }

    /// systemd's watchdog interval (`WatchdogSec`), if enabled.
    pub fn watchdog_interval(&self) -> Option<Duration> {
        self.watchdog
    }

    /// How often to ping: half the watchdog interval (`sd_watchdog_enabled(3)`'s advice).
    pub fn ping_interval(&self) -> Option<Duration> {
        self.watchdog.map(|d| d / 2)
    }

    /// Notifications sent and failed.
    pub fn counts(&self) -> (u64, u64) {
        (
            self.sent.load(Ordering::Relaxed),
            self.failed.load(Ordering::Relaxed),
        )
    }

    /// Send raw assignments (`"READY=1\nSTATUS=…"`).
    ///
    /// # Errors
    /// The socket error (also counted); `Ok` when disabled.
    pub fn send(&self, state: &str) -> io::Result<()> {
        let Some((sock, target)) = &self.target else {
            return Ok(());
        };
        let r = match target {
            NotifyTarget::Path(p) => sock.send_to(state.as_bytes(), p).map(|_| ()),
            NotifyTarget::Abstract(name) => abstract_addr(name)
                .and_then(|a| sock.send_to_addr(state.as_bytes(), &a))
                .map(|_| ()),
        };
        match &r {
            Ok(()) => self.sent.fetch_add(1, Ordering::Relaxed),
            Err(_) => self.failed.fetch_add(1, Ordering::Relaxed),
        };
        r
    }

    /// `READY=1` with a status line.
    pub fn ready(&self, status: &str) {
        let _ = self.send(&format!("READY=1\nSTATUS={}", one_line(status)));
    }

    /// `WATCHDOG=1`.
    pub fn watchdog(&self) {
        let _ = self.send("WATCHDOG=1");
    }

    /// `STOPPING=1` with a status line.
    pub fn stopping(&self, status: &str) {
        let _ = self.send(&format!("STOPPING=1\nSTATUS={}", one_line(status)));
    }

    /// `STATUS=…` (one line).
    pub fn status(&self, status: &str) {
        let _ = self.send(&format!("STATUS={}", one_line(status)));
    }
}

#[cfg(target_os = "linux")]
fn abstract_addr(name: &[u8]) -> io::Result<SocketAddr> {
    use std::os::linux::net::SocketAddrExt;
    SocketAddr::from_abstract_name(name)
}

#[cfg(not(target_os = "linux"))]
fn abstract_addr(_name: &[u8]) -> io::Result<SocketAddr> {
    Err(io::Error::new(
        io::ErrorKind::Unsupported,
        "abstract notify sockets exist on Linux only",
    ))
}

/// A status text as one line (systemd's STATUS= ends at the newline).
fn one_line(s: &str) -> String {
    s.chars()
        .map(|c| if c == '\n' || c == '\r' { ' ' } else { c })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_the_environment_like_libsystemd() {
        assert_eq!(
            NotifyTarget::parse("/run/systemd/notify"),
            Some(NotifyTarget::Path("/run/systemd/notify".into()))
        );
        assert_eq!(
            NotifyTarget::parse("@sd-notify"),
            Some(NotifyTarget::Abstract(b"sd-notify".to_vec()))
        );
        assert_eq!(NotifyTarget::parse(""), None);
        assert_eq!(NotifyTarget::parse("@"), None);
        assert_eq!(NotifyTarget::parse("relative/path"), None);
        let s = Duration::from_secs;
        assert_eq!(watchdog_interval(Some("5000000"), None, 7), Some(s(5)));
        assert_eq!(watchdog_interval(Some("5000000"), Some("7"), 7), Some(s(5)));
        assert_eq!(watchdog_interval(Some("5000000"), Some("8"), 7), None);
        assert_eq!(watchdog_interval(Some("0"), None, 7), None);
        assert_eq!(watchdog_interval(Some("x"), None, 7), None);
        assert_eq!(watchdog_interval(None, None, 7), None);
    }

    #[test]
    fn sends_datagrams_to_a_path_and_abstract_socket() {
        let dir = std::env::temp_dir().join(format!("sg-notify-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("notify.sock");
        let server = UnixDatagram::bind(&path).unwrap();
        let n = Notifier::to_path(&path, Some(Duration::from_secs(4)));
        assert!(n.enabled());
        assert_eq!(n.ping_interval(), Some(Duration::from_secs(2)));
        n.ready("link up\nsecond line");
        n.watchdog();
        n.stopping("bye");
        let mut buf = [0u8; 256];
        let mut got = Vec::new();
        for _ in 0..3 {
            let k = server.recv(&mut buf).unwrap();
            got.push(String::from_utf8(buf[..k].to_vec()).unwrap());
        }
        assert_eq!(
            got,
            [
                "READY=1\nSTATUS=link up second line",
                "WATCHDOG=1",
                "STOPPING=1\nSTATUS=bye"
            ]
        );
        assert_eq!(n.counts(), (3, 0));
        // Nobody listening any more: counted, not an error to the caller.
        drop(server);
        n.watchdog();
        assert_eq!(n.counts(), (3, 1));
        let _ = std::fs::remove_dir_all(&dir);

        #[cfg(target_os = "linux")]
        {
            use std::os::linux::net::SocketAddrExt;
            let name = format!("sg-notify-test-{}", std::process::id());
            let addr = SocketAddr::from_abstract_name(name.as_bytes()).unwrap();
            let server = UnixDatagram::bind_addr(&addr).unwrap();
            let n = Notifier::new(NotifyTarget::parse(&format!("@{name}")), None);
            n.status("ok");
            let k = server.recv(&mut buf).unwrap();
            assert_eq!(&buf[..k], b"STATUS=ok");
        }
        // Disabled: nothing, no error.
        let d = Notifier::disabled();
        assert!(!d.enabled() && d.send("READY=1").is_ok());
    }
}
