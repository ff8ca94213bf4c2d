//! Line plots as SVG and PNG, with no system font or library.
//!
//! Text is laid out with the bundled DejaVu Sans (`rig/assets/`): the PNG
//! draws its glyph outlines (rasterised with tiny-skia, no system font); the
//! SVG writes `<text>` elements, selectable and searchable, each held to the
//! bundled font's width (`textLength`), so a viewer's substitute font keeps
//! the layout. Curves differ in colour (the
//! Okabe–Ito palette, which readers with any of the common colour-vision
//! deficiencies can tell apart) and in dash pattern, so that they can be told
//! apart in greyscale too. A curve is thinned to what its pixels can show
//! (per pixel column: the first, lowest, highest and last point), and a
//! non-finite value breaks it. Returns bytes; writing files is the binary's
//! business.

use std::fmt::Write as _;

mod draw;
mod heatmap;
mod text;
use draw::*;
pub use heatmap::{render_heatmap_png, render_heatmap_svg, viridis, Heatmap};
use text::*;

static FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

/// Dash pattern of a curve.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Dash {
    /// ───
    Solid,
    /// ─ ─
    Dashed,
    /// ···
    Dotted,
    /// ─·─
    DashDot,
}

impl Dash {
    fn pattern(self) -> &'static [f32] {
        match self {
            Dash::Solid => &[],
            Dash::Dashed => &[8.0, 5.0],
            Dash::Dotted => &[2.0, 4.0],
            Dash::DashDot => &[9.0, 4.0, 2.0, 4.0],
        }
    }
}

/// An sRGB colour.
pub type Rgb = [u8; 3];

/// The Okabe–Ito palette (Okabe & Ito, *Color Universal Design*, 2008), yellow left out
/// (too light on white): black, blue, vermillion, bluish green, orange, reddish purple,
/// sky blue.
pub const PALETTE: [Rgb; 7] = [
    [0, 0, 0],
    [0, 114, 178],
    [213, 94, 0],
    [0, 158, 115],
    [230, 159, 0],
    [204, 121, 167],
    [86, 180, 233],
];

/// A source of points: called with a function that takes each point in turn.
type Source<'a> = dyn Fn(&mut dyn FnMut((f64, f64))) + Send + Sync + 'a;

/// The (x, y) points of a curve, held or drawn from their source each time the plot
/// passes over them (a run's curve read from its samples: never held whole, so that a
/// long run's figures hold only what their pixels show).
#[derive(Clone)]
pub enum Points<'a> {
    /// Held.
    Held(Vec<(f64, f64)>),
    /// Drawn from a source, in the same order on every pass.
    Source(std::sync::Arc<Source<'a>>),
}

impl<'a> Points<'a> {
    /// Points drawn from `source`, which hands each point in turn to the function it is
    /// given, the same points in the same order each time.
    pub fn from_source(source: impl Fn(&mut dyn FnMut((f64, f64))) + Send + Sync + 'a) -> Self {
        Points::Source(std::sync::Arc::new(source))
    }

    /// Each point in turn.
    pub fn each(&self, mut f: impl FnMut((f64, f64))) {
        match self {
            Points::Held(v) => v.iter().for_each(|&p| f(p)),
            Points::Source(s) => s(&mut f),
        }
    }

    /// The points, held.
    pub fn to_vec(&self) -> Vec<(f64, f64)> {
        match self {
            Points::Held(v) => v.clone(),
            Points::Source(_) => {
                let mut v = Vec::new();
                self.each(|p| v.push(p));
                v
            }
        }
    }
}

impl Default for Points<'_> {
    fn default() -> Self {
        Points::Held(Vec::new())
    }
}

impl From<Vec<(f64, f64)>> for Points<'_> {
    fn from(v: Vec<(f64, f64)>) -> Self {
        Points::Held(v)
    }
}

impl PartialEq for Points<'_> {
    fn eq(&self, other: &Self) -> bool {
        self.to_vec() == other.to_vec()
    }
}

impl core::fmt::Debug for Points<'_> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Points::Held(v) => write!(f, "Points::Held({} points)", v.len()),
            // Not read for a debug line: a source may be a pass over a file.
            Points::Source(_) => f.write_str("Points::Source(..)"),
        }
    }
}

