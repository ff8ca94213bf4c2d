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
/// channel carries nothing. The rows are converted, filtered (`Sub`) and compressed one
/// at a time, so no RGB copy of the image is held: the bytes are those of the `png`
/// crate's `write_image_data` with `Compression::Fast` and `FilterType::Sub` (its
/// `fdeflate` compressor, and a stored stream where that would be smaller), which
/// the tests compare with.
pub(super) fn encode_rgb(pm: &tiny_skia::Pixmap) -> Option<Vec<u8>> {
    use std::io::Cursor;
    const BPP: usize = 3;
    let width = pm.width() as usize;
    let rows = pm.height() as usize;
    let row_len = width * BPP;
    // One RGB row, the one before it, and the filtered row with its filter-type byte.
    let mut line = vec![0u8; row_len];
    let mut filtered = vec![0u8; row_len + 1];
    filtered[0] = png::FilterType::Sub as u8;
    let rgb_row = |y: usize, out: &mut [u8]| {
        let px = &pm.data()[y * width * 4..(y + 1) * width * 4];
        for (o, p) in out.chunks_exact_mut(BPP).zip(px.chunks_exact(4)) {
            o.copy_from_slice(&p[..BPP]);
        }
    };
    let mut z = fdeflate::Compressor::new(Cursor::new(Vec::new())).ok()?;
    for y in 0..rows {
        rgb_row(y, &mut line);
        filtered[1..=BPP].copy_from_slice(&line[..BPP]);
        for i in BPP..row_len {
            filtered[1 + i] = line[i].wrapping_sub(line[i - BPP]);
        }
        z.write_data(&filtered).ok()?;
    }
    let mut idat = z.finish().ok()?.into_inner();
    if idat.len() > fdeflate::StoredOnlyCompressor::<()>::compressed_size((row_len + 1) * rows) {
        let mut z = fdeflate::StoredOnlyCompressor::new(Cursor::new(Vec::new())).ok()?;
        for y in 0..rows {
            rgb_row(y, &mut line);
            z.write_data(&[0]).ok()?;
            z.write_data(&line).ok()?;
        }
        idat = z.finish().ok()?.into_inner();
    }
    let mut out = Vec::with_capacity(idat.len() + 128);
    {
        let mut w = rgb_header(&mut out, pm)?;
        w.write_chunk(png::chunk::IDAT, &idat).ok()?;
        w.finish().ok()?;
    }
    Some(out)
}

/// A PNG writer for `pm` as 8-bit RGB, fast compression, `Sub` filter, its header written.
fn rgb_header<'a>(
    out: &'a mut Vec<u8>,
    pm: &tiny_skia::Pixmap,
) -> Option<png::Writer<&'a mut Vec<u8>>> {
    let mut enc = png::Encoder::new(out, pm.width(), pm.height());
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    enc.set_compression(png::Compression::Fast);
    enc.set_filter(png::FilterType::Sub);
    enc.write_header().ok()
}

/// The `png` crate's own encoding of the same pixmap (what [`encode_rgb`] reproduces).
#[cfg(test)]
pub(super) fn encode_rgb_whole(pm: &tiny_skia::Pixmap) -> Option<Vec<u8>> {
    let data = pm.data();
    let mut rgb = vec![0u8; data.len() / 4 * 3];
    for (o, p) in rgb.chunks_exact_mut(3).zip(data.chunks_exact(4)) {
        o.copy_from_slice(&p[..3]);
    }
    let mut out = Vec::new();
    {
        let mut w = rgb_header(&mut out, pm)?;
        w.write_image_data(&rgb).ok()?;
        w.finish().ok()?;
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A pixmap of `w` x `h` opaque pixels from `f(x, y)`.
    fn pixmap(w: u32, h: u32, f: impl Fn(u32, u32) -> [u8; 3]) -> tiny_skia::Pixmap {
        let mut pm = tiny_skia::Pixmap::new(w, h).unwrap();
        for (i, px) in pm.data_mut().chunks_exact_mut(4).enumerate() {
            let (x, y) = (i as u32 % w, i as u32 / w);
            px[..3].copy_from_slice(&f(x, y));
            px[3] = 255;
        }
        pm
    }

    #[test]
    fn rows_streamed_encode_to_the_png_crates_bytes() {
        // A figure-like image (flat white, a few lines: fdeflate's compressed stream),
        // and noise (where the stored stream is the smaller, so that branch is taken).
        let figure = pixmap(97, 31, |x, y| {
            if x % 13 == 0 || y == 7 {
                [0, 114, 178]
            } else {
                [255, 255, 255]
            }
        });
        let mut state = 0x2545_f491_4f6c_dd1d_u64;
        let noise: Vec<[u8; 3]> = (0..64 * 9)
            .map(|_| {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                let b = state.to_le_bytes();
                [b[0], b[1], b[2]]
            })
            .collect();
        let noise = pixmap(64, 9, |x, y| noise[(y * 64 + x) as usize]);
        for pm in [&figure, &noise] {
            let ours = encode_rgb(pm).unwrap();
            assert_eq!(ours, encode_rgb_whole(pm).unwrap());
            let decoded = png::Decoder::new(ours.as_slice()).read_info().unwrap();
            assert_eq!(decoded.info().width, pm.width());
        }
        let stored = encode_rgb(&noise).unwrap().len();
        assert!(stored > 64 * 9 * 3, "noise does not compress: {stored} B");
    }
}
