//! The Pioneer ARCOS/P2OS protocol: packet framing, command encoding and the standard SIP.
//!
//! Layout from ARIA (AriaCoda `src/ArRobotPacket.cpp`, `ArRobotPacketReceiver.cpp`,
//! `include/Aria/ArCommands.h`, `params/p3at-sh.p`) and the ROS p2os driver
//! (`p2os_driver/src/packet.cpp`, `sip.cpp`); `docs/arcos.md` has the notes this code relies on:
//!
//! `FA FB LEN ID data.. CK_HI CK_LO`; LEN counts the bytes after itself including the
//! checksum; the checksum adds ID+data as big-endian 16-bit pairs (odd last byte XORed in)
//! and is sent high byte first. Command arguments: `0x3B` + u16 (non-negative int), `0x1B` +
//! u16 magnitude (negative int), `0x2B` + length + chars (string).

/// Header bytes.
pub const SYNC: [u8; 2] = [0xFA, 0xFB];
/// Largest LEN ARCOS accepts.
pub const MAX_LEN: u8 = 200;

/// Command numbers (`ArCommands.h`).
pub mod cmd {
    #![allow(missing_docs)]
    pub const SYNC0: u8 = 0;
    pub const PULSE: u8 = 0;
    pub const SYNC1: u8 = 1;
    pub const OPEN: u8 = 1;
    pub const SYNC2: u8 = 2;
    pub const CLOSE: u8 = 2;
    pub const ENABLE: u8 = 4;
    pub const SETA: u8 = 5;
    pub const SETV: u8 = 6;
    pub const SETO: u8 = 7;
    pub const MOVE: u8 = 8;
    pub const ROTATE: u8 = 9;
    pub const SETRV: u8 = 10;
    pub const VEL: u8 = 11;
    pub const HEAD: u8 = 12;
    pub const DHEAD: u8 = 13;
    pub const CONFIG: u8 = 18;
    pub const RVEL: u8 = 21;
    pub const STOP: u8 = 29;
    pub const VEL2: u8 = 32;
    pub const ESTOP: u8 = 55;
    pub const SIM_STAT: u8 = 237;
}

/// Server packet ids.
pub mod id {
    /// Standard SIP, robot stopped.
    pub const SIP_STOPPED: u8 = 0x32;
    /// Standard SIP, robot moving.
    pub const SIP_MOVING: u8 = 0x33;
    /// CONFIG reply.
    pub const CONFIG: u8 = 0x20;
    /// SIMSTAT reply (MobileSim, AMRISim: the simulated robot's true pose; [`crate::yard::arcos::simstat`]).
    pub const SIMSTAT: u8 = 0x62;
}

/// p3at-sh conversion factors (ARIA `params/p3at-sh.p`).
pub mod p3at {
    /// rad per heading unit (4096 units per turn).
    pub const ANGLE_CONV: f64 = 0.001534;
    /// mm per position unit.
    pub const DIST_CONV: f64 = 1.0;
    /// mm/s per velocity unit.
    pub const VEL_CONV: f64 = 1.0;
    /// VEL2 units are this many mm/s.
    pub const VEL2_DIVISOR: f64 = 20.0;
}

/// One packet: its id byte and the data after it (no header, length or checksum).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Packet {
    /// First byte after LEN (command number, or server packet id).
    pub id: u8,
    /// The bytes after the id.
    pub data: Vec<u8>,
}

/// ARCOS checksum over id + data.
pub fn checksum(body: &[u8]) -> u16 {
    let mut c: u16 = 0;
    let mut it = body.chunks_exact(2);
    for pair in &mut it {
        c = c.wrapping_add(((pair[0] as u16) << 8) | pair[1] as u16);
    }
    if let [last] = it.remainder() {
        c ^= *last as u16;
    }
    c
}

impl Packet {
    /// A packet with no arguments.
    pub fn bare(id: u8) -> Self {
        Self {
            id,
            data: Vec::new(),
        }
    }

    /// A command with one integer argument (0x3B positive, 0x1B negative magnitude).
    pub fn int(id: u8, v: i32) -> Self {
        let mag = v.unsigned_abs().min(u16::MAX as u32) as u16;
        let tag = if v < 0 { 0x1B } else { 0x3B };
        let mut data = vec![tag];
        data.extend_from_slice(&mag.to_le_bytes());
        Self { id, data }
    }

    /// A command with a string argument.
    pub fn string(id: u8, s: &str) -> Self {
        let b = s.as_bytes();
        let n = b.len().min(MAX_LEN as usize - 6);
        let mut data = vec![0x2B, n as u8];
        data.extend_from_slice(&b[..n]);
        Self { id, data }
    }