/// One curve.
#[derive(Clone, Debug, PartialEq)]
pub struct Series<'a> {
    /// Legend text.
    pub label: String,
    /// (x, y) points; a non-finite y breaks the curve.
    pub points: Points<'a>,
    /// Dash pattern.
    pub dash: Dash,
    /// Colour.
    pub color: Rgb,
    /// Line width, px.
    pub width: f32,
}

/// The styles [`Series::styled`] cycles through: no two share both colour and dash.
const STYLES: [(Dash, usize, f32); 7] = [
    (Dash::Solid, 0, 2.0),
    (Dash::Dashed, 1, 2.2),
    (Dash::Dotted, 2, 2.8),
    (Dash::DashDot, 3, 2.2),
    (Dash::Solid, 4, 3.2),
    (Dash::Dashed, 5, 2.0),
    (Dash::Dotted, 6, 2.8),
];

impl<'a> Series<'a> {
    /// A curve in the `k`-th style of a fixed cycle (solid black, dashed blue, dotted
    /// vermillion, ...).
    pub fn styled(label: impl Into<String>, points: impl Into<Points<'a>>, k: usize) -> Self {
        let (dash, c, width) = STYLES[k % STYLES.len()];
        Series {
            label: label.into(),
            points: points.into(),
            dash,
            color: PALETTE[c],
            width,
        }
    }

    /// A lane of a timeline from its points: a thick bar at each finite y (the lane's
    /// height), broken where y is not finite.
    pub fn bar(label: impl Into<String>, points: impl Into<Points<'a>>, k: usize) -> Self {
        Series {
            label: label.into(),
            points: points.into(),
            dash: Dash::Solid,
            color: PALETTE[k % PALETTE.len()],
            width: 7.0,
        }
    }

    /// The curve with its points held (none drawn from a source).
    pub fn into_owned(self) -> Series<'static> {
        Series {
            label: self.label,
            points: Points::Held(self.points.to_vec()),
            dash: self.dash,
            color: self.color,
            width: self.width,
        }
    }
}

/// One panel: a y axis with its curves.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Panel<'a> {
    /// Y-axis label with its unit.
    pub y_label: String,
    /// Curves.
    pub series: Vec<Series<'a>>,
    /// X intervals shaded light grey (e.g. ABS active).
    pub shade: Vec<(f64, f64)>,
    /// Legend text for the shading.
    pub shade_label: Option<String>,
    /// Named levels in place of numeric ticks (a timeline's lanes), bottom to top.
    pub categories: Vec<(f64, String)>,
    /// One metre up as long as one metre across (a map; the figure's only panel): the
    /// shorter range widened about its middle.
    pub equal_aspect: bool,
}

/// A figure: panels stacked over a shared x axis.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Figure<'a> {
    /// Title.
    pub title: String,
    /// X-axis label with its unit.
    pub x_label: String,
    /// Panels, top to bottom.
    pub panels: Vec<Panel<'a>>,
    /// Width, px.
    pub width: u32,
    /// Height, px.
    pub height: u32,
}

impl Figure<'_> {
    /// The figure with every curve's points held (none drawn from a source).
    pub fn into_owned(self) -> Figure<'static> {
        Figure {
            title: self.title,
            x_label: self.x_label,
            panels: self
                .panels
                .into_iter()
                .map(|p| Panel {
                    y_label: p.y_label,
                    series: p.series.into_iter().map(Series::into_owned).collect(),
                    shade: p.shade,
                    shade_label: p.shade_label,
                    categories: p.categories,
                    equal_aspect: p.equal_aspect,
                })
                .collect(),
            width: self.width,
            height: self.height,
        }
    }
}

/// Round numbers for axis ticks: steps of 1, 2 or 5 × 10^k.
fn ticks(lo: f64, hi: f64) -> (Vec<f64>, f64) {
    let span = (hi - lo).abs().max(1e-12);
    let raw = span / 5.0;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * mag);
    let mut t = (lo / step).ceil() * step;
    let mut v = Vec::new();
    while t <= hi + step * 1e-9 {
        v.push(if t.abs() < step * 1e-9 { 0.0 } else { t });
        t += step;
    }
    (v, step)
}

