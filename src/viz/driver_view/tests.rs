//! The view's pictures checked against what is known without drawing: the mapping, the scale,
//! the readout's words.

use super::*;

fn px(pm: &Pixmap, x: i64, y: i64) -> Rgb {
    let i = 4 * (y as usize * pm.width() as usize + x as usize);
    [pm.data()[i], pm.data()[i + 1], pm.data()[i + 2]]
}

/// `c` at the pixel of `q` or one of its eight neighbours.
fn near(pm: &Pixmap, q: [f32; 2], c: Rgb) -> bool {
    let (x, y) = (q[0].round() as i64, q[1].round() as i64);
    (-1..=1).any(|dy| (-1..=1).any(|dx| px(pm, x + dx, y + dy) == c))
}

/// Pixels of colour `c` in the rectangle `[x0, y0, x1, y1)`.
fn count(pm: &Pixmap, r: [u32; 4], c: Rgb) -> usize {
    inked(pm, r, c, c)
}

/// Pixels in the rectangle `[x0, y0, x1, y1)` that are `c` laid over `bg` at an opacity of
/// one half or more (anti-aliased text is its colour blended over the background), to within
/// 3 in each channel.
fn inked(pm: &Pixmap, r: [u32; 4], c: Rgb, bg: Rgb) -> usize {
    let is_ink = |p: Rgb| {
        let k = (0..3)
            .max_by_key(|&k| (c[k] as i32 - bg[k] as i32).abs())
            .expect("three channels");
        let span = c[k] as f64 - bg[k] as f64;
        let a = if span == 0.0 {
            1.0
        } else {
            (p[k] as f64 - bg[k] as f64) / span
        };
        (0.5..=1.0).contains(&a)
            && (0..3).all(|j| {
                let want = a * c[j] as f64 + (1.0 - a) * bg[j] as f64;
                (p[j] as f64 - want).abs() <= 3.0
            })
    };
    (r[1]..r[3])
        .flat_map(|y| (r[0]..r[2]).map(move |x| (x, y)))
        .filter(|&(x, y)| is_ink(px(pm, x as i64, y as i64)))
        .count()
}

/// Text pixels of colour `c` in the panel rectangle `r`.
fn text_px(pm: &Pixmap, r: [u32; 4], c: Rgb) -> usize {
    inked(pm, r, c, colour::PANEL)
}

fn readout() -> Readout {
    Readout {
        speed_mps: 0.21,
        slip_m: 0.034,
        to_goal_m: Some(1.23),
        time_s: 12.3,
        energy_j: Some(45.0),
        predicted_time_s: Some(20.1),
        predicted_energy_j: Some(80.0),
        soil_lines: vec!["sand: c 1.2 +- 0.3 kPa".into()],
    }
}

#[test]
fn draws_path_rover_and_slip_where_the_mapping_says() {
    let path = [[0.0, 0.0], [2.0, 0.0], [2.0, 1.0]];
    let v = DriverView::around(&path, 0.5, 100.0);
    let pm = v.draw(&ViewState {
        pose: Some(Pose2::from_array([1.0, 0.3, 0.0])),
        carrot_r_m: 0.4,
        slip_m: [0.0, 0.04],
        breadcrumbs: &[[0.5, 0.1]],
        ..ViewState::of_path(&path)
    });
    let at = |p: [f32; 2]| px(&pm, p[0].round() as i64, p[1].round() as i64);
    assert_eq!(at(v.world_to_px([1.5, 0.0])), colour::PATH);
    assert_eq!(at(v.world_to_px([1.0, 0.3])), colour::ROVER);
    assert_eq!(
        at(v.world_to_px([1.0, 0.3 + 0.7 * SLIP_SCALE * 0.04])),
        colour::SLIP
    );
    assert_eq!(at(v.world_to_px([1.0, -0.3])), colour::BACKGROUND);
    assert_eq!(at([1.0, 1.0]), colour::BORDER);
    // The panel is right of the map: 3 m at 100 px/m plus the frame, then PANEL_W_PX.
    assert_eq!(v.map_width, 300 + 2 * BORDER_PX);
    assert_eq!(v.width, v.map_width + PANEL_W_PX);
    assert_eq!(at([v.map_width as f32 + 2.0, 3.0]), colour::PANEL);
}

