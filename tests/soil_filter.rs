//! The soil filter against synthetic drives whose truth is known: the rover driven on the
//! rollouts' plant over a world whose soil is not the map's (at a finer step than the
//! filter's, its poses observed with noise at the drive loop's rate), the filter fed the
//! observations as the drive feeds it. It must converge to ground that explains the motion it
//! has not seen yet, and stay put where the ground is the map's.

use bytemuck::Zeroable;
use hfta::learn::{FilterSettings, Sample, SoilFilter, Update};
use hfta::pose::Pose2;
use hfta::rollout::kernel::types::State;
use hfta::rollout::{BatchSpec, Plant, Rover};
use hfta::terrain::{SoilLibrary, SoilParams, Terrain};
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};

fn mars_yard() -> Terrain {
    Terrain::load("terrains/mars-yard.toml").expect("mars-yard loads")
}

/// Every class of `t` driven as `soil`.
fn all_as(t: &Terrain, soil: &SoilParams) -> Terrain {
    let mut w = t.clone();
    w.soils = vec![soil.clone(); t.soils.len()];
    w
}

fn library() -> Vec<SoilParams> {
    SoilLibrary::builtin().classes().to_vec()
}

fn soil(name: &str) -> SoilParams {
    SoilLibrary::builtin()
        .get(name)
        .expect("a shipped soil")
        .clone()
}

/// A drive on `world`: the side wheels commanded through a gentle S on beach sand's part of
/// the yard (x 0.5..4, y 1..2), stepped at 0.01 s; observed every 0.11 s (the 9 Hz loop) with
/// pose noise `noise_m`. Returns every observation and the truth's energy at each.
fn drive(world: &Terrain, seconds: f64, noise_m: f64, seed: u64) -> Vec<Sample> {
    drive_from(world, [0.6, 1.5], seconds, noise_m, seed)
}

/// [`drive`] from `start` (world m), heading +x.
fn drive_from(
    world: &Terrain,
    start: [f32; 2],
    seconds: f64,
    noise_m: f64,
    seed: u64,
) -> Vec<Sample> {
    let rover = Rover::p3at();
    let spec = BatchSpec {
        dt: 0.01,
        ..Default::default()
    };
    let plant = Plant::new(world, &rover, &spec).expect("plant");
    let mut s = State {
        x: start[0],
        y: start[1],
        yaw: 0.0,
        ..State::zeroed()
    };
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let noise = Normal::new(0.0, noise_m.max(1e-12)).unwrap();
    let (mut e, mut out, mut t) = (0.0, Vec::new(), 0.0);
    let mut next_obs = 0.0;
    while t < seconds {
        let turn = 0.06 * (0.6 * t).cos();
        let (l, r) = ((0.35 - turn) as f32, (0.35 + turn) as f32);
        if t >= next_obs {
            next_obs += 0.11;
            out.push(Sample {
                t_s: t,
                pose: Pose2 {
                    x_m: s.x as f64 + noise.sample(&mut rng),
                    y_m: s.y as f64 + noise.sample(&mut rng),
                    yaw_rad: s.yaw as f64,
                },
                wheels_mps: [s.u[0] as f64, s.u[2] as f64],
                energy_j: Some(e),
                stalled: false,
            });
        }
        let Some(ph) = plant.step_sides(0, &mut s, l, r) else {
            panic!("the drive stopped at {t:.2} s: {:?} {s:?}", s.status)
        };
        e += ph.power_w as f64 * 0.01;
        t += 0.01;
    }
    out
}

/// Feed `obs` to the filter as the drive does: every second, the samples so far.
fn feed(f: &mut SoilFilter, obs: &[Sample], until_s: f64) -> Vec<Update> {
    let mut ups = Vec::new();
    feed_each(f, obs, until_s, |_, u| ups.push(u));
    ups
}

/// [`feed`], handing the filter and each update to `after` as it is made.
fn feed_each(
    f: &mut SoilFilter,
    obs: &[Sample],
    until_s: f64,
    mut after: impl FnMut(&SoilFilter, Update),
) {
    let mut next = 1.0;
    for (k, o) in obs.iter().enumerate() {
        if o.t_s > until_s {
            break;
        }
        if o.t_s >= next {
            next += 1.0;
            let u = f.update(&obs[..=k]);
            after(f, u);
        }
    }
}

/// Energy the plant under `soils` (one per class of `map`) predicts for the drive's wheels from
/// its observation at `from_s` to its end, replayed as the filter replays (an independent
/// number: the truth's energy over the same span is the observations' own).
fn predicted_energy(map: &Terrain, soils: &[SoilParams], obs: &[Sample], from_s: f64) -> f64 {
    predicted_energy_of_samples(map, soils, 1, obs, from_s)
}