fn label_of(v: f64, step: f64) -> String {
    let decimals = if step >= 1.0 {
        0
    } else {
        (-step.log10().floor()) as usize
    };
    format!("{v:.decimals$}")
}

const WHITE: Rgb = [255, 255, 255];
const BLACK: Rgb = [0, 0, 0];
const GRID: Rgb = [230, 230, 230];
const SHADE: Rgb = [228, 228, 228];

/// The points of one pixel column: the first, the lowest, the highest and the last, each
/// with its index in the curve.
#[derive(Clone, Copy)]
struct Column {
    x: i64,
    first: (usize, (f32, f32)),
    low: (usize, (f32, f32)),
    high: (usize, (f32, f32)),
    last: (usize, (f32, f32)),
}

impl Column {
    fn new(x: i64, i: usize, p: (f32, f32)) -> Column {
        Column {
            x,
            first: (i, p),
            low: (i, p),
            high: (i, p),
            last: (i, p),
        }
    }

    fn add(&mut self, i: usize, p: (f32, f32)) {
        if p.1 > self.low.1 .1 {
            self.low = (i, p);
        }
        if p.1 < self.high.1 .1 {
            self.high = (i, p);
        }
        self.last = (i, p);
    }

    /// Its points in curve order, each once.
    fn emit(&self, out: &mut Vec<(f32, f32)>) {
        let mut v = [self.first, self.low, self.high, self.last];
        v.sort_by_key(|q| q.0);
        let mut prev = None;
        for (i, p) in v {
            if prev != Some(i) {
                out.push(p);
                prev = Some(i);
            }
        }
    }
}

/// The polylines of one curve in pixels: broken at non-finite values, and thinned to
/// what a pixel column can show (its first, lowest, highest and last point, in order).
fn polylines(
    points: &Points<'_>,
    fx: impl Fn(f64) -> f32,
    fy: impl Fn(f64) -> f32,
) -> Vec<Vec<(f32, f32)>> {
    fn close(col: &mut Option<Column>, cur: &mut Vec<(f32, f32)>) {
        if let Some(c) = col.take() {
            c.emit(cur);
        }
    }
    fn finish(cur: &mut Vec<(f32, f32)>, lines: &mut Vec<Vec<(f32, f32)>>) {
        match cur.len() {
            0 => {}
            // A lone point: a pixel-wide dash, so that it shows.
            1 => {
                let (x, y) = cur[0];
                lines.push(vec![(x - 0.5, y), (x + 0.5, y)]);
                cur.clear();
            }
            _ => lines.push(std::mem::take(cur)),
        }
    }
    let mut lines = Vec::new();
    let mut cur = Vec::new();
    let mut col: Option<Column> = None;
    let mut i = 0usize;
    points.each(|(x, y)| {
        i += 1;
        if !(x.is_finite() && y.is_finite()) {
            close(&mut col, &mut cur);
            finish(&mut cur, &mut lines);
            return;
        }
        let p = (fx(x), fy(y));
        let c = p.0.floor() as i64;
        match &mut col {
            Some(k) if k.x == c => k.add(i, p),
            _ => {
                close(&mut col, &mut cur);
                col = Some(Column::new(c, i, p));
            }
        }
    });
    close(&mut col, &mut cur);
    finish(&mut cur, &mut lines);
    lines
}

