//! The keys teleoperation understands, from the terminal or the driver's-view window, and
//! where a window's keys go ([`KeySink`]): to the keyboard teleoperation that reads them
//! ([`super::human::Keyboard::window_keys`]).

use std::sync::mpsc;
use std::time::Instant;

/// The keys teleoperation understands.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Key {
    /// Up arrow or W.
    Forward,
    /// Down arrow or S.
    Back,
    /// Left arrow or A.
    Left,
    /// Right arrow or D.
    Right,
    /// Space: toggles driving on and off (the trigger).
    Enable,
    /// Esc or Q.
    Quit,
    /// Y ([`ACCEPT_SWITCH`]) in the driver's-view window: take the proposed path switch.
    AcceptSwitch,
    /// N ([`REFUSE_SWITCH`]) in the driver's-view window: keep the path being driven.
    RefuseSwitch,
}

/// The window key that accepts a proposed path switch (the view's label names it).
pub const ACCEPT_SWITCH: char = 'y';
/// The window key that refuses a proposed path switch.
pub const REFUSE_SWITCH: char = 'n';

impl Key {
    /// The teleoperation key for an OpenCV `waitKey` code, if any.
    pub fn from_window_code(c: i32) -> Option<Self> {
        // Arrow codes from highgui's GTK and Qt backends (waitKeyEx), then letters.
        match c {
            0x10ff52 | 0xff52 | 0x0100_0013 => Some(Self::Forward),
            0x10ff54 | 0xff54 | 0x0100_0015 => Some(Self::Back),
            0x10ff51 | 0xff51 | 0x0100_0012 => Some(Self::Left),
            0x10ff53 | 0xff53 | 0x0100_0014 => Some(Self::Right),
            _ => match (c & 0xff) as u8 {
                b'w' | b'W' => Some(Self::Forward),
                b's' | b'S' => Some(Self::Back),
                b'a' | b'A' => Some(Self::Left),
                b'd' | b'D' => Some(Self::Right),
                b' ' => Some(Self::Enable),
                27 | b'q' | b'Q' => Some(Self::Quit),
                k if k.eq_ignore_ascii_case(&(ACCEPT_SWITCH as u8)) => Some(Self::AcceptSwitch),
                k if k.eq_ignore_ascii_case(&(REFUSE_SWITCH as u8)) => Some(Self::RefuseSwitch),
                _ => None,
            },
        }
    }
}

/// Where the driver's-view window's keys go: each key, with when it was pressed, to the
/// keyboard teleoperation that made the sink.
#[derive(Clone, Debug)]
pub struct KeySink(mpsc::Sender<(Key, Instant)>);

impl KeySink {
    /// A sink and the receiving end it feeds.
    pub fn channel() -> (Self, mpsc::Receiver<(Key, Instant)>) {
        let (tx, rx) = mpsc::channel();
        (Self(tx), rx)
    }

    /// A key pressed now (dropped when its reader is gone).
    pub fn press(&self, key: Key) {
        let _ = self.0.send((key, Instant::now()));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn window_letters_map_to_their_keys_and_the_switch_keys_are_y_and_n() {
        for (c, k) in [
            ('w', Key::Forward),
            ('S', Key::Back),
            (' ', Key::Enable),
            ('q', Key::Quit),
            ('y', Key::AcceptSwitch),
            ('Y', Key::AcceptSwitch),
            ('n', Key::RefuseSwitch),
            ('N', Key::RefuseSwitch),
        ] {
            assert_eq!(Key::from_window_code(c as i32), Some(k), "{c:?}");
        }
        assert_eq!(Key::from_window_code('x' as i32), None);
        assert_eq!(Key::from_window_code(0xff52), Some(Key::Forward));
    }

    #[test]
    fn switch_keys_reach_the_sink_like_quit() {
        let (sink, rx) = KeySink::channel();
        for k in [Key::AcceptSwitch, Key::RefuseSwitch, Key::Quit] {
            sink.press(k);
        }
        let got: Vec<Key> = rx.try_iter().map(|(k, _)| k).collect();
        assert_eq!(got, [Key::AcceptSwitch, Key::RefuseSwitch, Key::Quit]);
    }
}