fn observed_energy(obs: &[Sample], from_s: f64) -> f64 {
    let k = obs.iter().position(|o| o.t_s >= from_s).unwrap();
    obs.last().unwrap().energy_j.unwrap() - obs[k].energy_j.unwrap()
}

#[test]
fn on_dry_sand_where_the_map_says_beach_sand_it_learns_ground_that_predicts_the_rest() {
    let map = mars_yard();
    let world = all_as(&map, &soil("dry-sand"));
    let obs = drive(&world, 16.0, 0.003, 1);
    let mut f =
        SoilFilter::new(&map, &Rover::p3at(), &library(), FilterSettings::default()).unwrap();
    let ups = feed(&mut f, &obs, 8.0);
    assert!(
        ups.iter()
            .filter(|u| matches!(u, Update::Updated { .. }))
            .count()
            >= 5,
        "{ups:?}"
    );
    let est = f.estimate();
    let table = f.soil_table(1, 0);
    let truth = observed_energy(&obs, 8.0);
    let learned = predicted_energy(&map, &table, &obs, 8.0);
    let on_map = predicted_energy(&map, &map.soils, &obs, 8.0);
    // The map's soil misses the rest of the drive by far more than the learned one.
    let gap = |p: f64| (p - truth).abs() / truth;
    eprintln!(
        "dry sand: truth {truth:.1} J, map {on_map:.1} J, learned {learned:.1} J; {}",
        est.classes[0].line()
    );
    assert!(gap(on_map) > 0.2, "map {on_map} truth {truth}");
    assert!(
        gap(learned) < 0.1,
        "learned {learned} truth {truth}: {:?}",
        est.classes[0]
    );
}

#[test]
fn on_ground_that_is_the_map_it_stays_put() {
    let map = mars_yard();
    let obs = drive(&map, 12.0, 0.003, 2);
    let mut f =
        SoilFilter::new(&map, &Rover::p3at(), &library(), FilterSettings::default()).unwrap();
    feed(&mut f, &obs, 12.0);
    let est = f.estimate();
    let c = &est.classes[0];
    assert_eq!(c.class, "beach-sand");
    assert!(c.updates >= 5, "{c:?}");
    let nominal = &map.soils[0];
    // The learned soil predicts the map's motion as the map does.
    let table = f.soil_table(1, 0);
    let truth = observed_energy(&obs, 6.0);
    let learned = predicted_energy(&map, &table, &obs, 6.0);
    assert!(
        (learned - truth).abs() / truth < 0.05,
        "learned {learned} truth {truth} {c:?}"
    );
    assert!(
        (c.mean.phi_rad - nominal.phi_rad).abs() < 4f32.to_radians(),
        "{c:?} against {nominal:?}"
    );
}

#[test]
fn on_firm_ground_the_map_calls_sand_it_settles_on_firm_ground() {
    let map = mars_yard();
    let world = all_as(&map, &soil("wood-board"));
    let obs = drive(&world, 12.0, 0.003, 3);
    let mut f =
        SoilFilter::new(&map, &Rover::p3at(), &library(), FilterSettings::default()).unwrap();
    feed(&mut f, &obs, 8.0);
    let table = f.soil_table(1, 0);
    let truth = observed_energy(&obs, 8.0);
    let learned = predicted_energy(&map, &table, &obs, 8.0);
    let on_map = predicted_energy(&map, &map.soils, &obs, 8.0);
    assert!(on_map > 1.2 * truth, "map {on_map} truth {truth}");
    assert!(
        (learned - truth).abs() / truth < 0.1,
        "learned {learned} truth {truth}"
    );
}

/// The mean energy of `samples` soil samples of `table` replayed over the drive's wheels from
/// its observation at `from_s` to its end ([`predicted_energy`] for each sample).
fn predicted_energy_of_samples(
    map: &Terrain,
    table: &[SoilParams],
    samples: usize,
    obs: &[Sample],
    from_s: f64,
) -> f64 {
    let plant = Plant::new(
        map,
        &Rover::p3at(),
        &BatchSpec {
            dt: 0.02,
            ..Default::default()
        },
    )
    .unwrap()
    .with_soils(table);
    let k = obs.iter().position(|o| o.t_s >= from_s).unwrap();
    (0..samples)
        .map(|j| hfta::learn::replay::replay(&plant, j as u32, &obs[k..]).energy_j)
        .sum::<f64>()
        / samples as f64
}

