//! The thesis's HFTA results reproduced in kind with rocky8 on the calibrated Mars sand
//! (`roams-sand`, the soil of the thesis's ROAMS runs): Table 1 on the 2 m hemisphere and
//! Table 2 on the slopes, plus the traction limit on the climb.

use hfta::path::NamedPath;
use hfta::rollout::cost::{self, CostWeights, RankBy};
use hfta::rollout::{Batch, BatchSpec, Outcome, RolloutResult, Rover};
use hfta::terrain::Terrain;

fn roll(t: &Terrain, paths: &[NamedPath]) -> Vec<RolloutResult> {
    Batch::new(t, &Rover::rocky8(), paths, &BatchSpec::default())
        .unwrap()
        .run_cpu()
}

#[test]
fn table1_on_the_hemisphere() {
    let t = Terrain::load("hemisphere").unwrap();
    let paths = t.paths.clone();
    assert_eq!(paths.len(), 4);
    let r = roll(&t, &paths);
    let names: Vec<String> = paths.iter().map(|p| p.name.clone()).collect();
    let scores = cost::rank(&r, &names, 1, CostWeights::default(), RankBy::Mean);
    println!(
        "Table 1 (hemisphere, rocky8, roams-sand):\n{}",
        cost::table(&scores, 1)
    );
    for (k, x) in r.iter().enumerate() {
        assert_eq!(x.outcome, Outcome::Reached, "path{} {:?}", k + 1, x);
    }
    let e: Vec<f32> = r.iter().map(|x| x.energy_j).collect();
    let d: Vec<f32> = r.iter().map(|x| x.path_error_ms).collect();
    assert!(
        e[0] > e[1] && e[1] > e[2] && e[2] > e[3],
        "energy 1 > 2 > 3 > 4: {e:?}"
    );
    assert_eq!(
        scores[0].name, "path4",
        "path 4 (around the bump) ranks best"
    );
    for side in [1, 2] {
        for direct in [0, 3] {
            assert!(
                d[side] > d[direct],
                "side-slope path{} has more path error than path{}: {d:?}",
                side + 1,
                direct + 1
            );
        }
    }
}

fn slope(name: &str) -> RolloutResult {
    let t = Terrain::load(&format!("slope-{name}")).unwrap();
    let p = t.path("straight").unwrap().clone();
    roll(&t, &[p])[0]
}

#[test]
fn table2_on_the_slopes() {
    let names = [
        "up20", "up10", "flat", "down10", "down20", "roll5", "roll10", "roll15", "roll20",
    ];
    let r: Vec<RolloutResult> = names.iter().map(|n| slope(n)).collect();
    println!("Table 2 (slopes, rocky8, roams-sand):");
    println!(
        "{:<8} {:>10} {:>8} {:>8} {:>7}",
        "slope", "energy J", "J/m", "time s", "slip"
    );
    for (n, x) in names.iter().zip(&r) {
        println!(
            "{:<8} {:>10.1} {:>8.1} {:>8.1} {:>7.3}",
            n,
            x.energy_j,
            x.energy_j / x.dist_m,
            x.time_s,
            x.mean_slip
        );
        assert_eq!(x.outcome, Outcome::Reached, "{n}");
        let jpm = x.energy_j / x.dist_m;
        assert!(
            (1.0..=250.0).contains(&jpm),
            "{n}: {jpm} J/m outside the thesis's 1-250 J/m"
        );
    }
    let e = |n: &str| r[names.iter().position(|x| *x == n).unwrap()].energy_j;
    assert!(
        e("up20") > e("up10") && e("up10") > e("flat"),
        "climbing costs more the steeper"
    );
    assert!(
        e("down10") > e("flat") && e("down20") > e("flat"),
        "braking downhill costs energy"
    );
    assert!(e("up20") > e("down20"), "up 20 costs more than down 20");
    assert!(
        e("roll5") < e("roll10") && e("roll10") < e("roll15") && e("roll15") < e("roll20"),
        "side slopes cost more the steeper"
    );
}

#[test]
fn slip_rises_with_the_climb_and_the_rover_sticks_past_the_traction_limit() {
    let dir = tempfile::tempdir().unwrap();
    let paths = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("terrains/slopes.paths.json");
    let mut slips = Vec::new();
    for deg in [5, 10, 15, 20, 26] {
        let m = dir.path().join(format!("up{deg}.toml"));
        std::fs::write(
            &m,
            format!("name='up{deg}'\ncell_m=0.1\npaths='{}'\n[height.plane]\nsize_m=[14.0,6.0]\npitch_deg={deg}.0\nroll_deg=0.0\n[soil]\ndefault='roams-sand'\n", paths.display()),
        )
        .unwrap();
        let t = Terrain::load(m.to_str().unwrap()).unwrap();
        let r = roll(&t, &[t.path("straight").unwrap().clone()])[0];
        println!(
            "climb {deg:>2} deg: {:?}, mean slip {:.3}, {:.1} m",
            r.outcome, r.mean_slip, r.dist_m
        );
        slips.push((deg, r));
    }
    for w in slips.windows(2) {
        assert!(
            w[1].1.mean_slip > w[0].1.mean_slip,
            "slip rises with the climb: {} vs {} deg",
            w[0].0,
            w[1].0
        );
    }
    for (deg, r) in &slips[..4] {
        assert_eq!(r.outcome, Outcome::Reached, "{deg} deg");
    }
    let (_, steep) = slips[4];
    assert_eq!(
        steep.outcome,
        Outcome::Stuck,
        "26 deg is past the traction limit"
    );
    assert!(
        steep.mean_slip > 0.95,
        "stuck means ~100% slip: {}",
        steep.mean_slip
    );
}
