//! SIPs in the rover's terms: the 15-bit position counters unwrapped into odometry in the
//! robot's start frame, the wheel speeds, stall bits, motor state and battery. The client reads
//! every SIP through it, and so does the in-process simulated Pioneer, so both odometries are
//! the one ARCOS gives.

use std::time::Instant;

use crate::pose::Pose2;
use crate::yard::arcos::protocol::{Sip, p3at, unwrap15};
use crate::yard::robot::RobotState;

/// Stall bits of a SIP: left motor (bit 0) and right motor (bit 8); the others are bumpers.
const STALL_LEFT: u16 = 0x0001;
const STALL_RIGHT: u16 = 0x0100;

/// Odometry over a session's SIPs.
#[derive(Clone, Debug, Default)]
pub struct SipOdometry {
    /// The last SIP's raw counters.
    last: Option<(u16, u16)>,
    /// x, y unwrapped, m.
    odom_m: [f64; 2],
    /// SIPs read.
    seq: u64,
}

impl SipOdometry {
    /// Read one SIP that arrived `at`: odometry moves by the counters' change since the last.
    /// The energy and link errors are not a SIP's; they stay `None` and 0 for the caller.
    pub fn read(&mut self, at: Instant, sip: &Sip) -> RobotState {
        if let Some((px, py)) = self.last {
            self.odom_m[0] += unwrap15(px, sip.x_raw) as f64 * p3at::DIST_CONV / 1000.0;
            self.odom_m[1] += unwrap15(py, sip.y_raw) as f64 * p3at::DIST_CONV / 1000.0;
        }
        self.last = Some((sip.x_raw, sip.y_raw));
        self.seq += 1;
        RobotState {
            seq: self.seq,
            at,
            wheels_mps: [sip.left_mps, sip.right_mps],
            odom: Pose2 {
                x_m: self.odom_m[0],
                y_m: self.odom_m[1],
                yaw_rad: sip.th_rad,
            },
            moving: sip.moving,
            stalled: [sip.stall & STALL_LEFT != 0, sip.stall & STALL_RIGHT != 0],
            motors_enabled: sip.flags & 1 != 0,
            battery_v: Some(sip.battery_v),
            energy_j: None,
            link_errors: 0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counters_unwrap_across_their_15_bits_and_stalls_read_per_side() {
        let mut o = SipOdometry::default();
        let sip = |x: u16, stall: u16| Sip {
            moving: true,
            x_raw: x,
            y_raw: 0,
            th_rad: 0.5,
            left_mps: 0.2,
            right_mps: 0.3,
            battery_v: 12.5,
            stall,
            flags: 1,
        };
        let t = Instant::now();
        let a = o.read(t, &sip(0x7FF0, 0));
        assert_eq!((a.seq, a.odom.x_m), (1, 0.0), "the first SIP is the origin");
        let b = o.read(t, &sip(0x0010, 0x0100));
        assert!((b.odom.x_m - 0.032).abs() < 1e-12, "{}", b.odom.x_m);
        assert_eq!(b.stalled, [false, true]);
        assert_eq!((b.seq, b.odom.yaw_rad, b.wheels_mps), (2, 0.5, [0.2, 0.3]));
        assert!(b.motors_enabled && b.battery_v == Some(12.5));
    }
}
