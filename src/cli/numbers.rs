//! Parsers for the command line's numbers: every numeric option is finite and in its range
//! when clap hands it over, and clap's error names the option (`invalid value 'nan' for
//! '--dt <DT>': expected a number from 0.001 to 0.1`) before any work starts.

use clap::builder::RangedU64ValueParser;

/// A floating-point value clap can hand over.
pub trait Float: std::str::FromStr + Copy + Send + Sync + 'static {
    /// As f64, for the range check.
    fn to_f64(self) -> f64;
    /// `x` at this type's precision (a bound of 0.1 is 0.1f32 for an f32 option).
    fn round(x: f64) -> f64;
}

impl Float for f32 {
    fn to_f64(self) -> f64 {
        self as f64
    }
    fn round(x: f64) -> f64 {
        x as f32 as f64
    }
}

impl Float for f64 {
    fn to_f64(self) -> f64 {
        self
    }
    fn round(x: f64) -> f64 {
        x
    }
}

/// A finite number from `lo` to `hi`, both included.
pub fn within<T: Float>(lo: f64, hi: f64) -> impl Fn(&str) -> Result<T, String> + Clone {
    move |s| {
        let v = number::<T>(s)?;
        if (T::round(lo)..=T::round(hi)).contains(&v.to_f64()) {
            Ok(v)
        } else {
            Err(format!("expected a number from {lo} to {hi}"))
        }
    }
}

/// A finite number above 0, at most `hi`.
pub fn positive<T: Float>(hi: f64) -> impl Fn(&str) -> Result<T, String> + Clone {
    move |s| {
        let v = number::<T>(s)?;
        if v.to_f64() > 0.0 && v.to_f64() <= T::round(hi) {
            Ok(v)
        } else {
            Err(format!("expected a number above 0, at most {hi}"))
        }
    }
}

pub(super) fn number<T: Float>(s: &str) -> Result<T, String> {
    let v: T = s
        .trim()
        .parse()
        .map_err(|_| "expected a number".to_string())?;
    if v.to_f64().is_finite() {
        Ok(v)
    } else {
        Err("expected a finite number".into())
    }
}

/// A count from `lo` to `hi` (clap's own error: `0 is not in 1..=65536`).
pub fn count(lo: u64, hi: u64) -> RangedU64ValueParser<usize> {
    RangedU64ValueParser::<usize>::new().range(lo..=hi)
}

/// Milliseconds from 0 to `hi`.
pub fn millis(hi: u64) -> RangedU64ValueParser<u64> {
    RangedU64ValueParser::<u64>::new().range(0..=hi)
}

/// A plan's candidate count: 1 to [`hfta::plan::MAX_CANDIDATES`].
pub fn candidates() -> RangedU64ValueParser<usize> {
    count(1, hfta::plan::MAX_CANDIDATES as u64)
}

#[cfg(test)]
mod tests {
    use clap::Parser;
    use proptest::prelude::*;

    use crate::cli::Cli;