fn layout(fig: &Figure) -> Vec<Prim> {
    let Ok(face) = ttf_parser::Face::parse(FONT, 0) else {
        return Vec::new();
    };
    let (w, h) = (fig.width as f32, fig.height as f32);
    let mut prims = vec![Prim::Rect {
        x: 0.0,
        y: 0.0,
        w,
        h,
        color: WHITE,
    }];
    prims.push(text(
        &face,
        &fig.title,
        w / 2.0,
        26.0,
        17.0,
        Anchor::Middle,
        false,
    ));
    let timeline = fig.panels.iter().any(|p| !p.categories.is_empty());
    let left = if timeline { 150.0f32 } else { 78.0f32 };
    let right = if fig.panels.iter().all(|p| !p.categories.is_empty()) {
        40.0f32
    } else {
        200.0f32
    };
    let (top, bottom) = (44.0f32, 52.0f32);
    let n = fig.panels.len().max(1) as f32;
    let gap = 18.0;
    let ph = (h - top - bottom - gap * (n - 1.0)) / n;
    let pw = w - left - right;
    let ext = extents(fig);
    let (mut x0, mut x1) = x_range(&ext);
    let mut map_y = None;
    if let [p] = fig.panels.as_slice() {
        if p.equal_aspect {
            let ((a, b), (c, d)) = equal_aspect((x0, x1), y_range(p, &ext[0]), f64::from(pw / ph));
            (x0, x1) = (a, b);
            map_y = Some((c, d));
        }
    }
    let xticks = ticks(x0, x1);
    for (k, panel) in fig.panels.iter().enumerate() {
        let area = Area {
            left,
            top: top + k as f32 * (ph + gap),
            w: pw,
            h: ph,
            x: (x0, x1),
            xticks: &xticks,
            y: map_y.unwrap_or_else(|| y_range(panel, &ext[k])),
        };
        panel_prims(&face, &mut prims, panel, &area, k + 1 == fig.panels.len());
    }
    prims.push(text(
        &face,
        &fig.x_label,
        left + pw / 2.0,
        h - 14.0,
        12.0,
        Anchor::Middle,
        false,
    ));
    prims
}

/// A panel's place on the figure, px, the data ranges it shows and the time ticks
/// (with their step), the same for every panel.
struct Area<'a> {
    left: f32,
    top: f32,
    w: f32,
    h: f32,
    x: (f64, f64),
    xticks: &'a (Vec<f64>, f64),
    y: (f64, f64),
}

/// The ranges `x` and `y` with the shorter widened about its middle so that both have
/// the same length per pixel on a plot `aspect` times as wide as high.
fn equal_aspect(x: (f64, f64), y: (f64, f64), aspect: f64) -> ((f64, f64), (f64, f64)) {
    let (w, h) = (x.1 - x.0, y.1 - y.0);
    let widen = |r: (f64, f64), len: f64| {
        let m = 0.5 * (r.0 + r.1);
        (m - 0.5 * len, m + 0.5 * len)
    };
    if w / aspect >= h {
        (x, widen(y, w / aspect))
    } else {
        (widen(x, h * aspect), y)
    }
}

/// The extremes of a curve's points: its x over every point, its y over the finite ones
/// (infinite bounds when there are none). One pass over a curve's points for both axes.
#[derive(Clone, Copy)]
struct Extent {
    x: (f64, f64),
    y: (f64, f64),
}

impl Extent {
    fn of(points: &Points<'_>) -> Extent {
        let mut e = Extent {
            x: (f64::INFINITY, f64::NEG_INFINITY),
            y: (f64::INFINITY, f64::NEG_INFINITY),
        };
        points.each(|(x, y)| {
            e.x = (e.x.0.min(x), e.x.1.max(x));
            if y.is_finite() {
                e.y = (e.y.0.min(y), e.y.1.max(y));
            }
        });
        e
    }
}

/// The extents of each panel's curves, in order.
fn extents(fig: &Figure) -> Vec<Vec<Extent>> {
    fig.panels
        .iter()
        .map(|p| p.series.iter().map(|s| Extent::of(&s.points)).collect())
        .collect()
}

/// The time axis over every panel's points (0..1 when there are none).
fn x_range(ext: &[Vec<Extent>]) -> (f64, f64) {
    let (x0, x1) = ext
        .iter()
        .flatten()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), e| {
            (a.min(e.x.0), b.max(e.x.1))
        });
    if !(x0.is_finite() && x1.is_finite()) || x1 <= x0 {
        (0.0, 1.0)
    } else {
        (x0, x1)
    }
}

/// A panel's value axis: its points with 5 % room, or its lanes for a timeline.
fn y_range(panel: &Panel, ext: &[Extent]) -> (f64, f64) {
    if panel.categories.is_empty() {
        let (mut y0, mut y1) = ext
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), e| {
                (a.min(e.y.0), b.max(e.y.1))
            });
        if !(y0.is_finite() && y1.is_finite()) {
            (y0, y1) = (0.0, 1.0);
        }
        if y1 - y0 < 1e-9 {
            (y0, y1) = (y0 - 0.5, y1 + 0.5);
        }
        let pad = (y1 - y0) * 0.05;
        (y0 - pad, y1 + pad)
    } else {
        let levels = panel.categories.iter().map(|c| c.0);
        let lo = levels.clone().fold(f64::INFINITY, f64::min);
        let hi = levels.fold(f64::NEG_INFINITY, f64::max);
        (lo - 0.7, hi + 0.7)
    }
}

