//! Arguments shared by several subcommands.

use anyhow::Context;

use hfta::terrain::maps::{GoodnessParams, Maps};
use hfta::terrain::open::{MapOptions, TerrainSource};
use hfta::terrain::{Terrain, TriageThresholds};

/// Where the terrain comes from: every command that takes a terrain flattens these.
#[derive(clap::Args, Debug, Clone)]
pub struct TerrainArgs {
    /// Terrain manifest path, or the name of a shipped terrain (see `terrains/`).
    pub terrain: String,
    /// Cut a DEM terrain to `X0,Y0,X1,Y1` before resampling, in the DEM's own coordinates
    /// (easting/northing or lon/lat with GeoKeys, else the file's metres).
    #[arg(long, value_parser = super::points::window, allow_hyphen_values = true)]
    pub window: Option<[f64; 4]>,
}

/// How the goodness and triage maps are made: every command that computes maps flattens these.
#[derive(clap::Args, Debug, Clone)]
pub struct MapsArgs {
    /// Triage thresholds: `pct:LO,HI` (percentiles; the thesis's 20,80), `abs:LO,HI`, or
    /// `limits` (the rover's: not traversable at a limit, traversable under half the slope
    /// limit). Default: the manifest's `triage`, else pct:20,80 on a generated terrain and
    /// `limits` on a DEM.
    #[arg(long)]
    pub triage: Option<TriageThresholds>,
    /// Half-width of the square plane-fit window behind the goodness map, metres.
    #[arg(long, value_parser = super::numbers::positive::<f32>(1e6), default_value_t = 0.4)]
    pub footprint_m: f32,
}

impl TerrainArgs {
    /// The terrain these options name, with the soil override `soil` (`--soil` of the
    /// commands that roll out).
    pub fn source(&self, soil: Option<&str>) -> TerrainSource {
        TerrainSource {
            spec: self.terrain.clone(),
            window: self.window,
            soil: soil.map(str::to_string),
        }
    }

    /// Open the terrain (`footprint_m`: the goodness map's, where the command makes maps),
    /// printing its notes on stderr.
    pub fn open(&self, soil: Option<&str>, footprint_m: Option<f32>) -> anyhow::Result<Terrain> {
        let o = self.source(soil).open(footprint_m)?;
        for n in &o.notes {
            eprintln!("terrain {}: {n}", o.terrain.name);
        }
        Ok(o.terrain)
    }
}

impl MapsArgs {
    /// The map options these set.
    pub fn options(&self) -> MapOptions {
        MapOptions {
            triage: self.triage,
            goodness: GoodnessParams {
                footprint_radius_m: self.footprint_m,
                ..Default::default()
            },
        }
    }

    /// Open `terrain` and compute its maps, reporting time on stderr (`map`, `path`).
    pub fn open_with_maps(&self, terrain: &TerrainArgs) -> anyhow::Result<(Terrain, Maps)> {
        let t0 = std::time::Instant::now();
        let t = terrain.open(None, Some(self.footprint_m))?;
        let m = self.options().maps(&t)?;
        eprintln!(
            "terrain {}: {} x {} cells of {} m, {} soil classes; maps in {:.0} ms (triage goodness thresholds {:.3} / {:.3})",
            t.name,
            t.height.nx,
            t.height.ny,
            t.height.cell_m,
            t.soils.len(),
            t0.elapsed().as_secs_f64() * 1e3,
            m.thresholds.0,
            m.thresholds.1
        );
        Ok((t, m))
    }
}

/// Write JSON atomically, with a clear error.
/// Figure options shared by the commands that draw.
#[derive(clap::Args, Debug, Clone, Copy)]
pub struct FigureArgs {
    /// Also write every figure as SVG next to its PNG (same name, `.svg`).
    #[arg(long)]
    pub svg: bool,
}

