//! Drawing primitives and their two back ends: SVG text, and PNG through tiny-skia.

use super::*;

pub(super) enum Prim {
    Line {
        pts: Vec<(f32, f32)>,
        color: Rgb,
        width: f32,
        dash: Dash,
    },
    Rect {
        x: f32,
        y: f32,
        w: f32,
        h: f32,
        color: Rgb,
    },
    /// A line of text: in the SVG a `<text>` element (selectable, searchable) held to
    /// the bundled font's advance width; in the PNG the bundled font's glyph outlines.
    Text {
        /// The text.
        s: String,
        /// Anchor point (the baseline), px.
        x: f32,
        y: f32,
        /// Font size, px.
        size: f32,
        anchor: Anchor,
        /// Reads bottom to top.
        rotate: bool,
        /// The text's width in the bundled font, px.
        advance: f32,
        /// The glyph outlines, placed.
        cmds: Vec<Cmd>,
        color: Rgb,
    },
}

#[derive(Clone, Copy)]
pub(super) enum Cmd {
    M(f32, f32),
    L(f32, f32),
    Q(f32, f32, f32, f32),
    C(f32, f32, f32, f32, f32, f32),
    Z,
}
/// The thin black frame of a plot area at (`x`, `y`), `w` × `h` px.
pub(super) fn frame(x: f32, y: f32, w: f32, h: f32) -> Prim {
    Prim::Line {
        pts: vec![(x, y), (x + w, y), (x + w, y + h), (x, y + h), (x, y)],
        color: BLACK,
        width: 1.0,
        dash: Dash::Solid,
    }
}

pub(super) fn hex(&c: &Rgb) -> String {
    format!("#{:02x}{:02x}{:02x}", c[0], c[1], c[2])
}
pub(super) fn to_svg(prims: &[Prim], width: u32, height: u32) -> String {
    let mut s = String::new();
    let _ = writeln!(s, r#"<?xml version="1.0" encoding="UTF-8"?>"#);
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}" font-family="DejaVu Sans, Bitstream Vera Sans, Verdana, sans-serif">"#,
        w = width,
        h = height
    );
    for p in prims {
        match p {
            Prim::Rect { x, y, w, h, color } => {
                let _ = writeln!(
                    s,
                    r#"<rect x="{x:.1}" y="{y:.1}" width="{w:.1}" height="{h:.1}" fill="{}"/>"#,
                    hex(color)
                );
            }
            Prim::Line {
                pts,
                color,
                width,
                dash,
            } => {
                let mut d = String::with_capacity(pts.len() * 12);
                for (i, &(x, y)) in pts.iter().enumerate() {
                    if i > 0 {
                        d.push(' ');
                    }
                    crate::fixed::push_str(&mut d, f64::from(x), 1);
                    d.push(',');
                    crate::fixed::push_str(&mut d, f64::from(y), 1);
                }
                let dash_attr = if dash.pattern().is_empty() {
                    String::new()
                } else {
                    format!(
                        r#" stroke-dasharray="{}""#,
                        dash.pattern()
                            .iter()
                            .map(|v| v.to_string())
                            .collect::<Vec<_>>()
                            .join(",")
                    )
                };
                let _ = writeln!(
                    s,
                    r#"<polyline fill="none" stroke="{}" stroke-width="{width}"{dash_attr} points="{}"/>"#,
                    hex(color),
                    d
                );
            }
            Prim::Text {
                s: text,
                x,
                y,
                size,
                anchor,
                rotate,
                advance,
                color,
                ..
            } => {
                if text.is_empty() {
                    continue;
                }
                let anchor = match anchor {
                    Anchor::Start => "start",
                    Anchor::Middle => "middle",
                    Anchor::End => "end",
                };
                let turn = if *rotate {
                    format!(r#" transform="rotate(-90 {x:.1} {y:.1})""#)
                } else {
                    String::new()
                };
                let text = text
                    .replace('&', "&amp;")
                    .replace('<', "&lt;")
                    .replace('>', "&gt;");
                let _ = writeln!(
                    s,
                    r#"<text x="{x:.1}" y="{y:.1}" font-size="{size:.1}" text-anchor="{anchor}" textLength="{advance:.1}" lengthAdjust="spacingAndGlyphs" fill="{}"{turn}>{text}</text>"#,
                    hex(color)
                );
            }
        }
    }
    s.push_str("</svg>\n");
    s
}

pub(super) fn to_png(prims: Vec<Prim>, width: u32, height: u32) -> Option<Vec<u8>> {
    use tiny_skia::{FillRule, Paint, PathBuilder, Pixmap, Rect, Stroke, StrokeDash, Transform};
    let mut pm = Pixmap::new(width, height)?;
    let paint = |c: Rgb| {
        let mut p = Paint::default();
        p.set_color_rgba8(c[0], c[1], c[2], 255);
        p.anti_alias = true;
        p
    };
    for p in prims {
        match p {
            Prim::Rect { x, y, w, h, color } => {
                if let Some(r) = Rect::from_xywh(x, y, w, h) {
                    pm.fill_rect(r, &paint(color), Transform::identity(), None);
                }
            }
            Prim::Line {
                pts,
                color,
                width,
                dash,
            } => {
                let mut pb = PathBuilder::new();
                pb.move_to(pts[0].0, pts[0].1);
                for &(x, y) in &pts[1..] {
                    pb.line_to(x, y);
                }
                if let Some(path) = pb.finish() {
                    let stroke = Stroke {
                        width,
                        dash: StrokeDash::new(dash.pattern().to_vec(), 0.0),
                        ..Stroke::default()
                    };
                    pm.stroke_path(&path, &paint(color), &stroke, Transform::identity(), None);
                }
            }
            Prim::Text { cmds, color, .. } => {
                let mut pb = PathBuilder::new();
                for c in cmds {
                    match c {
                        Cmd::M(x, y) => pb.move_to(x, y),
                        Cmd::L(x, y) => pb.line_to(x, y),
                        Cmd::Q(a, b, x, y) => pb.quad_to(a, b, x, y),
                        Cmd::C(a, b, c2, d2, x, y) => pb.cubic_to(a, b, c2, d2, x, y),
                        Cmd::Z => pb.close(),
                    }
                }
                if let Some(path) = pb.finish() {
                    pm.fill_path(
                        &path,
                        &paint(color),
                        FillRule::Winding,
                        Transform::identity(),
                        None,
                    );
                }
            }
        }
    }
    encode_rgb(&pm)
}

/// The pixmap as an 8-bit RGB PNG, compressed for speed. Every figure is drawn on an
/// opaque white background, so its premultiplied pixels are its colours and the alpha
/// channel carries nothing.
pub(super) fn encode_rgb(pm: &tiny_skia::Pixmap) -> Option<Vec<u8>> {
    let data = pm.data();
    let mut rgb = vec![0u8; data.len() / 4 * 3];
    for (o, p) in rgb.chunks_exact_mut(3).zip(data.chunks_exact(4)) {
        o.copy_from_slice(&p[..3]);
    }
    let mut out = Vec::with_capacity(rgb.len() / 8);
    {
        let mut enc = png::Encoder::new(&mut out, pm.width(), pm.height());
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        enc.set_compression(png::Compression::Fast);
        enc.set_filter(png::FilterType::Sub);
        let mut w = enc.write_header().ok()?;
        w.write_image_data(&rgb).ok()?;
        w.finish().ok()?;
    }
    Some(out)
}