/// One panel: shading, grid and tick labels (the time labels under the `last` panel
/// only), frame, axis label, the series and the legend.
fn panel_prims(
    face: &ttf_parser::Face<'_>,
    prims: &mut Vec<Prim>,
    panel: &Panel,
    a: &Area<'_>,
    last: bool,
) {
    let (left, py, pw, ph) = (a.left, a.top, a.w, a.h);
    let ((x0, x1), (y0, y1)) = (a.x, a.y);
    let fx = |x: f64| left + ((x - x0) / (x1 - x0)) as f32 * pw;
    let fy = |y: f64| py + ph - ((y - y0) / (y1 - y0)) as f32 * ph;
    for &(a, b) in &panel.shade {
        let (a, b) = (fx(a.max(x0)), fx(b.min(x1)));
        if b > a {
            prims.push(Prim::Rect {
                x: a,
                y: py,
                w: b - a,
                h: ph,
                color: SHADE,
            });
        }
    }
    let yticks: Vec<(f64, String)> = if panel.categories.is_empty() {
        let (yt, ystep) = ticks(y0, y1);
        yt.into_iter().map(|t| (t, label_of(t, ystep))).collect()
    } else {
        panel.categories.clone()
    };
    for (t, label) in &yticks {
        let y = fy(*t);
        prims.push(Prim::Line {
            pts: vec![(left, y), (left + pw, y)],
            color: GRID,
            width: 1.0,
            dash: Dash::Solid,
        });
        prims.push(text(
            face,
            label,
            left - 6.0,
            y + 4.0,
            11.0,
            Anchor::End,
            false,
        ));
    }
    let (xt, xstep) = a.xticks;
    for &t in xt {
        let x = fx(t);
        prims.push(Prim::Line {
            pts: vec![(x, py), (x, py + ph)],
            color: GRID,
            width: 1.0,
            dash: Dash::Solid,
        });
        if last {
            prims.push(text(
                face,
                &label_of(t, *xstep),
                x,
                py + ph + 16.0,
                11.0,
                Anchor::Middle,
                false,
            ));
        }
    }
    prims.push(frame(left, py, pw, ph));
    if !panel.y_label.is_empty() {
        prims.push(text(
            face,
            &panel.y_label,
            18.0,
            py + ph / 2.0,
            12.0,
            Anchor::Middle,
            true,
        ));
    }
    for s in &panel.series {
        for pts in polylines(&s.points, fx, fy) {
            prims.push(Prim::Line {
                pts,
                color: s.color,
                width: s.width,
                dash: s.dash,
            });
        }
    }
    legend(face, prims, panel, left + pw + 14.0, py + 14.0);
}

/// A panel's legend from (`lx`, `ly`), right of it (a timeline's lanes are named on its
/// axis instead).
fn legend(face: &ttf_parser::Face<'_>, prims: &mut Vec<Prim>, panel: &Panel, lx: f32, mut ly: f32) {
    let series = if panel.categories.is_empty() {
        &panel.series[..]
    } else {
        &[]
    };
    for s in series {
        prims.push(Prim::Line {
            pts: vec![(lx, ly - 4.0), (lx + 30.0, ly - 4.0)],
            color: s.color,
            width: s.width.min(4.0),
            dash: s.dash,
        });
        prims.push(text(
            face,
            &s.label,
            lx + 36.0,
            ly,
            11.0,
            Anchor::Start,
            false,
        ));
        ly += 17.0;
    }
    if let Some(l) = &panel.shade_label {
        if !panel.shade.is_empty() {
            prims.push(Prim::Rect {
                x: lx,
                y: ly - 10.0,
                w: 30.0,
                h: 10.0,
                color: SHADE,
            });
            prims.push(text(face, l, lx + 36.0, ly, 11.0, Anchor::Start, false));
        }
    }
}