    /// VEL2: left and right wheel speeds in mm/s, quantised to the p3at Vel2Divisor.
    pub fn vel2(left_mmps: f64, right_mmps: f64) -> Self {
        let q = |v: f64| (v / p3at::VEL2_DIVISOR).round().clamp(-127.0, 127.0) as i8;
        let (l, r) = (q(left_mmps), q(right_mmps));
        let v = (((l as i16) << 8) | (r as u8 as i16)) as i32;
        Self::int(cmd::VEL2, v)
    }

    /// The integer argument of a command, if it has one.
    pub fn int_arg(&self) -> Option<i32> {
        match self.data.as_slice() {
            [0x3B, lo, hi, ..] => Some(u16::from_le_bytes([*lo, *hi]) as i32),
            [0x1B, lo, hi, ..] => Some(-(u16::from_le_bytes([*lo, *hi]) as i32)),
            _ => None,
        }
    }

    /// Decode a VEL2 argument into (left, right) mm/s.
    pub fn vel2_arg(&self) -> Option<(f64, f64)> {
        let v = self.int_arg()? as i16;
        let l = (v >> 8) as i8 as f64 * p3at::VEL2_DIVISOR;
        let r = (v as u16 & 0xFF) as u8 as i8 as f64 * p3at::VEL2_DIVISOR;
        Some((l, r))
    }

    /// Frame: `FA FB LEN id data CK_HI CK_LO`.
    pub fn encode(&self) -> Vec<u8> {
        let mut body = Vec::with_capacity(self.data.len() + 1);
        body.push(self.id);
        body.extend_from_slice(&self.data);
        let ck = checksum(&body);
        let mut out = Vec::with_capacity(body.len() + 5);
        out.extend_from_slice(&SYNC);
        out.push((body.len() + 2) as u8);
        out.extend_from_slice(&body);
        out.extend_from_slice(&ck.to_be_bytes());
        out
    }
}

/// Decoder statistics.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct DecodeStats {
    /// Packets delivered.
    pub packets: u64,
    /// Packets dropped for a bad checksum.
    pub checksum_errors: u64,
    /// Bytes skipped while hunting for a header.
    pub skipped_bytes: u64,
}

/// A streaming packet decoder: feed bytes as they arrive, take packets out. It hunts for
/// `FA FB`, drops packets whose checksum fails (counting them) and resynchronises on the next
/// header. It never panics, whatever it is fed.
#[derive(Debug, Default)]
pub struct Decoder {
    buf: Vec<u8>,
    /// Counters.
    pub stats: DecodeStats,
}

impl Decoder {
    /// Append bytes and return every complete packet they finish.
    pub fn push(&mut self, bytes: &[u8]) -> Vec<Packet> {
        self.buf.extend_from_slice(bytes);
        let mut out = Vec::new();
        let mut i = 0usize;
        loop {
            // Hunt for FA FB.
            while i < self.buf.len()
                && !(self.buf[i] == SYNC[0] && self.buf.get(i + 1).is_none_or(|b| *b == SYNC[1]))
            {
                i += 1;
                self.stats.skipped_bytes += 1;
            }
            if i + 3 > self.buf.len() {
                break;
            }
            let len = self.buf[i + 2] as usize;
            if !(3..=MAX_LEN as usize).contains(&len) {
                // Not a real header: skip the FA and hunt on.
                i += 1;
                self.stats.skipped_bytes += 1;
                continue;
            }
            if i + 3 + len > self.buf.len() {
                break;
            }
            let body = &self.buf[i + 3..i + 3 + len - 2];
            let ck = u16::from_be_bytes([self.buf[i + 1 + len], self.buf[i + 2 + len]]);
            if checksum(body) == ck {
                out.push(Packet {
                    id: body[0],
                    data: body[1..].to_vec(),
                });
                self.stats.packets += 1;
                i += 3 + len;
            } else {
                self.stats.checksum_errors += 1;
                i += 1;
            }
        }
        self.buf.drain(..i.min(self.buf.len()));
        out
    }
}

/// The standard server information packet, in SI units (p3at-sh factors).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sip {
    /// Moving (0x33) or stopped (0x32).
    pub moving: bool,
    /// Raw 15-bit x position counter (mm units, wrapping).
    pub x_raw: u16,
    /// Raw 15-bit y position counter.
    pub y_raw: u16,
    /// Heading, rad.
    pub th_rad: f64,
    /// Left wheel velocity, m/s.
    pub left_mps: f64,
    /// Right wheel velocity, m/s.
    pub right_mps: f64,
    /// Battery, V.
    pub battery_v: f64,
    /// Stall and bumper bits.
    pub stall: u16,
    /// Flags (bit 0: motors enabled).
    pub flags: u16,
}

