//! Where a MAVLink link goes: the connection strings `udpin:`, `udpout:`, `tcpin:`, `tcpout:`,
//! `serial:` (the daemon's `[link] address`, `--link` of the daemon and the vehicle).

use std::fmt;

/// Where the MAVLink link goes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LinkAddress {
    /// Listen for UDP.
    UdpIn {
        /// Host.
        host: String,
        /// Port.
        port: u16,
    },
    /// Send UDP.
    UdpOut {
        /// Host.
        host: String,
        /// Port.
        port: u16,
    },
    /// TCP server.
    TcpIn {
        /// Host.
        host: String,
        /// Port.
        port: u16,
    },
    /// TCP client.
    TcpOut {
        /// Host.
        host: String,
        /// Port.
        port: u16,
    },
    /// Serial port.
    Serial {
        /// Device path.
        path: String,
        /// Baud rate.
        baud: u32,
    },
}

impl fmt::Display for LinkAddress {
    /// The rust-mavlink connection string.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::UdpIn { host, port } => write!(f, "udpin:{host}:{port}"),
            Self::UdpOut { host, port } => write!(f, "udpout:{host}:{port}"),
            Self::TcpIn { host, port } => write!(f, "tcpin:{host}:{port}"),
            Self::TcpOut { host, port } => write!(f, "tcpout:{host}:{port}"),
            Self::Serial { path, baud } => write!(f, "serial:{path}:{baud}"),
        }
    }
}

impl LinkAddress {
    /// Parse a connection string.
    ///
    /// # Errors
    /// What is wrong with it.
    pub fn parse(s: &str) -> Result<Self, String> {
        let (scheme, rest) = s.split_once(':').ok_or_else(|| {
            format!("`{s}` has no scheme (udpin:, udpout:, tcpin:, tcpout:, serial:)")
        })?;
        let (a, b) = rest
            .rsplit_once(':')
            .ok_or_else(|| format!("`{s}`: expected {scheme}:HOST:PORT or serial:PATH:BAUD"))?;
        if a.is_empty() {
            return Err(format!("`{s}`: empty host or path"));
        }
        if a.chars().any(char::is_whitespace) {
            return Err(format!("`{s}`: whitespace in host or path"));
        }
        let port = || {
            b.parse::<u16>()
                .ok()
                .filter(|&p| p > 0)
                .ok_or_else(|| format!("`{s}`: port `{b}` must be an integer in 1..=65535"))
        };
        // Listening links may take port 0: the OS chooses (tests, ephemeral endpoints).
        let listen_port = || {
            b.parse::<u16>()
                .map_err(|_| format!("`{s}`: port `{b}` must be an integer in 0..=65535"))
        };
        let host = a.to_string();
        Ok(match scheme {
            "udpin" => Self::UdpIn {
                host,
                port: listen_port()?,
            },
            "udpout" => Self::UdpOut {
                host,
                port: port()?,
            },
            "tcpin" => Self::TcpIn {
                host,
                port: listen_port()?,
            },
            "tcpout" => Self::TcpOut {
                host,
                port: port()?,
            },
            "serial" => {
                let baud = b
                    .parse::<u32>()
                    .ok()
                    .filter(|&b| (300..=12_000_000).contains(&b))
                    .ok_or_else(|| {
                        format!("`{s}`: baud `{b}` must be an integer in 300..=12000000")
                    })?;
                Self::Serial { path: host, baud }
            }
            other => {
                return Err(format!(
                    "`{s}`: unknown scheme `{other}` (udpin, udpout, tcpin, tcpout, serial)"
                ));
            }
        })
    }
}
