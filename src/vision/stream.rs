//! How the synthetic camera's frames travel from `hfta sim-robot` to `hfta drive`: a TCP stream
//! of length-prefixed frames, each with its sequence number and capture time. The header also
//! carries the simulator's true pose at capture, which only the error statistics read (a real
//! camera sends NaN there); the localizer never sees it.
//!
//! Frame layout (little endian): `b"HFCF"`, u32 version (1), u64 seq, f64 capture time (s since
//! the simulator started), u16 width, u16 height, u8 flags (bit 0: the simulator corrupted this
//! frame, bit 1: the corruption crossed the rover), 3 x f64 true pose (x m, y m, heading rad),
//! u32 payload length (= width x height x 3), then the BGR rows.

use std::io::{self, Read, Write};
use std::net::{TcpListener, TcpStream};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use crate::pose::Pose2;

const MAGIC: &[u8; 4] = b"HFCF";
const VERSION: u32 = 1;
const HEADER_LEN: usize = 4 + 4 + 8 + 8 + 2 + 2 + 1 + 24 + 4;

/// What travels with each frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrameHeader {
    /// Frame counter.
    pub seq: u64,
    /// Capture time, s (sender's clock).
    pub t_s: f64,
    /// Width, px.
    pub width: u16,
    /// Height, px.
    pub height: u16,
    /// Bit 0: corrupted by the simulator; bit 1: the corruption crossed the rover.
    pub flags: u8,
    /// The simulator's true pose at capture (NaN from a real camera); on the wire as x, y,
    /// heading.
    pub truth: Pose2,
}

/// Write one frame.
pub fn write_frame<W: Write>(w: &mut W, h: &FrameHeader, bgr: &[u8]) -> io::Result<()> {
    let mut head = Vec::with_capacity(HEADER_LEN);
    head.extend_from_slice(MAGIC);
    head.extend_from_slice(&VERSION.to_le_bytes());
    head.extend_from_slice(&h.seq.to_le_bytes());
    head.extend_from_slice(&h.t_s.to_le_bytes());
    head.extend_from_slice(&h.width.to_le_bytes());
    head.extend_from_slice(&h.height.to_le_bytes());
    head.push(h.flags);
    for v in h.truth.to_array() {
        head.extend_from_slice(&v.to_le_bytes());
    }
    head.extend_from_slice(&(bgr.len() as u32).to_le_bytes());
    w.write_all(&head)?;
    w.write_all(bgr)?;
    w.flush()
}

/// Read one frame; a bad magic, version or size is `InvalidData`.
pub fn read_frame<R: Read>(r: &mut R) -> io::Result<(FrameHeader, Vec<u8>)> {
    let mut head = [0u8; HEADER_LEN];
    r.read_exact(&mut head)?;
    let bad = |m: String| io::Error::new(io::ErrorKind::InvalidData, m);
    if &head[0..4] != MAGIC {
        return Err(bad(format!(
            "not a camera frame (magic {:02x?})",
            &head[0..4]
        )));
    }
    let u32_at = |i: usize| u32::from_le_bytes(head[i..i + 4].try_into().expect("4 bytes"));
    let f64_at = |i: usize| f64::from_le_bytes(head[i..i + 8].try_into().expect("8 bytes"));
    if u32_at(4) != VERSION {
        return Err(bad(format!(
            "camera frame version {} (expected {VERSION})",
            u32_at(4)
        )));
    }
    let seq = u64::from_le_bytes(head[8..16].try_into().expect("8 bytes"));
    let t_s = f64_at(16);
    let width = u16::from_le_bytes([head[24], head[25]]);
    let height = u16::from_le_bytes([head[26], head[27]]);
    let flags = head[28];
    let truth = Pose2::from_array([f64_at(29), f64_at(37), f64_at(45)]);
    let len = u32_at(53) as usize;
    if len != width as usize * height as usize * 3
        || width == 0
        || height == 0
        || width > 8192
        || height > 8192
    {
        return Err(bad(format!(
            "camera frame {width}x{height} with {len} payload bytes"
        )));
    }
    let mut bgr = vec![0u8; len];
    r.read_exact(&mut bgr)?;
    Ok((
        FrameHeader {
            seq,
            t_s,
            width,
            height,
            flags,
            truth,
        },
        bgr,
    ))
}

/// A TCP server that sends every published frame to each connected client.
pub struct FrameServer {
    clients: Arc<Mutex<Vec<TcpStream>>>,
    /// The bound address.
    pub addr: std::net::SocketAddr,
}

impl FrameServer {
    /// Listen on `addr` (port 0 picks one) and accept clients in the background.
    pub fn bind(addr: &str) -> io::Result<Self> {
        let l = TcpListener::bind(addr)?;
        let local = l.local_addr()?;
        let clients: Arc<Mutex<Vec<TcpStream>>> = Arc::default();
        let c2 = clients.clone();
        std::thread::spawn(move || {
            for s in l.incoming().flatten() {
                let _ = s.set_nodelay(true);
                let _ = s.set_write_timeout(Some(Duration::from_millis(500)));
                c2.lock().expect("clients lock").push(s);
            }
        });
        Ok(Self {
            clients,
            addr: local,
        })
    }

    /// Number of connected clients.
    pub fn clients(&self) -> usize {
        self.clients.lock().expect("clients lock").len()
    }

    /// Send a frame to every client; clients whose link fails are dropped.
    pub fn publish(&self, h: &FrameHeader, bgr: &[u8]) {
        let mut cs = self.clients.lock().expect("clients lock");
        cs.retain_mut(|s| write_frame(s, h, bgr).is_ok());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_round_trip_and_bad_ones_are_refused() {
        let h = FrameHeader {
            seq: 7,
            t_s: 1.25,
            width: 4,
            height: 2,
            flags: 1,
            truth: Pose2 {
                x_m: 1.0,
                y_m: 2.0,
                yaw_rad: f64::NAN,
            },
        };
        let px: Vec<u8> = (0..24).collect();
        let mut buf = Vec::new();
        write_frame(&mut buf, &h, &px).unwrap();
        let (h2, px2) = read_frame(&mut &buf[..]).unwrap();
        assert_eq!((h2.seq, h2.width, h2.height, h2.flags), (7, 4, 2, 1));
        assert!(h2.truth.yaw_rad.is_nan() && px2 == px);
        assert_eq!((h2.truth.x_m, h2.truth.y_m), (1.0, 2.0));
        let mut bad = buf.clone();
        bad[0] = b'X';
        assert_eq!(
            read_frame(&mut &bad[..]).unwrap_err().kind(),
            io::ErrorKind::InvalidData
        );
        let mut short = buf.clone();
        short.truncate(buf.len() - 3);
        assert!(read_frame(&mut &short[..]).is_err());
        let mut lie = buf.clone();
        lie[53] = 99;
        assert!(read_frame(&mut &lie[..]).is_err());
    }
}