/// The figure as an SVG document.
pub fn render_svg(fig: &Figure) -> String {
    to_svg(&layout(fig), fig.width, fig.height)
}

/// The figure as a PNG image.
pub fn render_png(fig: &Figure) -> Option<Vec<u8>> {
    to_png(layout(fig), fig.width, fig.height)
}

/// The figure as both, laid out once: [`render_svg`] and [`render_png`] in one.
pub fn render_both(fig: &Figure) -> (String, Option<Vec<u8>>) {
    let prims = layout(fig);
    let svg = to_svg(&prims, fig.width, fig.height);
    (svg, to_png(prims, fig.width, fig.height))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn equal_aspect_widens_the_shorter_range_about_its_middle() {
        // 80 m along, 4 m across, on a plot 1.5 times as wide as high: across becomes
        // 80 / 1.5 m about its middle (1 m).
        let (x, y) = equal_aspect((0.0, 80.0), (-1.0, 3.0), 1.5);
        assert_eq!(x, (0.0, 80.0));
        assert!((y.1 - y.0 - 80.0 / 1.5).abs() < 1e-9, "{y:?}");
        assert!((y.0 + y.1 - 2.0).abs() < 1e-9, "{y:?}");
        // 10 m along, 30 m across: along becomes 45 m about its middle (5 m).
        let (x, y) = equal_aspect((0.0, 10.0), (0.0, 30.0), 1.5);
        assert_eq!(y, (0.0, 30.0));
        assert!((x.1 - x.0 - 45.0).abs() < 1e-9, "{x:?}");
        assert!((x.0 + x.1 - 10.0).abs() < 1e-9, "{x:?}");
    }

    fn fig() -> Figure<'static> {
        Figure {
            title: "Test".into(),
            x_label: "time (s)".into(),
            panels: vec![Panel {
                y_label: "speed (km/h)".into(),
                series: vec![
                    Series::styled("v", vec![(0.0, 60.0), (1.0, 40.0), (2.0, 0.0)], 0),
                    Series::styled("w", vec![(0.0, 50.0), (2.0, 10.0)], 1),
                ],
                shade: vec![(0.5, 1.0)],
                shade_label: Some("ABS".into()),
                ..Panel::default()
            }],
            width: 640,
            height: 360,
        }
    }

    #[test]
    fn a_curve_drawn_from_its_source_is_the_curve_held() {
        let held = fig();
        let mut from_source = fig();
        for s in &mut from_source.panels[0].series {
            let v = s.points.to_vec();
            s.points = Points::from_source(move |emit| v.iter().for_each(|&p| emit(p)));
        }
        assert!(matches!(
            from_source.panels[0].series[0].points,
            Points::Source(_)
        ));
        assert_eq!(render_svg(&from_source), render_svg(&held));
        assert_eq!(render_png(&from_source), render_png(&held));
        assert_eq!(from_source.into_owned(), held);
    }

    #[test]
    fn png_has_the_signature_and_size() {
        let png = render_png(&fig()).expect("renders");
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
        // IHDR: width and height, big-endian, at bytes 16..24.
        assert_eq!(
            u32::from_be_bytes([png[16], png[17], png[18], png[19]]),
            640
        );
        assert_eq!(
            u32::from_be_bytes([png[20], png[21], png[22], png[23]]),
            360
        );
    }

    #[test]
    fn svg_text_is_text_held_to_the_bundled_fonts_width() {
        let mut f = fig();
        f.panels[0].y_label = "p < 5 & q > 1 (MPa)".into();
        let svg = render_svg(&f);
        assert!(svg.starts_with("<?xml") && svg.trim_end().ends_with("</svg>"));
        assert!(svg.contains(r#"width="640" height="360""#));
        // Searchable: the labels are text (escaped), not outlines.
        assert!(svg.contains(">Test</text>") && svg.contains(">time (s)</text>"));
        assert!(svg.contains(">p &lt; 5 &amp; q &gt; 1 (MPa)</text>"));
        assert!(!svg.contains("<path"), "no glyph outlines in the SVG");
        // The y label reads upwards; each text keeps the bundled font's width.
        assert!(svg.contains(r#"transform="rotate(-90"#));
        let face = ttf_parser::Face::parse(FONT, 0).expect("font");
        let Prim::Text { advance, .. } = text(&face, "Test", 0.0, 0.0, 16.0, Anchor::Start, false)
        else {
            panic!("text")
        };
        assert!(advance > 20.0 && advance < 50.0, "{advance}");
        assert!(svg.contains(r#"lengthAdjust="spacingAndGlyphs""#));
        assert!(
            svg.contains("stroke-dasharray"),
            "curves differ in dash pattern"
        );
    }

    #[test]
    fn no_two_styles_look_alike_and_each_has_its_own_colour() {
        for (i, a) in STYLES.iter().enumerate() {
            for b in &STYLES[i + 1..] {
                assert_ne!(a.1, b.1, "colour repeats");
                assert_ne!((a.0, a.1), (b.0, b.1));
            }
        }
        // Consecutive styles differ in dash too, so that greyscale prints tell them apart.
        for w in STYLES.windows(2) {
            assert_ne!(w[0].0, w[1].0);
        }
    }

    #[test]
    fn a_non_finite_value_breaks_the_curve() {
        let pts = [
            (0.0, 1.0),
            (1.0, 2.0),
            (2.0, f64::NAN),
            (3.0, 1.0),
            (4.0, 0.0),
        ];
        let lines = polylines(&pts.to_vec().into(), |x| x as f32 * 100.0, |y| y as f32);
        assert_eq!(lines.len(), 2);
        assert_eq!(lines[0], vec![(0.0, 1.0), (100.0, 2.0)]);
        assert_eq!(lines[1], vec![(300.0, 1.0), (400.0, 0.0)]);
        // A lone point between gaps still shows.
        let lone = polylines(
            &vec![(0.0, f64::NAN), (1.0, 3.0), (2.0, f64::NAN)].into(),
            |x| x as f32,
            |y| y as f32,
        );
        assert_eq!(lone.len(), 1);
    }

    #[test]
    fn thinning_keeps_each_columns_first_extremes_and_last() {
        // 1,000 points in one pixel column: a spike up and one down in the middle.
        let pts: Vec<(f64, f64)> = (0..1000)
            .map(|i| {
                let y = match i {
                    300 => 9.0,
                    600 => -9.0,
                    _ => (i % 7) as f64 * 0.1,
                };
                (i as f64 * 1e-4, y)
            })
            .collect();
        let lines = polylines(&pts.into(), |x| x as f32, |y| -(y as f32));
        assert_eq!(lines.len(), 1);
        let l = &lines[0];
        assert!(l.len() <= 4, "{l:?}");
        assert_eq!(l.first(), Some(&(0.0, -0.0)));
        assert!(l.contains(&(0.03, -9.0)) && l.contains(&(0.06, 9.0)));
        assert_eq!(l.last().map(|p| p.0), Some(0.0999));
        // Many columns: at most four points per column.
        let wide: Vec<(f64, f64)> = (0..100_000).map(|i| (i as f64, (i as f64).sin())).collect();
        let l = polylines(
            &wide.into(),
            |x| (x / 100_000.0 * 800.0) as f32,
            |y| y as f32,
        );
        assert!(l[0].len() <= 4 * 801, "{}", l[0].len());
    }

    #[test]
    fn viridis_runs_from_dark_purple_to_yellow() {
        assert_eq!(viridis(0.0), [68, 1, 84]);
        assert_eq!(viridis(1.0), [253, 231, 37]);
        assert_eq!(viridis(f64::NAN), [68, 1, 84]);
        // Lightness grows along the scale (readable in greyscale).
        let luma =
            |c: Rgb| 0.2126 * f64::from(c[0]) + 0.7152 * f64::from(c[1]) + 0.0722 * f64::from(c[2]);
        let l: Vec<f64> = (0..=10).map(|k| luma(viridis(k as f64 / 10.0))).collect();
        assert!(l.windows(2).all(|w| w[1] > w[0]), "{l:?}");
    }

    #[test]
    fn ticks_are_round() {
        let (t, step) = ticks(0.0, 74.6);
        assert_eq!(step, 20.0);
        assert_eq!(t, vec![0.0, 20.0, 40.0, 60.0]);
    }
}
