//! Progress of long terrain loads (a large DEM's chunks): the library reports, whoever runs it
//! listens. One listener per process, set by the command line (a progress bar on a terminal);
//! without one, reports cost an atomic load.

use std::sync::RwLock;

/// Hears `(what, done, total)`.
pub type Listener = Box<dyn Fn(&str, u64, u64) + Send + Sync>;

static LISTENER: RwLock<Option<Listener>> = RwLock::new(None);

/// Set (or with `None` remove) the listener.
pub fn listen(l: Option<Listener>) {
    if let Ok(mut g) = LISTENER.write() {
        *g = l;
    }
}

/// Report progress of `what`.
pub fn report(what: &str, done: u64, total: u64) {
    if let Ok(g) = LISTENER.read()
        && let Some(l) = g.as_ref()
    {
        l(what, done, total);
    }
}
