//! How goodness is split into triage classes: the thresholds a manifest (`triage = "pct:20,80"`)
//! or the command line asks for. The terrain holds them and the maps ([`super::maps`]) apply
//! them; this file needs neither, so both can name it.

use serde::{Deserialize, Serialize};

/// How goodness is turned into triage classes.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum TriageThresholds {
    /// Percentiles of the map's finite goodness values (thesis: 20 and 80). Ties (within
    /// 1e-3) go up, so a uniform map is all traversable.
    Percentile {
        /// Below this percentile: not traversable.
        lo: f32,
        /// At or above this percentile: traversable.
        hi: f32,
    },
    /// Absolute goodness values.
    Absolute {
        /// Below: not traversable.
        lo: f32,
        /// At or above: traversable.
        hi: f32,
    },
    /// From the goodness limits (the rover's): not traversable where any term reaches its
    /// limit (goodness 0: steeper than the slope limit, rougher, a higher step), traversable
    /// at or above the goodness of half the slope limit, unknown between. What holds on real
    /// ground, where percentiles of goodness say nothing; the default of a DEM.
    Limits,
}

impl Default for TriageThresholds {
    fn default() -> Self {
        Self::Percentile { lo: 20.0, hi: 80.0 }
    }
}

impl std::str::FromStr for TriageThresholds {
    type Err = String;
    /// `pct:20,80`, `abs:0.3,0.7` or `limits`.
    fn from_str(s: &str) -> Result<Self, String> {
        if s.trim() == "limits" {
            return Ok(Self::Limits);
        }
        let (kind, rest) = s
            .split_once(':')
            .ok_or("expected `pct:LO,HI`, `abs:LO,HI` or `limits`")?;
        let (lo, hi) = rest.split_once(',').ok_or("expected two numbers LO,HI")?;
        let lo: f32 = lo
            .trim()
            .parse()
            .map_err(|_| format!("`{lo}` is not a number"))?;
        let hi: f32 = hi
            .trim()
            .parse()
            .map_err(|_| format!("`{hi}` is not a number"))?;
        if !(lo <= hi) {
            return Err("LO must not exceed HI".into());
        }
        match kind {
            "pct" if (0.0..=100.0).contains(&lo) && hi <= 100.0 => Ok(Self::Percentile { lo, hi }),
            "abs" if (0.0..=1.0).contains(&lo) && hi <= 1.0 => Ok(Self::Absolute { lo, hi }),
            _ => Err("pct takes 0..100, abs takes 0..1".into()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_both_forms_and_refuses_reversed_bounds() {
        let abs: TriageThresholds = "abs:0.1,0.9".parse().unwrap();
        assert_eq!(abs, TriageThresholds::Absolute { lo: 0.1, hi: 0.9 });
        let pct: TriageThresholds = "pct:20,80".parse().unwrap();
        assert_eq!(pct, TriageThresholds::default());
        assert!("pct:90,10".parse::<TriageThresholds>().is_err());
        assert_eq!("limits".parse(), Ok(TriageThresholds::Limits));
    }
}
