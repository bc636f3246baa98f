//! A figure check that knows nothing of how figures are drawn: decode the PNG, find the black
//! axis lines that frame the plot area, and look for text (dark pixels) where the title, the
//! tick labels and the axis labels belong.

use std::path::Path;

/// Decoded pixels as 8-bit RGB, whatever PNG colour type they were written with.
pub struct Image {
    pub w: usize,
    pub h: usize,
    pub rgb: Vec<[u8; 3]>,
}

impl Image {
    pub fn read(path: &Path) -> Image {
        let f = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let mut dec = png::Decoder::new(std::io::BufReader::new(f));
        dec.set_transformations(png::Transformations::EXPAND | png::Transformations::STRIP_16);
        let mut r = dec.read_info().unwrap();
        let mut buf = vec![0; r.output_buffer_size()];
        let info = r.next_frame(&mut buf).unwrap();
        let ch = info.color_type.samples();
        // Grey (and grey + alpha) repeat the grey; colour drops any alpha.
        let rgb = buf[..info.buffer_size()]
            .chunks(ch)
            .map(|p| {
                if ch < 3 {
                    [p[0]; 3]
                } else {
                    [p[0], p[1], p[2]]
                }
            })
            .collect();
        Image {
            w: info.width as usize,
            h: info.height as usize,
            rgb,
        }
    }

    pub fn px(&self, x: usize, y: usize) -> [u8; 3] {
        self.rgb[y * self.w + x]
    }

    /// Black or near-black grey (axis lines, text), not a dark colour of a raster.
    pub fn black(&self, x: usize, y: usize) -> bool {
        let p = self.px(x, y);
        let (lo, hi) = (*p.iter().min().unwrap(), *p.iter().max().unwrap());
        hi < 90 && hi - lo < 25
    }

    fn longest_run(&self, cells: impl Iterator<Item = (usize, usize)>) -> usize {
        let (mut best, mut run) = (0, 0);
        for (x, y) in cells {
            run = if self.black(x, y) { run + 1 } else { 0 };
            best = best.max(run);
        }
        best
    }

    fn black_in(&self, x0: usize, y0: usize, x1: usize, y1: usize) -> usize {
        let mut n = 0;
        for y in y0..y1.min(self.h) {
            for x in x0..x1.min(self.w) {
                n += self.black(x, y) as usize;
            }
        }
        n
    }
}

/// The figure at `path` has a framed plot area (a black vertical axis on the left, at least
/// 40% of the picture's height, and a black horizontal axis at the bottom, at least 20% of its
/// width: a panel of three), text above it (a title),
/// left of it (tick labels, the y label) and below it (tick labels, the x label), and more
/// than a handful of colours inside it.
pub fn assert_readable_figure(path: &Path) {
    let img = Image::read(path);
    let name = path.display();
    let y_axis = (0..img.w)
        .find(|&x| img.longest_run((0..img.h).map(|y| (x, y))) * 5 >= img.h * 2)
        .unwrap_or_else(|| panic!("{name}: no vertical axis line"));
    let x_axis = (0..img.h)
        .rev()
        .find(|&y| img.longest_run((0..img.w).map(|x| (x, y))) * 5 >= img.w)
        .unwrap_or_else(|| panic!("{name}: no horizontal axis line"));
    assert!(
        y_axis > 20 && x_axis + 20 < img.h,
        "{name}: axes at the picture's edge ({y_axis}, {x_axis}) leave no room for labels"
    );
    // The plot area's top: the vertical axis runs up from the horizontal one (across a few
    // pixels a data line drawn over it may cover, as a power trace starting at zero does at
    // the corner).
    let mut top = x_axis;
    let (mut y, mut gap) = (x_axis, 0);
    while y > 0 && gap <= 4 {
        y -= 1;
        if img.black(y_axis, y) || img.black(y_axis + 1, y) {
            (top, gap) = (y, 0);
        } else {
            gap += 1;
        }
    }
    let left_text = img.black_in(0, top, y_axis.saturating_sub(3), x_axis);
    let below_text = img.black_in(y_axis, x_axis + 3, img.w, img.h);
    let title_text = img.black_in(0, 0, img.w, top.saturating_sub(2));
    for (what, n) in [
        ("tick labels and y label left of the plot", left_text),
        ("tick labels and x label below the plot", below_text),
        ("a title above the plot", title_text),
    ] {
        assert!(n > 60, "{name}: no {what} ({n} dark pixels)");
    }
    let mut colours = std::collections::HashSet::new();
    for y in (top..x_axis).step_by(3) {
        for x in (y_axis + 2..img.w).step_by(3) {
            colours.insert(img.px(x, y));
        }
    }
    assert!(
        colours.len() > 8,
        "{name}: the plot area is nearly blank ({} colours)",
        colours.len()
    );
}
