//! Progress on long work: an indicatif bar for the rollouts on a terminal (none in pipes and
//! CI, where indicatif hides it), and a line per finished stage.

use indicatif::{ProgressBar, ProgressStyle};

/// The pipeline's progress, as `pipeline::plan` and `refine::plan` report it.
#[derive(Default)]
pub struct Stages {
    bar: Option<ProgressBar>,
}

impl Stages {
    /// Hear about `stage`: `done` of `total`.
    pub fn update(&mut self, stage: &str, done: usize, total: usize) {
        match stage {
            "rollouts" | "budget" => {
                let what = if stage == "budget" {
                    "budget spent (per mille)"
                } else {
                    "rollouts"
                };
                let bar = self.bar.get_or_insert_with(|| bar(total as u64, what));
                bar.set_length(total as u64);
                bar.set_position(done as u64);
                if done >= total {
                    bar.finish_and_clear();
                    self.bar = None;
                }
            }
            "refinement" => eprintln!("  refinement iteration {done}/{total} done"),
            _ => eprintln!("  {stage} done"),
        }
    }
}

/// A bar of `len` steps labelled `what`, on stderr (hidden where stderr is no terminal).
pub fn bar(len: u64, what: &str) -> ProgressBar {
    let b = ProgressBar::new(len);
    b.set_style(
        ProgressStyle::with_template(
            "  {msg} [{bar:30}] {pos}/{len} ({elapsed} so far, {eta} left)",
        )
        .expect("a valid template")
        .progress_chars("=> "),
    );
    b.set_message(what.to_string());
    b
}

/// Show long terrain loads (a large DEM's strips or tiles) as a bar on a terminal.
pub fn listen_to_terrain_loads() {
    let current: std::sync::Mutex<Option<ProgressBar>> = std::sync::Mutex::new(None);
    hfta::terrain::load_progress::listen(Some(Box::new(move |what, done, total| {
        // A few chunks load in a blink: no bar for them.
        if total < 16 {
            return;
        }
        let Ok(mut cur) = current.lock() else { return };
        let b = cur.get_or_insert_with(|| bar(total, what));
        b.set_position(done);
        if done >= total {
            b.finish_and_clear();
            *cur = None;
        }
    })));
}