#[test]
fn the_readout_is_written_in_the_panel_and_follows_its_numbers() {
    let path = [[0.0, 0.0], [2.0, 0.0]];
    let v = DriverView::around(&path, 0.5, 100.0);
    let o = v.readout_origin_px();
    // The block of the readout's six lines (five numbers, the soil heading and one soil line).
    let block = [
        o[0] as u32,
        o[1] as u32,
        v.width,
        (o[1] + 7 * LINE_PX) as u32,
    ];
    let bare = v.draw(&ViewState::of_path(&path));
    assert_eq!(
        text_px(&bare, block, colour::TEXT),
        0,
        "text without a readout"
    );
    let r = readout();
    let a = v.draw(&ViewState {
        readout: Some(&r),
        ..ViewState::of_path(&path)
    });
    let n_text = text_px(&a, block, colour::TEXT);
    assert!(n_text > 400, "{n_text} text pixels in the readout");
    let n_head = text_px(&a, block, colour::HEADING_TEXT);
    assert!(n_head > 10, "{n_head} pixels of the soil heading");
    // Each of the five number lines has text of its own.
    for k in 0..5 {
        let y = (o[1] + k * LINE_PX) as u32;
        let line = [block[0], y, block[2], y + LINE_PX as u32];
        assert!(text_px(&a, line, colour::TEXT) > 40, "line {k}");
    }
    // Other numbers, other pixels; the map is untouched by the readout.
    let r2 = Readout {
        speed_mps: 0.87,
        time_s: 48.6,
        energy_j: None,
        ..readout()
    };
    let b = v.draw(&ViewState {
        readout: Some(&r2),
        ..ViewState::of_path(&path)
    });
    let differ = |y0: i32| {
        (y0..y0 + LINE_PX).any(|y| {
            (block[0]..block[2]).any(|x| px(&a, x as i64, y as i64) != px(&b, x as i64, y as i64))
        })
    };
    assert!(differ(o[1]), "speed line unchanged");
    assert!(differ(o[1] + 3 * LINE_PX), "time line unchanged");
    assert!(differ(o[1] + 4 * LINE_PX), "energy line unchanged");
    assert!(
        !differ(o[1] + LINE_PX),
        "slip line changed with the same slip"
    );
    let same_map = (0..v.map_height as i64)
        .all(|y| (0..v.map_width as i64).all(|x| px(&a, x, y) == px(&bare, x, y)));
    assert!(same_map, "the readout drew on the map");
}

#[test]
fn the_scale_bar_is_as_long_as_px_per_m_says() {
    // 5 m wide at 80 px/m: a fifth is 1 m, so the bar is 80 px.
    let v = DriverView::new([0.0, 0.0, 5.0, 2.0], 80.0);
    let bar = v.scale_bar();
    assert_eq!((bar.len_m, bar.label.as_str()), (1.0, "1 m"));
    let pm = v.draw(&ViewState::of_path(&[]));
    let [x0, y] = bar.start_px.map(|c| c as i64);
    let run = (x0..v.map_width as i64)
        .take_while(|&x| px(&pm, x, y) == colour::SCALE)
        .count();
    assert_eq!(run, 80, "bar length in px");
    assert_ne!(px(&pm, x0 - 1, y), colour::SCALE);
    // Its length is written above it.
    let label = [x0 as u32, (y - 22) as u32, x0 as u32 + 60, (y - 6) as u32];
    let n = inked(&pm, label, colour::SCALE, colour::BACKGROUND);
    assert!(n > 20, "{n} pixels of the scale's label");
    // A narrower view: 2 m wide -> 0.4 m -> 50 cm, 60 px at 120 px/m.
    let v = DriverView::new([0.0, 0.0, 2.0, 1.0], 120.0);
    let bar = v.scale_bar();
    assert_eq!((bar.len_px, bar.label.as_str()), (60, "50 cm"));
}

#[test]
fn a_proposal_is_drawn_along_its_path_in_its_colour_with_its_label() {
    let path = [[0.0, 0.0], [3.0, 0.0]];
    let other = [[0.0, 0.0], [0.0, 1.0], [3.0, 1.0], [3.0, 0.0]];
    let v = DriverView::around(&other, 0.5, 100.0);
    let bare = v.draw(&ViewState::of_path(&path));
    let all = [0, 0, v.width, v.height];
    assert_eq!(count(&bare, all, colour::PROPOSAL), 0);
    let pm = v.draw(&ViewState {
        proposal: Some(Proposal {
            path: &other,
            saving_j: 12.0,
            saving_pct: 15.0,
        }),
        ..ViewState::of_path(&path)
    });
    for p in [[0.0, 0.5], [0.0, 1.0], [1.5, 1.0], [3.0, 1.0], [3.0, 0.5]] {
        assert!(near(&pm, v.world_to_px(p), colour::PROPOSAL), "{p:?}");
    }
    // The driven path stays white where the two do not share a point.
    assert!(near(&pm, v.world_to_px([1.5, 0.0]), colour::PATH));
    assert!(!near(&pm, v.world_to_px([1.5, 0.0]), colour::PROPOSAL));
    // Its label (saving and keys) is in the panel, in the same colour.
    let panel = [v.map_width, 0, v.width, v.height];
    let n = text_px(&pm, panel, colour::PROPOSAL);
    assert!(n > 150, "{n} pixels of the proposal's label");
    assert_eq!(text_px(&bare, panel, colour::PROPOSAL), 0);
}

#[test]
fn the_yard_outline_is_drawn_at_its_extent() {
    let path = [[1.0, 1.0], [2.0, 1.5]];
    let yard = [0.0, 0.0, 4.0, 3.0];
    let v = DriverView::around_yard(&path, Some(yard), 0.3, 50.0);
    let pm = v.draw(&ViewState {
        yard_m: Some(yard),
        ..ViewState::of_path(&path)
    });
    // The view holds the yard (4 m + 2 x 0.3 m at 50 px/m).
    assert_eq!(v.map_width, 230 + 2 * BORDER_PX);
    for p in [[2.0, 0.0], [4.0, 1.5], [2.0, 3.0], [0.0, 1.5], [4.0, 3.0]] {
        assert!(near(&pm, v.world_to_px(p), colour::YARD), "edge at {p:?}");
    }
    for p in [[2.0, 0.2], [3.8, 1.5], [0.0, -0.2]] {
        assert!(
            !near(&pm, v.world_to_px(p), colour::YARD),
            "not an edge: {p:?}"
        );
    }
    let bare = v.draw(&ViewState::of_path(&path));
    assert!(!near(&bare, v.world_to_px([2.0, 3.0]), colour::YARD));
}
