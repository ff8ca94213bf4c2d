//! Heatmaps of a sweep: one coloured cell per grid point, the viridis scale beside.

use super::*;

/// A heatmap: one value per (x, y) cell, coloured on the viridis scale (dark = low,
/// yellow = high; readable with the common colour-vision deficiencies and in greyscale),
/// the value printed in the cell.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Heatmap {
    /// Title.
    pub title: String,
    /// X-axis label.
    pub x_label: String,
    /// Y-axis label (empty for a single row).
    pub y_label: String,
    /// X values (columns), as labelled.
    pub x_values: Vec<String>,
    /// Y values (rows), as labelled.
    pub y_values: Vec<String>,
    /// z[row][column]; NaN = no value.
    pub z: Vec<Vec<f64>>,
    /// What z is, with its unit (the colour scale's label).
    pub z_label: String,
    /// Width, px.
    pub width: u32,
    /// Height, px.
    pub height: u32,
}

/// The viridis colour map (van der Walt & Smith, matplotlib 2.0) at `f` in [0, 1], from
/// nine of its stops.
pub fn viridis(f: f64) -> Rgb {
    const STOPS: [Rgb; 9] = [
        [68, 1, 84],
        [71, 45, 123],
        [59, 82, 139],
        [44, 114, 142],
        [33, 145, 140],
        [39, 173, 129],
        [92, 200, 99],
        [170, 220, 50],
        [253, 231, 37],
    ];
    let f = if f.is_finite() {
        f.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let x = f * (STOPS.len() - 1) as f64;
    let k = (x.floor() as usize).min(STOPS.len() - 2);
    let t = x - k as f64;
    let (a, b) = (STOPS[k], STOPS[k + 1]);
    core::array::from_fn(|i| {
        (f64::from(a[i]) + t * (f64::from(b[i]) - f64::from(a[i]))).round() as u8
    })
}

pub(super) fn short(v: f64) -> String {
    if v.abs() >= 100.0 {
        format!("{v:.0}")
    } else if v.abs() >= 10.0 {
        format!("{v:.1}")
    } else {
        format!("{v:.3}")
    }
}

/// Where a heatmap's cells go, px: the plot area and one cell's size.
struct Grid {
    left: f32,
    top: f32,
    pw: f32,
    ph: f32,
    cw: f32,
    ch: f32,
}

pub(super) fn layout_heatmap(hm: &Heatmap) -> Vec<Prim> {
    let Ok(face) = ttf_parser::Face::parse(FONT, 0) else {
        return Vec::new();
    };
    let (w, h) = (hm.width as f32, hm.height as f32);
    let mut prims = vec![Prim::Rect {
        x: 0.0,
        y: 0.0,
        w,
        h,
        color: WHITE,
    }];
    prims.push(text(
        &face,
        &hm.title,
        w / 2.0,
        26.0,
        16.0,
        Anchor::Middle,
        false,
    ));
    let (left, right, top, bottom) = (90.0f32, 120.0f32, 50.0f32, 60.0f32);
    let (pw, ph) = (w - left - right, h - top - bottom);
    let (nx, ny) = (hm.x_values.len().max(1), hm.y_values.len().max(1));
    let g = Grid {
        left,
        top,
        pw,
        ph,
        cw: pw / nx as f32,
        ch: ph / ny as f32,
    };
    let vals = hm.z.iter().flatten().copied().filter(|v| v.is_finite());
    let (lo, hi) = vals.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
        (a.min(v), b.max(v))
    });
    cells(&face, &mut prims, hm, &g, (lo, hi));
    prims.push(frame(left, top, pw, ph));
    axes(&face, &mut prims, hm, &g, h);
    colour_scale(&face, &mut prims, hm, &g, (lo, hi));
    prims
}

