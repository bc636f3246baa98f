//! SIM_STAT and its SIMSTAT reply as MobileSim and AMRISim speak them (`EmulatePioneer`'s
//! `SIM_STAT` handling and `sendSIMSTAT`), with hfta's extension.
//!
//! Request: `SIM_STAT` (237) with an int argument: 0 stops periodic replies, 1 asks for one
//! reply, 2 asks for one before every SIP. (A request without an argument reads as 0.)
//!
//! Reply, packet 0x62, little-endian:
//!
//! | bytes | field |
//! |---|---|
//! | NUL-terminated string ×2 | empty in current servers (older MobileSim put text there) |
//! | u32 | flags: bit 1 the map has a lat/lon origin, bit 2 odometry error is simulated; hfta sets bit 31 when its extension follows |
//! | u16 ×3 | simulation interval, real interval, last real interval, ms |
//! | i32 ×3 | true x, y, z, mm |
//! | i32 | true heading, whole degrees |
//! | i32 ×4 | latitude, longitude (x 1e7), altitude (cm), GPS DOP (x 100; -1 without an origin) |
//! | i32 ×3 | simulated odometry error x, y, heading (x 1e7) |
//!
//! hfta's extension (flag bit 31), after the fields above, which a reader of the standard
//! layout never looks at: the heading in microradians (i32; the standard field's whole degrees
//! are too coarse for the path follower) and the wheel energy the simulator's plant has spent
//! since the session opened, mJ (u32; eq. 3, what the rollouts predict).

use crate::yard::arcos::protocol::{Packet, cmd, id};

/// Flag bit: hfta's extension follows the standard fields.
pub const FLAG_HFTA_EXTENSION: u32 = 1 << 31;

/// Bytes of the standard reply when both strings are empty.
pub const STANDARD_LEN: usize = 2 + 4 + 6 + 16 + 16 + 12;

/// What a SIMSTAT reply says.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SimStat {
    /// Flags (see the module's table).
    pub flags: u32,
    /// Simulation, real and last real loop intervals, ms.
    pub intervals_ms: [u16; 3],
    /// True x, m.
    pub x_m: f64,
    /// True y, m.
    pub y_m: f64,
    /// True z, m.
    pub z_m: f64,
    /// True heading, rad: to the microradian with hfta's extension, else to the degree.
    pub th_rad: f64,
    /// Wheel energy spent since the session opened, J (hfta's extension only).
    pub energy_j: Option<f64>,
}

impl SimStat {
    /// A reply with the true pose and, when `energy_j` is given, hfta's extension.
    pub fn pose(x_m: f64, y_m: f64, th_rad: f64, energy_j: Option<f64>) -> Self {
        Self {
            flags: 0,
            intervals_ms: [0; 3],
            x_m,
            y_m,
            z_m: 0.0,
            th_rad,
            energy_j,
        }
    }
}

/// The request: `arg` 0 (stop), 1 (once) or 2 (before every SIP).
pub fn request(arg: u8) -> Packet {
    Packet::int(cmd::SIM_STAT, arg as i32)
}

/// Encode a reply (hfta's extension when `st.energy_j` is set).
pub fn encode(st: &SimStat) -> Packet {
    let mut d = Vec::with_capacity(STANDARD_LEN + 8);
    d.extend_from_slice(&[0, 0]);
    let ext = st.energy_j.is_some();
    let flags = if ext {
        st.flags | FLAG_HFTA_EXTENSION
    } else {
        st.flags & !FLAG_HFTA_EXTENSION
    };
    d.extend_from_slice(&flags.to_le_bytes());
    for v in st.intervals_ms {
        d.extend_from_slice(&v.to_le_bytes());
    }
    let i32_of = |v: f64| v.round().clamp(i32::MIN as f64, i32::MAX as f64) as i32;
    let mut ints = vec![
        i32_of(st.x_m * 1000.0),
        i32_of(st.y_m * 1000.0),
        i32_of(st.z_m * 1000.0),
        i32_of(st.th_rad.to_degrees()),
    ];
    // No lat/lon origin: 0, 0, 0 and a DOP of -1, as EmulatePioneer sends; no odometry error.
    ints.extend_from_slice(&[0, 0, 0, -1, 0, 0, 0]);
    for v in ints {
        d.extend_from_slice(&v.to_le_bytes());
    }
    if let Some(e) = st.energy_j {
        d.extend_from_slice(&i32_of(st.th_rad * 1e6).to_le_bytes());
        d.extend_from_slice(
            &((e * 1000.0).round().clamp(0.0, u32::MAX as f64) as u32).to_le_bytes(),
        );
    }
    Packet {
        id: id::SIMSTAT,
        data: d,
    }
}