impl FigureArgs {
    /// Save `fig` to `png` (and its SVG) and print what was written, with `what` it shows.
    pub fn save(
        &self,
        fig: &impl hfta::viz::figure::Figure,
        png: &std::path::Path,
        what: &str,
    ) -> anyhow::Result<()> {
        let files = hfta::viz::figure::save(fig, png, self.svg)?;
        let names: Vec<String> = files.iter().map(|f| f.display().to_string()).collect();
        println!("wrote {} ({what})", names.join(" and "));
        Ok(())
    }
}

pub fn write_json<T: serde::Serialize>(path: &std::path::Path, v: &T) -> anyhow::Result<()> {
    hfta::io::write_json_atomic(path, v)
        .with_context(|| format!("{}: cannot write", path.display()))
}

/// Rollout options shared by `rank`, `plan` and `bench`.
#[derive(clap::Args, Debug, Clone)]
pub struct RolloutArgs {
    /// Rover preset (rocky8, p3at) or a rover TOML with `base = "..."` and overrides (default:
    /// rocky8; p3at for `validate`, which drives the simulated Pioneer).
    #[arg(long)]
    pub rover: Option<String>,
    /// Simulation time step, s (default: the batch's, 0.05, chosen by `hfta bench --dt-study`;
    /// README "Time step").
    #[arg(long, value_parser = super::numbers::within::<f32>(0.001, 0.1), default_value_t = hfta::rollout::BatchSpec::default().dt)]
    pub dt: f32,
    /// Soil samples per candidate (soil uncertainty); 1 = nominal soil only.
    #[arg(long, value_parser = super::numbers::count(1, hfta::rollout::MAX_ROLLOUTS as u64), default_value_t = 1)]
    pub soil_samples: usize,
    /// Seed of the soil samples.
    #[arg(long, default_value_t = 7)]
    pub soil_seed: u64,
    /// The follower's law: `carrot` (fixed radius, eq. 5) or `adaptive` (radius alpha |v|,
    /// eq. 6).
    #[arg(long, value_enum, default_value_t = Law::Carrot)]
    pub law: Law,
    /// Shorthand for `--law adaptive`.
    #[arg(long, conflicts_with = "law")]
    pub adaptive: bool,
    /// Replace every cell's soil by this class (for example the yard "on wood").
    #[arg(long)]
    pub soil: Option<String>,
    /// Statistic to rank on.
    #[arg(long, value_enum, default_value_t = RankBy::Mean)]
    pub rank_by: RankBy,
    /// Weight of energy in the HFTA cost (path error gets 1 - this).
    #[arg(long, value_parser = super::numbers::within::<f32>(0.0, 1.0), default_value_t = 0.5)]
    pub energy_weight: f32,
    #[command(flatten)]
    pub backend: BackendArgs,
}

/// Which backend runs the rollouts.
#[derive(clap::Args, Debug, Clone)]
pub struct BackendArgs {
    /// Rollout backend: auto (a hardware GPU if present, else the CPU), cpu, or gpu (any
    /// wgpu adapter, software ones such as lavapipe included).
    #[arg(long, value_enum, default_value_t = BackendChoice::Auto)]
    pub backend: BackendChoice,
}

use hfta::rollout::backend::{Backend, BackendChoice};

impl BackendArgs {
    /// The chosen backend, acquired; what `auto` picked is said on stderr.
    pub fn select(&self) -> anyhow::Result<Backend> {
        let (backend, note) = Backend::select(self.backend)?;
        if let Some(note) = note {
            eprintln!("hfta: {note}");
        }
        Ok(backend)
    }
}

use hfta::control::follower::Law;
use hfta::rollout::cost::{CostWeights, RankBy};
use hfta::rollout::{Batch, BatchSpec, RolloutResult, Rover};

impl RolloutArgs {
    /// The rover asked for, else rocky8.
    pub fn rover(&self) -> anyhow::Result<Rover> {
        self.rover_or("rocky8")
    }