/// One coloured cell per value, row 0 at the bottom, each with its value written in.
fn cells(
    face: &ttf_parser::Face<'_>,
    prims: &mut Vec<Prim>,
    hm: &Heatmap,
    g: &Grid,
    (lo, hi): (f64, f64),
) {
    let frac = |v: f64| if hi > lo { (v - lo) / (hi - lo) } else { 0.5 };
    for (yi, row) in hm.z.iter().enumerate() {
        for (xi, &v) in row.iter().enumerate() {
            let x = g.left + xi as f32 * g.cw;
            let y = g.top + g.ph - (yi + 1) as f32 * g.ch;
            let (color, ink) = if v.is_finite() {
                let f = frac(v);
                (viridis(f), if f < 0.55 { WHITE } else { BLACK })
            } else {
                (WHITE, BLACK)
            };
            prims.push(Prim::Rect {
                x,
                y,
                w: g.cw,
                h: g.ch,
                color,
            });
            let label = if v.is_finite() {
                short(v)
            } else {
                "–".into()
            };
            prims.push(text_in(
                face,
                &label,
                x + g.cw / 2.0,
                y + g.ch / 2.0 + 5.0,
                13.0,
                Anchor::Middle,
                ink,
            ));
        }
    }
}

/// The axes' values under and beside the cells, and their labels.
fn axes(face: &ttf_parser::Face<'_>, prims: &mut Vec<Prim>, hm: &Heatmap, g: &Grid, h: f32) {
    let (left, top, pw, ph) = (g.left, g.top, g.pw, g.ph);
    for (xi, v) in hm.x_values.iter().enumerate() {
        prims.push(text(
            face,
            v,
            left + (xi as f32 + 0.5) * g.cw,
            top + ph + 18.0,
            12.0,
            Anchor::Middle,
            false,
        ));
    }
    for (yi, v) in hm.y_values.iter().enumerate() {
        if !hm.y_label.is_empty() {
            prims.push(text(
                face,
                v,
                left - 8.0,
                top + ph - (yi as f32 + 0.5) * g.ch + 4.0,
                12.0,
                Anchor::End,
                false,
            ));
        }
    }
    prims.push(text(
        face,
        &hm.x_label,
        left + pw / 2.0,
        h - 16.0,
        13.0,
        Anchor::Middle,
        false,
    ));
    prims.push(text(
        face,
        &hm.y_label,
        22.0,
        top + ph / 2.0,
        13.0,
        Anchor::Middle,
        true,
    ));
}

/// The colour scale right of the cells, low at the bottom, with its label and ends.
fn colour_scale(
    face: &ttf_parser::Face<'_>,
    prims: &mut Vec<Prim>,
    hm: &Heatmap,
    g: &Grid,
    (lo, hi): (f64, f64),
) {
    let (top, ph) = (g.top, g.ph);
    let bx = g.left + g.pw + 30.0;
    for k in 0..20 {
        let f = k as f64 / 19.0;
        prims.push(Prim::Rect {
            x: bx,
            y: top + ph - (k + 1) as f32 * ph / 20.0,
            w: 20.0,
            h: ph / 20.0 + 0.5,
            color: viridis(f),
        });
    }
    prims.push(text(
        face,
        &hm.z_label,
        bx + 80.0,
        top + ph / 2.0,
        12.0,
        Anchor::Middle,
        true,
    ));
    if lo.is_finite() {
        prims.push(text(
            face,
            &short(hi),
            bx + 26.0,
            top + 10.0,
            11.0,
            Anchor::Start,
            false,
        ));
        prims.push(text(
            face,
            &short(lo),
            bx + 26.0,
            top + ph,
            11.0,
            Anchor::Start,
            false,
        ));
    }
}

/// The heatmap as an SVG document.
pub fn render_heatmap_svg(hm: &Heatmap) -> String {
    to_svg(&layout_heatmap(hm), hm.width, hm.height)
}

/// The heatmap as a PNG image.
pub fn render_heatmap_png(hm: &Heatmap) -> Option<Vec<u8>> {
    to_png(layout_heatmap(hm), hm.width, hm.height)
}