/// Decode a reply; `None` for another packet or a reply too short for the standard fields.
pub fn decode(p: &Packet) -> Option<SimStat> {
    if p.id != id::SIMSTAT {
        return None;
    }
    let d = &p.data;
    // Two NUL-terminated strings.
    let mut k = 0;
    for _ in 0..2 {
        k += d.get(k..)?.iter().position(|&b| b == 0)? + 1;
    }
    let u32_at = |k: usize| Some(u32::from_le_bytes(d.get(k..k + 4)?.try_into().ok()?));
    let i32_at = |k: usize| Some(i32::from_le_bytes(d.get(k..k + 4)?.try_into().ok()?));
    let u16_at = |k: usize| Some(u16::from_le_bytes(d.get(k..k + 2)?.try_into().ok()?));
    let flags = u32_at(k)?;
    let intervals_ms = [u16_at(k + 4)?, u16_at(k + 6)?, u16_at(k + 8)?];
    let p0 = k + 10;
    let [x, y, z, th] = [
        i32_at(p0)?,
        i32_at(p0 + 4)?,
        i32_at(p0 + 8)?,
        i32_at(p0 + 12)?,
    ];
    // Lat/lon/alt/DOP and the odometry error: present in a whole reply.
    let end = p0 + 16 + 16 + 12;
    i32_at(end - 4)?;
    let ext = (flags & FLAG_HFTA_EXTENSION != 0)
        .then(|| Some((i32_at(end)?, u32_at(end + 4)?)))
        .flatten();
    Some(SimStat {
        flags,
        intervals_ms,
        x_m: x as f64 / 1000.0,
        y_m: y as f64 / 1000.0,
        z_m: z as f64 / 1000.0,
        th_rad: match ext {
            Some((urad, _)) => urad as f64 * 1e-6,
            None => (th as f64).to_radians(),
        },
        energy_j: ext.map(|(_, mj)| mj as f64 / 1000.0),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A reply as AMRISim's `sendSIMSTAT` writes it, byte by byte from its code (robot at
    /// 1234 mm, -567 mm, heading 91 deg, no map origin, no odometry error, intervals 100, 101,
    /// 99 ms), framed by ARIA's packet rules.
    fn amrisim_reply() -> Vec<u8> {
        let mut d: Vec<u8> = vec![0, 0]; // strToBuf(""), strToBuf("")
        d.extend_from_slice(&0u32.to_le_bytes()); // flags
        for v in [100u16, 101, 99] {
            d.extend_from_slice(&v.to_le_bytes());
        }
        for v in [1234i32, -567, 0, 91, 0, 0, 0, -1, 0, 0, 0] {
            d.extend_from_slice(&v.to_le_bytes());
        }
        Packet { id: 0x62, data: d }.encode()
    }

    #[test]
    fn reads_the_reply_amrisim_sends_and_writes_one_it_reads() {
        let bytes = amrisim_reply();
        // FA FB, LEN = id + 56 data bytes + 2 checksum bytes.
        assert_eq!(&bytes[..4], &[0xFA, 0xFB, 59, 0x62]);
        let mut dec = crate::yard::arcos::protocol::Decoder::default();
        let p = dec.push(&bytes).pop().unwrap();
        assert_eq!(p.data.len(), STANDARD_LEN);
        let st = decode(&p).unwrap();
        assert_eq!((st.x_m, st.y_m, st.z_m), (1.234, -0.567, 0.0));
        assert!((st.th_rad - 91f64.to_radians()).abs() < 1e-12);
        assert_eq!(st.intervals_ms, [100, 101, 99]);
        assert_eq!(st.energy_j, None);
        // hfta's sim without the extension writes exactly that layout.
        let mut ours = SimStat::pose(1.234, -0.567, 91f64.to_radians(), None);
        ours.intervals_ms = [100, 101, 99];
        assert_eq!(encode(&ours).encode(), bytes);
        // With it: the standard fields unchanged, then heading (urad) and energy (mJ).
        let ext = encode(&SimStat::pose(1.234, -0.567, 1.5, Some(12.345)));
        assert_eq!(ext.data.len(), STANDARD_LEN + 8);
        assert_eq!(&ext.data[2..6], &FLAG_HFTA_EXTENSION.to_le_bytes());
        assert_eq!(&ext.data[24..28], &86i32.to_le_bytes(), "whole degrees");
        let back = decode(&ext).unwrap();
        assert_eq!(back.th_rad, 1.5);
        assert_eq!(back.energy_j, Some(12.345));
        // The request is 237 with an int argument.
        assert_eq!(
            request(1).encode(),
            [0xFA, 0xFB, 0x06, 237, 0x3B, 0x01, 0x00, 0xEE, 0x3B]
        );
    }

    #[test]
    fn short_or_foreign_packets_are_not_replies() {
        let mut p = encode(&SimStat::pose(1.0, 2.0, 0.0, None));
        p.data.truncate(STANDARD_LEN - 1);
        assert_eq!(decode(&p), None);
        assert_eq!(
            decode(&Packet {
                id: 0x62,
                data: vec![]
            }),
            None
        );
        assert_eq!(
            decode(&Packet {
                id: 0x62,
                data: vec![b'x'; 80]
            }),
            None,
            "no NULs"
        );
        assert_eq!(decode(&Packet::bare(cmd::SIM_STAT)), None);
        // An extension flag without the extension's bytes: the standard fields still read.
        let mut q = encode(&SimStat::pose(1.0, 2.0, 0.0, Some(1.0)));
        q.data.truncate(STANDARD_LEN);
        let st = decode(&q).unwrap();
        assert_eq!((st.x_m, st.energy_j), (1.0, None));
    }
}