    /// The rover asked for, else the preset `default`.
    pub fn rover_or(&self, default: &str) -> anyhow::Result<Rover> {
        Ok(Rover::load(self.rover.as_deref().unwrap_or(default))?)
    }
    /// The law asked for (`--law`, or `--adaptive`).
    pub fn law(&self) -> Law {
        if self.adaptive {
            Law::Adaptive
        } else {
            self.law
        }
    }
    /// The batch settings these options set.
    pub fn spec(&self) -> BatchSpec {
        BatchSpec {
            dt: self.dt,
            soil_samples: self.soil_samples,
            soil_seed: self.soil_seed,
            spacing_m: 0.0,
            law: self.law(),
        }
    }
    /// The HFTA weights (`--energy-weight` is in 0..1 by its parser).
    pub fn weights(&self) -> CostWeights {
        CostWeights::energy_share(self.energy_weight)
    }
    /// Run a batch on the chosen backend; returns the results and the backend's description.
    pub fn run(&self, batch: &Batch) -> anyhow::Result<(Vec<RolloutResult>, String)> {
        Ok(self.backend.select()?.run(batch, &mut |_, _| {})?)
    }

    /// The chosen backend, acquired.
    pub fn backend(&self) -> anyhow::Result<Backend> {
        self.backend.select()
    }

    /// The chosen backend, acquired on a thread of its own while the caller goes on (the kernel
    /// for `rover`'s wheels compiled there); what `auto` picked lands in the note once the
    /// first batch has waited for it.
    pub fn backend_spawned(&self, rover: &Rover) -> (Backend, hfta::rollout::backend::Note) {
        Backend::spawn(self.backend.backend, Some(rover.wheels_b.len() as u32))
    }
}

/// Write a GeoJSON value (`hfta::geojson`'s, or its error) atomically to `path` (the
/// `--geojson` of `plan` and `rank`) and say what went there.
pub fn write_geojson(
    path: &std::path::Path,
    v: Result<hfta::geojson::FeatureCollection, hfta::geojson::GeoJsonError>,
    what: &str,
) -> anyhow::Result<()> {
    let v = v.with_context(|| format!("--geojson {}", path.display()))?;
    hfta::io::write_json_compact_atomic(path, &v)
        .with_context(|| format!("{}: cannot write", path.display()))?;
    println!("wrote {} ({what})", path.display());
    Ok(())
}

/// A map and, with a truth file, the truth world built on it (`hfta validate`, `sim-robot`,
/// `rank --truth`): the map is `terrain` when given (it must then be the one the file names),
/// else the file's, else `default`; with a truth file a soil override is refused (the file
/// says what the ground is). The truth file's one line is printed on stderr.
pub struct Worlds {
    pub map: Terrain,
    pub truth: Option<(hfta::yard::sim::truth::TruthWorld, Terrain)>,
}

impl Worlds {
    pub fn open(
        terrain: Option<&str>,
        default: Option<&str>,
        window: Option<[f64; 4]>,
        truth: Option<&std::path::Path>,
        soil: Option<&str>,
        footprint_m: Option<f32>,
    ) -> anyhow::Result<Self> {
        let truth = truth
            .map(hfta::yard::sim::truth::TruthWorld::load)
            .transpose()?;
        anyhow::ensure!(
            truth.is_none() || soil.is_none(),
            "--soil and --truth: the truth file says what the ground is; give one of them"
        );
        let spec = match (terrain, &truth, default) {
            (Some(t), _, _) => t.to_string(),
            (None, Some(w), _) => w.terrain.clone(),
            (None, None, Some(d)) => d.to_string(),
            (None, None, None) => {
                anyhow::bail!("TERRAIN: give a terrain (or --truth FILE, which names one)")
            }
        };
        let args = TerrainArgs {
            terrain: spec,
            window,
        };
        let map = args.open(soil, footprint_m)?;
        let Some(w) = truth else {
            return Ok(Self { map, truth: None });
        };
        let world = w.world(&map).map_err(|e| {
            anyhow::anyhow!(
                "terrain `{}` is not the map the truth file names (`{}`): {e}",
                args.terrain,
                w.terrain
            )
        })?;
        eprintln!("truth world {}: {}", w.path.display(), w.says);
        Ok(Self {
            map,
            truth: Some((w, world)),
        })
    }
}