#[test]
fn on_firm_ground_the_energy_sigma_it_learns_tightens_and_its_samples_predict_the_rest() {
    // Wood board where the map says sand: a 2 s window costs under 2 J, where the default
    // sigma's 0.5 J floor leaves the energy little say, and a k_phi that is too high with a K
    // that is too low explains the poses as well. Six drives (seeds 1-6), learnt for 8 s; the
    // next 7 s predicted as a drive predicts the rest, the mean of 4 posterior samples; the
    // sigma learnt from the windows against the sigma as set (medians 1.0% and 2.0% at 256
    // particles; 1.1% and 5.7% at 64).
    let map = mars_yard();
    let world = all_as(&map, &soil("wood-board"));
    let (mut learnt, mut fixed, mut scales) = (Vec::new(), Vec::new(), Vec::new());
    for seed in 1..=6u64 {
        let obs = drive(&world, 15.0, 0.003, seed);
        let truth = observed_energy(&obs, 8.0);
        for energy_noise_learnt in [true, false] {
            let st = FilterSettings {
                energy_noise_learnt,
                seed,
                ..Default::default()
            };
            let mut f = SoilFilter::new(&map, &Rover::p3at(), &library(), st).unwrap();
            feed(&mut f, &obs, 8.0);
            let rest = predicted_energy_of_samples(&map, &f.soil_table(4, 1), 4, &obs, 8.0);
            let off = (rest - truth).abs() / truth;
            if energy_noise_learnt {
                learnt.push(off);
                scales.push(f.estimate().classes[0].energy_noise_scale);
            } else {
                fixed.push(off);
            }
        }
    }
    let median = |v: &[f64]| {
        let mut v = v.to_vec();
        v.sort_by(f64::total_cmp);
        0.5 * (v[v.len() / 2 - 1] + v[v.len() / 2])
    };
    eprintln!(
        "firm ground, the rest's energy off: learnt sigma {:.3?} (scales {:.2?}), as set {:.3?}",
        learnt, scales, fixed
    );
    assert!(median(&scales) < 0.6, "{scales:?}");
    assert!(
        median(&learnt) < 0.03 && median(&learnt) < 0.6 * median(&fixed),
        "learnt {learnt:.3?}, as set {fixed:.3?}"
    );
}

#[test]
fn windows_without_travel_or_with_a_stall_are_skipped_and_say_why() {
    let map = mars_yard();
    let mut f =
        SoilFilter::new(&map, &Rover::p3at(), &library(), FilterSettings::default()).unwrap();
    let still: Vec<Sample> = (0..20)
        .map(|k| Sample {
            t_s: k as f64 * 0.1,
            pose: Pose2 {
                x_m: 1.0,
                y_m: 1.5,
                yaw_rad: 0.0,
            },
            wheels_mps: [0.0, 0.0],
            energy_j: None,
            stalled: false,
        })
        .collect();
    assert_eq!(f.update(&still), Update::Skipped("too little travel"));
    let mut stalled = still.clone();
    stalled[15].stalled = true;
    assert_eq!(f.update(&stalled), Update::Skipped("a motor stalled"));
    assert_eq!(f.update(&[]), Update::Skipped("no samples"));
    let e = f.estimate();
    assert_eq!((e.windows_used, e.windows_skipped), (0, 3));
}

#[test]
fn a_class_no_window_updated_is_sampled_around_its_map_soil() {
    let map = mars_yard();
    let obs = drive(&map, 8.0, 0.003, 3);
    let mut f =
        SoilFilter::new(&map, &Rover::p3at(), &library(), FilterSettings::default()).unwrap();
    feed(&mut f, &obs, 8.0);
    let est = f.estimate();
    assert!(est.classes[0].updates > 0, "the drive is on beach sand");
    let n = map.soils.len();
    let table = f.soil_table(16, 5);
    for (c, cls) in est.classes.iter().enumerate().skip(1) {
        assert_eq!(cls.updates, 0, "{} is never driven", cls.class);
        let m = &map.soils[c];
        assert_eq!(table[c], *m, "sample 0 of {} is its map soil", cls.class);
        for row in table.chunks(n).skip(1) {
            // The batch's soil-sample spread (log-normal sigma 0.3 on the moduli, 8% on
            // tan phi): within four sigmas, where the prior's other library soils are not.
            let s = &row[c];
            let r = (s.k_phi / m.k_phi).ln().abs();
            assert!(
                r < 1.2,
                "{}: k_phi {} against {}",
                cls.class,
                s.k_phi,
                m.k_phi
            );
            let t = (s.phi_rad.tan() / m.phi_rad.tan() - 1.0).abs();
            assert!(
                t <= 0.32,
                "{}: phi {} against {}",
                cls.class,
                s.phi_rad,
                m.phi_rad
            );
        }
    }
}