    /// What an option accepts: a number from `lo` to `hi` (above `lo` when `open`), an integer
    /// when `int`. The spec of the command line, written out independently of the parsers.
    struct Accepts {
        cmd: &'static [&'static str],
        opt: &'static str,
        lo: f64,
        hi: f64,
        open: bool,
        int: bool,
        /// An f32 option (the value and its bounds are read at f32 precision).
        single: bool,
    }

    const PLAN: &[&str] = &["plan", "hemisphere", "--start", "1,1", "--goal", "2,2"];
    const VALIDATE: &[&str] = &["validate", "hemisphere", "--start", "1,1", "--goal", "2,2"];
    const PATH: &[&str] = &[
        "path",
        "hemisphere",
        "--start",
        "1,1",
        "--goal",
        "2,2",
        "--out",
        "p",
    ];
    const DRIVE: &[&str] = &["drive", "--path", "p.json"];
    const WHEEL: &[&str] = &["wheel", "--soil", "dry-sand"];

    const fn f(cmd: &'static [&'static str], opt: &'static str, lo: f64, hi: f64) -> Accepts {
        Accepts {
            cmd,
            opt,
            lo,
            hi,
            open: false,
            int: false,
            single: true,
        }
    }
    const fn pos(cmd: &'static [&'static str], opt: &'static str, hi: f64) -> Accepts {
        Accepts {
            cmd,
            opt,
            lo: 0.0,
            hi,
            open: true,
            int: false,
            single: true,
        }
    }
    const fn int(cmd: &'static [&'static str], opt: &'static str, lo: f64, hi: f64) -> Accepts {
        Accepts {
            cmd,
            opt,
            lo,
            hi,
            open: false,
            int: true,
            single: false,
        }
    }
    /// An f64 option.
    const fn double(a: Accepts) -> Accepts {
        Accepts { single: false, ..a }
    }

    const SPEC: &[Accepts] = &[
        pos(PLAN, "--footprint-m", 1e6),
        f(PLAN, "--dt", 0.001, 0.1),
        int(PLAN, "--soil-samples", 1.0, 1048576.0),
        f(PLAN, "--energy-weight", 0.0, 1.0),
        int(PLAN, "--candidates", 1.0, 65536.0),
        int(PATH, "--candidates", 1.0, 65536.0),
        int(VALIDATE, "--candidates", 1.0, 65536.0),
        int(VALIDATE, "--drive", 2.0, 65536.0),
        int(VALIDATE, "--command-delay-ms", 0.0, 10_000.0),
        int(&["bench"], "--candidates", 1.0, 65536.0),
        int(&["bench"], "--repeat", 1.0, 1000.0),
        int(&["bench"], "--scaling-max", 0.0, 1048576.0),
        int(&["sim-robot"], "--watchdog-ms", 0.0, 600_000.0),
        int(&["sim-robot"], "--sensing-delay-ms", 0.0, 10_000.0),
        double(f(&["sim-robot"], "--camera-hz", 8.0, 30.0)),
        double(f(&["sim-robot"], "--camera-corrupt", 0.0, 1.0)),
        double(f(&["sim-robot"], "--camera-noise", 0.0, 50.0)),
        double(f(&["sim-robot"], "--camera-tilt-deg", 0.0, 30.0)),
        double(f(&["sim-robot"], "--camera-k1", -0.5, 0.5)),
        int(&["train", "a.csv"], "--epochs", 1.0, 100_000.0),
        pos(&["train", "a.csv"], "--top-speed-mps", 10.0),
        f(&["train", "a.csv"], "--d-max", 0.0, 0.99),
        f(&["train", "a.csv"], "--augment-cmd-frac", 0.0, 1.0),
        f(WHEEL, "--load", 0.0, 1e6),
        f(WHEEL, "--slip", -1.0, 1.0),
        double(f(&["view", "a.csv"], "--at-s", 0.0, 1e9)),
        double(f(&["view", "a.csv"], "--hold-s", 0.0, 86_400.0)),
        double(pos(&["calibrate"], "--max-rms-m", 1.0)),
        int(&["locate", "dir:x"], "--threads", 1.0, 256.0),
        f(DRIVE, "--rate-hz", 0.5, 100.0),
        pos(DRIVE, "--carrot-m", 100.0),
        pos(DRIVE, "--alpha-s", 100.0),
        f(DRIVE, "--cruise-mps", 0.01, 10.0),
    ];

    /// Parse the command line with `opt=value` and check it against the spec: accepted exactly
    /// when the value is in range, and the error names the option.
    fn check(a: &Accepts, value: &str) -> Result<(), String> {
        let mut argv = vec!["hfta"];
        argv.extend(a.cmd);
        // Wheel needs both of its numbers; give the other one a valid value.
        let other = match a.opt {
            "--load" => Some(["--slip", "0.1"]),
            "--slip" => Some(["--load", "100"]),
            _ => None,
        };
        argv.extend(other.iter().flatten());
        let arg = format!("{}={value}", a.opt);
        argv.push(&arg);
        let parsed = Cli::try_parse_from(&argv);
        let at = |x: f64| if a.single { x as f32 as f64 } else { x };
        let v: Option<f64> = value.parse().ok().map(at).filter(|v: &f64| v.is_finite());
        let in_range = v.is_some_and(|v| {
            (if a.open { v > at(a.lo) } else { v >= at(a.lo) })
                && v <= at(a.hi)
                && (!a.int || (v.fract() == 0.0 && !value.contains(['.', 'e'])))
        });
        match (parsed, in_range) {
            (Ok(_), true) => Ok(()),
            (Err(e), false) if e.to_string().contains(a.opt) => Ok(()),
            (Err(e), false) => Err(format!("{arg}: the error does not name {}: {e}", a.opt)),
            (Ok(_), false) => Err(format!("{arg}: accepted, out of range")),
            (Err(e), true) => Err(format!("{arg}: refused, in range: {e}")),
        }
    }

    #[test]
    fn every_numeric_option_refuses_extremes_naming_itself() {
        let extremes = [
            "0",
            "-1",
            "nan",
            "inf",
            "-inf",
            "1e-9",
            "1e30",
            "-1e30",
            "1",
            "2",
            "0.5",
            "99999999999999999999",
            "",
            "x",
        ];
        for a in SPEC {
            for v in extremes {
                check(a, v).unwrap();
            }
            // Each end of the range, and just beyond it.
            for v in [a.lo, a.hi] {
                for w in [v, v - 1e-3 * v.abs().max(1.0), v + 1e-3 * v.abs().max(1.0)] {
                    let s = if a.int {
                        format!("{}", w.round() as i64)
                    } else {
                        format!("{w}")
                    };
                    check(a, &s).unwrap();
                }
            }
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 400, failure_persistence: None, .. ProptestConfig::default() })]

        /// Any number, on any option: accepted exactly when in range.
        #[test]
        fn any_number_on_any_option(k in 0..SPEC.len(), v in prop::num::f64::ANY, i in -100_000i64..2_000_000) {
            let a = &SPEC[k];
            let s = if a.int { i.to_string() } else { format!("{v}") };
            prop_assert!(check(a, &s).is_ok(), "{}", check(a, &s).unwrap_err());
        }
    }
}
