//! Text from the bundled font: glyph outlines for the PNG, advance widths for the SVG's
//! `<text>`.

use super::*;

pub(super) struct Outline<'a> {
    cmds: &'a mut Vec<Cmd>,
    x: f32,
    y: f32,
    scale: f32,
    rotate: bool,
}

impl Outline<'_> {
    fn p(&self, gx: f32, gy: f32) -> (f32, f32) {
        let (dx, dy) = (gx * self.scale, -gy * self.scale);
        if self.rotate {
            (self.x + dy, self.y - dx)
        } else {
            (self.x + dx, self.y + dy)
        }
    }
}

impl ttf_parser::OutlineBuilder for Outline<'_> {
    fn move_to(&mut self, x: f32, y: f32) {
        let (a, b) = self.p(x, y);
        self.cmds.push(Cmd::M(a, b));
    }
    fn line_to(&mut self, x: f32, y: f32) {
        let (a, b) = self.p(x, y);
        self.cmds.push(Cmd::L(a, b));
    }
    fn quad_to(&mut self, x1: f32, y1: f32, x: f32, y: f32) {
        let (a, b) = self.p(x1, y1);
        let (c, d) = self.p(x, y);
        self.cmds.push(Cmd::Q(a, b, c, d));
    }
    fn curve_to(&mut self, x1: f32, y1: f32, x2: f32, y2: f32, x: f32, y: f32) {
        let (a, b) = self.p(x1, y1);
        let (c, d) = self.p(x2, y2);
        let (e, f) = self.p(x, y);
        self.cmds.push(Cmd::C(a, b, c, d, e, f));
    }
    fn close(&mut self) {
        self.cmds.push(Cmd::Z);
    }
}

/// Where text sits against its anchor point.
#[derive(Clone, Copy)]
pub(super) enum Anchor {
    Start,
    Middle,
    End,
}

pub(super) fn text(
    face: &ttf_parser::Face<'_>,
    s: &str,
    x: f32,
    y: f32,
    size: f32,
    anchor: Anchor,
    rotate: bool,
) -> Prim {
    glyphs(face, s, x, y, size, anchor, rotate, BLACK)
}

/// Horizontal text in a colour.
pub(super) fn text_in(
    face: &ttf_parser::Face<'_>,
    s: &str,
    x: f32,
    y: f32,
    size: f32,
    anchor: Anchor,
    color: Rgb,
) -> Prim {
    glyphs(face, s, x, y, size, anchor, false, color)
}

#[allow(clippy::too_many_arguments)]
pub(super) fn glyphs(
    face: &ttf_parser::Face<'_>,
    s: &str,
    x: f32,
    y: f32,
    size: f32,
    anchor: Anchor,
    rotate: bool,
    color: Rgb,
) -> Prim {
    let scale = size / f32::from(face.units_per_em());
    let advance: f32 = s
        .chars()
        .filter_map(|c| face.glyph_index(c))
        .map(|g| f32::from(face.glyph_hor_advance(g).unwrap_or(0)) * scale)
        .sum();
    let shift = match anchor {
        Anchor::Start => 0.0,
        Anchor::Middle => advance / 2.0,
        Anchor::End => advance,
    };
    let mut cmds = Vec::new();
    let mut pen = -shift;
    for c in s.chars() {
        let Some(g) = face.glyph_index(c).or_else(|| face.glyph_index('?')) else {
            continue;
        };
        let (ox, oy) = if rotate { (x, y - pen) } else { (x + pen, y) };
        let mut o = Outline {
            cmds: &mut cmds,
            x: ox,
            y: oy,
            scale,
            rotate,
        };
        let _ = face.outline_glyph(g, &mut o);
        pen += f32::from(face.glyph_hor_advance(g).unwrap_or(0)) * scale;
    }
    Prim::Text {
        s: s.to_string(),
        x,
        y,
        size,
        anchor,
        rotate,
        advance,
        cmds,
        color,
    }
}