impl Sip {
    /// Encode as an ARCOS SIP packet (no sonar readings).
    pub fn to_packet(&self) -> Packet {
        let mut d = Vec::with_capacity(20);
        d.extend_from_slice(&(self.x_raw & 0x7FFF).to_le_bytes());
        d.extend_from_slice(&(self.y_raw & 0x7FFF).to_le_bytes());
        let th = (self.th_rad / p3at::ANGLE_CONV).round() as i16;
        d.extend_from_slice(&th.to_le_bytes());
        let vel = |v: f64| {
            ((v * 1000.0 / p3at::VEL_CONV)
                .round()
                .clamp(-32768.0, 32767.0) as i16)
                .to_le_bytes()
        };
        d.extend_from_slice(&vel(self.left_mps));
        d.extend_from_slice(&vel(self.right_mps));
        d.push((self.battery_v * 10.0).round().clamp(0.0, 255.0) as u8);
        d.extend_from_slice(&self.stall.to_le_bytes());
        d.extend_from_slice(&0i16.to_le_bytes()); // control
        d.extend_from_slice(&self.flags.to_le_bytes());
        d.push(0); // compass
        d.push(0); // sonar count
        Packet {
            id: if self.moving {
                id::SIP_MOVING
            } else {
                id::SIP_STOPPED
            },
            data: d,
        }
    }

    /// Decode a standard SIP; `None` for other packets or short ones.
    pub fn from_packet(p: &Packet) -> Option<Self> {
        if p.id != id::SIP_MOVING && p.id != id::SIP_STOPPED {
            return None;
        }
        let d = &p.data;
        if d.len() < 18 {
            return None;
        }
        let u16at = |k: usize| u16::from_le_bytes([d[k], d[k + 1]]);
        let i16at = |k: usize| i16::from_le_bytes([d[k], d[k + 1]]);
        Some(Self {
            moving: p.id == id::SIP_MOVING,
            x_raw: u16at(0) & 0x7FFF,
            y_raw: u16at(2) & 0x7FFF,
            th_rad: i16at(4) as f64 * p3at::ANGLE_CONV,
            left_mps: i16at(6) as f64 * p3at::VEL_CONV / 1000.0,
            right_mps: i16at(8) as f64 * p3at::VEL_CONV / 1000.0,
            battery_v: d[10] as f64 / 10.0,
            stall: u16at(11),
            flags: u16at(15),
        })
    }
}

/// Signed change of a 15-bit wrapping position counter, in counter units.
pub fn unwrap15(prev: u16, now: u16) -> i32 {
    let d = (now as i32 - prev as i32) & 0x7FFF;
    if d >= 0x4000 { d - 0x8000 } else { d }
}

/// The SYNC2 reply: robot name, type and subtype, NUL-terminated.
pub fn sync2_reply(name: &str, kind: &str, subtype: &str) -> Packet {
    let mut data = Vec::new();
    for s in [name, kind, subtype] {
        data.extend_from_slice(s.as_bytes());
        data.push(0);
    }
    // The id byte is the first byte of the name in ARCOS; keep the name whole after id 0x02.
    Packet {
        id: cmd::SYNC2,
        data,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reference_bytes_from_the_sheet() {
        assert_eq!(
            Packet::int(cmd::VEL, 250).encode(),
            [0xFA, 0xFB, 0x06, 0x0B, 0x3B, 0xFA, 0x00, 0x05, 0x3B]
        );
        assert_eq!(
            Packet::bare(cmd::SYNC1).encode(),
            [0xFA, 0xFB, 0x03, 0x01, 0x00, 0x01]
        );
        assert_eq!(
            Packet::int(cmd::SETA, -300).encode(),
            [0xFA, 0xFB, 0x06, 0x05, 0x1B, 0x2C, 0x01, 0x31, 0x1C]
        );
        assert_eq!(
            Packet::int(cmd::OPEN, 1).encode(),
            [0xFA, 0xFB, 0x06, 0x01, 0x3B, 0x01, 0x00, 0x02, 0x3B]
        );
        assert_eq!(
            Packet::int(cmd::CLOSE, 1).encode(),
            [0xFA, 0xFB, 0x06, 0x02, 0x3B, 0x01, 0x00, 0x03, 0x3B]
        );
        assert_eq!(
            Packet::vel2(-100.0, -100.0).encode(),
            [0xFA, 0xFB, 0x06, 0x20, 0x1B, 0x05, 0x04, 0x25, 0x1F]
        );
        assert_eq!(
            Packet::vel2(-100.0, -100.0).vel2_arg(),
            Some((-100.0, -100.0))
        );
        assert_eq!(Packet::vel2(240.0, -60.0).vel2_arg(), Some((240.0, -60.0)));
    }

    #[test]
    fn unwrap_handles_the_15_bit_wrap() {
        assert_eq!(unwrap15(0x7FF0, 0x0010), 0x20);
        assert_eq!(unwrap15(0x0010, 0x7FF0), -0x20);
        assert_eq!(unwrap15(100, 250), 150);
    }
}