#[test]
fn a_class_learnt_from_fewer_windows_than_asked_is_left_out_of_the_settled_table() {
    let map = mars_yard();
    let world = all_as(&map, &soil("dry-sand"));
    let obs = drive(&world, 8.0, 0.003, 5);
    let mut f =
        SoilFilter::new(&map, &Rover::p3at(), &library(), FilterSettings::default()).unwrap();
    assert!(
        f.settled_table(&f.soil_table(4, 5), 5, 3).is_none(),
        "no class is learnt before a window"
    );
    let n = map.soils.len();
    let mut seen_young = false;
    // Fed as the drive feeds it, window by window, so that the counts pass through 1 and 2.
    feed_each(&mut f, &obs, 8.0, |f, _| {
        let updates = f.estimate().classes[0].updates;
        let learnt = f.soil_table(4, 5);
        let settled = f.settled_table(&learnt, 5, 3);
        match updates {
            0 => assert!(settled.is_none()),
            1 | 2 => {
                seen_young = true;
                let settled = settled.expect("beach sand has fewer than 3 windows");
                assert_eq!(settled.young, vec![("beach-sand".to_string(), updates)]);
                let table = settled.table;
                // Sampled as no window had updated it: sample 0 is the map's beach sand, where
                // the posterior's own table has the learnt (dry) ground.
                assert_eq!(table[0], map.soils[0]);
                assert!(
                    learnt[0].k_phi != map.soils[0].k_phi,
                    "the posterior has moved off the map's beach sand"
                );
                assert_eq!(table.len(), learnt.len());
                // Every other class is sampled alike in both, row for row; beach sand's
                // other rows within the batch's scatter of its map soil.
                for (k, (row, learnt_row)) in table.chunks(n).zip(learnt.chunks(n)).enumerate() {
                    assert_eq!(row[1..], learnt_row[1..], "sample {k}");
                    let r = (row[0].k_phi / map.soils[0].k_phi).ln().abs();
                    assert!(r < 1.2, "sample {k}: k_phi {}", row[0].k_phi);
                }
            }
            _ => assert!(settled.is_none(), "{updates} windows are enough"),
        }
    });
    assert!(seen_young, "the drive passed through one and two windows");
    assert!(
        f.estimate().classes[0].updates >= 3,
        "and on to three or more"
    );
}

/// The rough field's scale of height error (3 cm RMS at 1 m), drawn on the map for the world
/// with a seed of the world's own.
fn bumps() -> hfta::terrain::height_error::HeightError {
    hfta::terrain::height_error::HeightError {
        sigma_m: 0.03,
        correlation_m: 1.0,
    }
}

#[test]
fn bumps_the_map_lacks_are_learnt_as_soil_less_when_the_map_declares_its_height_error() {
    // The rough field's roams-sand from (2, 8) along +x, where the shipped field-hidden world's
    // height error misled the filter in its first windows: 20 worlds whose soil is the map's,
    // each with a height error of that size (seeds 1-20), the estimate after three windows
    // (3.5 s), as a re-ranking would read it. One draw of bumps can put the soil anywhere;
    // what must hold is that over the worlds, declaring the map's error keeps the learnt k_phi
    // nearer the map's, in the RMS and in the worst world. (Undeclared, the energy sigma the
    // filter learns widens where bumps make the windows disagree, which keeps k_phi a little
    // nearer than the sigma as set does, as the line printed says.)
    let map = Terrain::load("terrains/rough-field.toml").expect("rough-field loads");
    let roams = map
        .soils
        .iter()
        .position(|s| s.name == "roams-sand")
        .unwrap();
    let ln_off = |k: f64| (k / map.soils[roams].k_phi as f64).ln().abs();
    let (mut without, mut with, mut as_set) = (Vec::new(), Vec::new(), Vec::new());
    for seed in 1u64..=20 {
        let mut world = map.clone();
        hfta::terrain::height_error::add_height_error(&mut world.height, &bumps(), seed);
        let obs = drive_from(&world, [2.0, 8.0], 3.6, 0.003, seed);
        let learnt = |height_error, energy_noise_learnt| {
            let st = FilterSettings {
                height_error,
                energy_noise_learnt,
                ..Default::default()
            };
            let mut f = SoilFilter::new(&map, &Rover::p3at(), &library(), st).unwrap();
            feed(&mut f, &obs, 3.5);
            let c = f.estimate().classes[roams].clone();
            assert!(c.updates >= 2, "seed {seed}: {c:?}");
            ln_off(c.mean.k_phi as f64)
        };
        without.push(learnt(None, true));
        with.push(learnt(Some(bumps()), true));
        as_set.push(learnt(None, false));
    }
    let rms = |v: &[f64]| (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt();
    let max = |v: &[f64]| v.iter().copied().fold(0.0, f64::max);
    eprintln!(
        "|ln k_phi / map's|: RMS {:.3} without, {:.3} with; worst {:.3} without, {:.3} with; \
         without and the energy sigma as set: RMS {:.3}, worst {:.3}",
        rms(&without),
        rms(&with),
        max(&without),
        max(&with),
        rms(&as_set),
        max(&as_set)
    );
    assert!(
        rms(&with) < 0.7 * rms(&without) && max(&with) < max(&without),
        "without: {without:.3?}\nwith: {with:.3?}"
    );
}
