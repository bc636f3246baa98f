//! The one driving seat of the simulated Pioneer's TCP server: one client drives at a time. A
//! newcomer waits a moment for the seat before it is refused, so that a client reconnecting
//! right after its own CLOSE is served: the client has closed before the server has read its
//! CLOSE, and the new connection can arrive while the old session still winds down (a plain
//! busy flag refused 2 reconnects in 5).

use std::sync::{Arc, Condvar, Mutex, PoisonError};
use std::time::{Duration, Instant};

/// How long a new client waits for the seat before it is refused: far longer than a session
/// needs to end after its CLOSE (a read wait of a few ms), far shorter than any client's
/// connect timeout.
pub const HANDOVER_GRACE: Duration = Duration::from_millis(1500);

/// The seat, shared by the accepting loop and the sessions.
#[derive(Clone, Default)]
pub struct SessionSlot {
    taken: Arc<(Mutex<bool>, Condvar)>,
}

/// The seat held by one session; dropping it (however the session ends, a panic included)
/// frees the seat and wakes whoever waits for it.
pub struct Seat {
    taken: Arc<(Mutex<bool>, Condvar)>,
}

impl SessionSlot {
    /// Take the seat, waiting at most `grace` for it to be free; `None` when it stayed taken.
    pub fn take(&self, grace: Duration) -> Option<Seat> {
        let (lock, freed) = &*self.taken;
        let deadline = Instant::now() + grace;
        // A session that panicked poisons nothing of ours: the flag is all the lock guards.
        let mut taken = lock.lock().unwrap_or_else(PoisonError::into_inner);
        while *taken {
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return None;
            }
            taken = freed
                .wait_timeout(taken, left)
                .unwrap_or_else(PoisonError::into_inner)
                .0;
        }
        *taken = true;
        Some(Seat {
            taken: self.taken.clone(),
        })
    }
}

impl Drop for Seat {
    fn drop(&mut self) {
        let (lock, freed) = &*self.taken;
        *lock.lock().unwrap_or_else(PoisonError::into_inner) = false;
        freed.notify_all();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_seat_freed_while_a_newcomer_waits_goes_to_it() {
        let slot = SessionSlot::default();
        let first = slot.take(Duration::ZERO).expect("a free seat");
        // Taken, and no grace: refused.
        assert!(slot.take(Duration::ZERO).is_none());
        let (tx, rx) = std::sync::mpsc::channel();
        let s = slot.clone();
        let waiter = std::thread::spawn(move || {
            tx.send(()).unwrap();
            // The grace is long: the seat is freed well within it, whatever the load.
            s.take(Duration::from_secs(60)).is_some()
        });
        rx.recv().unwrap();
        drop(first);
        assert!(waiter.join().unwrap(), "the waiting newcomer got the seat");
        // And a seat dropped by a panicking session is free again.
        let s = slot.clone();
        let _ = std::thread::spawn(move || {
            let _seat = s.take(Duration::from_secs(60)).unwrap();
            panic!("a session panics");
        })
        .join();
        assert!(slot.take(Duration::ZERO).is_some());
    }
}
