//! The learner's options of `hfta drive` (`--learn`, `--map`, `--replan`, `--backend`,
//! `--height-error`), and the parser of a map's declared height error, which `validate` takes
//! too.

/// The learner's options of `hfta drive`.
#[derive(clap::Args, Debug)]
pub struct DriveLearnArgs {
    /// Learn the ground while driving: the soil under the wheels identified from the robot's
    /// motion, logged (CSV, MCAP `/soil_estimate`, metrics), the rest predicted after 2 m (the
    /// yard frame must be the map's: no `--yard-offset`).
    #[arg(long, conflicts_with = "yard_offset")]
    pub learn: bool,
    /// The map the path was planned on, for `--learn` (default: the plan's terrain).
    #[arg(long)]
    pub map: Option<String>,
    /// With `--learn`, re-rank from where the rover stands at 1 Hz: `auto` switches to a path
    /// that beats the rest by 10%, `ask` proposes it in the view (y accepts, n refuses).
    #[arg(long, value_enum, default_value = "off", requires = "learn")]
    pub replan: hfta::replan::ReplanMode,
    /// With `--replan`, where the re-rankings' rollouts run.
    #[arg(long, value_enum, default_value = "cpu", requires = "learn")]
    pub backend: hfta::rollout::backend::BackendChoice,
    /// With `--learn`, the map's vertical accuracy `SIGMA_M[,CORR_M]` (an RMS and a correlation
    /// length, default 1 m, as a DEM's metadata states them): the filter learns the soil
    /// allowing for bumps of that size the map lacks, and the rest's prediction pays for them.
    #[arg(long, value_parser = height_error, requires = "learn")]
    pub height_error: Option<hfta::terrain::height_error::HeightError>,
}

/// `--height-error SIGMA_M[,CORR_M]`: a map's vertical accuracy, an RMS of 0-1 m (exclusive
/// of 0) and a correlation length of 0.01-100 m (default 1 m); the map's cell bounds the
/// correlation further where the map is read.
pub fn height_error(s: &str) -> Result<hfta::terrain::height_error::HeightError, String> {
    let mut it = s.split(',');
    let sigma = it.next().unwrap_or("");
    let corr = it.next();
    if it.next().is_some() {
        return Err(format!("expected SIGMA_M or SIGMA_M,CORR_M, got `{s}`"));
    }
    let sigma_m: f32 = super::numbers::number(sigma.trim())?;
    if !(sigma_m > 0.0 && sigma_m <= 1.0) {
        return Err(format!(
            "the RMS SIGMA_M: expected more than 0 and at most 1 m, got {sigma_m}"
        ));
    }
    let correlation_m: f32 = match corr {
        None => 1.0,
        Some(c) => super::numbers::number(c.trim())?,
    };
    if !(0.01..=100.0).contains(&correlation_m) {
        return Err(format!(
            "the correlation CORR_M: expected 0.01 to 100 m, got {correlation_m}"
        ));
    }
    Ok(hfta::terrain::height_error::HeightError {
        sigma_m,
        correlation_m,
    })
}
