//! `hfta wheel`: one wheel of the SWS-1 model, for looking at the numbers.

use anyhow::Context;

use hfta::rollout::Rover;
use hfta::rollout::kernel::wheel::{SoilGpu, operating_point};
use hfta::terrain::SoilLibrary;

/// Arguments of `hfta wheel`.
#[derive(clap::Args, Debug)]
pub struct WheelArgs {
    /// Soil class of terrains/soils.toml.
    #[arg(long)]
    soil: String,
    /// Normal load, N.
    #[arg(long, value_parser = super::numbers::within::<f32>(0.0, 1e6))]
    load: f32,
    /// Slip ratio in [-1, 1] (negative: skidding/braking).
    #[arg(long, value_parser = super::numbers::within::<f32>(-1.0, 1.0), allow_hyphen_values = true)]
    slip: f32,
    /// Rover whose wheel to use (preset or TOML).
    #[arg(long, default_value = "rocky8")]
    rover: String,
}

pub fn run(a: WheelArgs) -> anyhow::Result<()> {
    let lib = SoilLibrary::builtin();
    let soil = lib.get(&a.soil).with_context(|| {
        format!(
            "unknown soil `{}`; known: {}",
            a.soil,
            lib.names().join(", ")
        )
    })?;
    let rover = Rover::load(&a.rover)?;
    let sg = SoilGpu::from(soil);
    let op = operating_point(
        &sg,
        a.load,
        a.slip,
        rover.wheel_radius_m,
        rover.wheel_width_m,
    );
    let (c, h, net) = (op.contact, op.thrust_n, op.net_thrust_n);
    println!(
        "wheel        {} x {} m ({}), load {:.1} N, slip {:.3}",
        2.0 * rover.wheel_radius_m,
        rover.wheel_width_m,
        rover.name,
        a.load,
        a.slip
    );
    println!("soil         {} ({})", soil.name, soil.source);
    println!("sinkage      {:.2} mm", c.sinkage_m * 1e3);
    println!("contact L    {:.2} mm", c.length_m * 1e3);
    println!(
        "compaction   R_c = {:.2} N ({:.3} W)",
        c.resistance_n,
        c.resistance_n / a.load.max(1e-6)
    );
    println!(
        "capacity     S = {:.2} N ({:.3} W)",
        c.capacity_n,
        c.capacity_n / a.load.max(1e-6)
    );
    println!(
        "thrust       H = {:.2} N ({:.3} W), net of R_c {:.2} N",
        h,
        h / a.load.max(1e-6),
        net
    );
    println!("torque       tau = r H = {:.3} N m", op.torque_nm);
    println!(
        "climb limit  {:.1} deg (net thrust at this slip / load)",
        op.climb_limit_deg
    );
    Ok(())
}
