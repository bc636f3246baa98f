//! Byte links to a Pioneer: TCP (MobileSim, `hfta sim-robot`) or a serial port.

use std::io::{Read, Write};
use std::net::TcpStream;
use std::time::Duration;

use crate::yard::error::YardError;

/// Where the robot is: `tcp:HOST:PORT`, `serial:DEVICE[@BAUD]` (9600 baud by default, as
/// ARCOS starts), or `auto` (TCP 127.0.0.1:8101, where MobileSim listens, then
/// `/dev/ttyUSB0`, as ARIA does).
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum LinkSpec {
    /// A TCP connection.
    Tcp(String),
    /// A serial device and baud rate.
    Serial(String, u32),
    /// Try TCP then serial.
    Auto,
}

impl std::str::FromStr for LinkSpec {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        if s == "auto" {
            return Ok(Self::Auto);
        }
        if let Some(addr) = s.strip_prefix("tcp:") {
            if addr
                .rsplit_once(':')
                .is_none_or(|(_, p)| p.parse::<u16>().is_err())
            {
                return Err(format!("`{s}`: expected tcp:HOST:PORT"));
            }
            return Ok(Self::Tcp(addr.to_string()));
        }
        if let Some(dev) = s.strip_prefix("serial:") {
            let (dev, baud) = match dev.split_once('@') {
                Some((d, b)) => (
                    d,
                    b.parse().map_err(|_| format!("`{b}` is not a baud rate"))?,
                ),
                None => (dev, 9600),
            };
            if dev.is_empty() {
                return Err("serial: needs a device, e.g. serial:/dev/ttyUSB0".into());
            }
            return Ok(Self::Serial(dev.to_string(), baud));
        }
        Err(format!(
            "`{s}`: expected tcp:HOST:PORT, serial:DEVICE[@BAUD] or auto"
        ))
    }
}

/// An open link: read half and write half, each with timeouts.
pub struct Link {
    /// Human name (`tcp:127.0.0.1:8101`).
    pub name: String,
    /// Reader.
    pub reader: Box<dyn Read + Send>,
    /// Writer.
    pub writer: Box<dyn Write + Send>,
    /// Serial links get ARIA's "WMS2\r" wake-up first.
    pub is_serial: bool,
}

const READ_TIMEOUT: Duration = Duration::from_millis(100);

impl Link {
    /// Open a link.
    pub fn open(spec: &LinkSpec) -> Result<Self, YardError> {
        match spec {
            LinkSpec::Tcp(addr) => {
                let name = format!("tcp:{addr}");
                let io = |e| YardError::Io {
                    link: name.clone(),
                    source: e,
                };
                let addrs: Vec<_> = std::net::ToSocketAddrs::to_socket_addrs(addr.as_str())
                    .map_err(io)?
                    .collect();
                let first = addrs.first().ok_or_else(|| YardError::Io {
                    link: name.clone(),
                    source: std::io::Error::new(
                        std::io::ErrorKind::NotFound,
                        "address resolves to nothing",
                    ),
                })?;
                let s = TcpStream::connect_timeout(first, Duration::from_secs(2)).map_err(io)?;
                s.set_nodelay(true).map_err(io)?;
                s.set_read_timeout(Some(READ_TIMEOUT)).map_err(io)?;
                let r = s.try_clone().map_err(io)?;
                Ok(Self {
                    name,
                    reader: Box::new(r),
                    writer: Box::new(s),
                    is_serial: false,
                })
            }
            LinkSpec::Serial(dev, baud) => {
                let name = format!("serial:{dev}@{baud}");
                let port = serialport::new(dev, *baud)
                    .timeout(READ_TIMEOUT)
                    .open()
                    .map_err(|e| YardError::Io {
                        link: name.clone(),
                        source: std::io::Error::other(e.to_string()),
                    })?;
                let r = port.try_clone().map_err(|e| YardError::Io {
                    link: name.clone(),
                    source: std::io::Error::other(e.to_string()),
                })?;
                Ok(Self {
                    name,
                    reader: Box::new(r),
                    writer: Box::new(port),
                    is_serial: true,
                })
            }
            LinkSpec::Auto => Self::open(&LinkSpec::Tcp("127.0.0.1:8101".into()))
                .or_else(|_| Self::open(&LinkSpec::Serial("/dev/ttyUSB0".into(), 9600))),
        }
    }
}

/// Whether a read error only means "nothing yet" (read timeout or signal), not a broken link.
pub fn is_quiet(e: &std::io::Error) -> bool {
    matches!(
        e.kind(),
        std::io::ErrorKind::WouldBlock
            | std::io::ErrorKind::TimedOut
            | std::io::ErrorKind::Interrupted
    )
}
