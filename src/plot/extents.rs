//! The drawing's extents: a figure drawn on a backend that records the
//! bounding box of every element (text from the font's layout box, with
//! its anchor and rotation; lines and outlines widened by half their
//! stroke), so a test can prove that nothing leaves the canvas without
//! looking at pixels.

use std::cell::RefCell;
use std::rc::Rc;

use plotters::prelude::*;
use plotters_backend::{
    BackendColor, BackendCoord, BackendStyle, BackendTextStyle, DrawingErrorKind,
    text_anchor::{HPos, VPos},
};

use super::{Figure, register_font};

/// What an element is.
#[derive(Debug, Clone, PartialEq)]
pub enum Element {
    /// A text, with its content.
    Text(String),
    /// A line or path.
    Line,
    /// A rectangle.
    Rect,
    /// A circle.
    Circle,
    /// A filled polygon.
    Polygon,
    /// A single pixel.
    Pixel,
}

/// One drawn element's bounding box, canvas px (`max` exclusive).
#[derive(Debug, Clone, PartialEq)]
pub struct Drawn {
    /// The element.
    pub element: Element,
    /// Top-left.
    pub min: (i32, i32),
    /// Bottom-right (exclusive).
    pub max: (i32, i32),
}

impl Drawn {
    /// Whether the box lies within a `w x h` canvas.
    pub fn inside(&self, (w, h): (u32, u32)) -> bool {
        self.min.0 >= 0 && self.min.1 >= 0 && self.max.0 <= w as i32 && self.max.1 <= h as i32
    }
}

/// A backend that draws nothing and records every element's box.
struct Recorder {
    size: (u32, u32),
    drawn: Rc<RefCell<Vec<Drawn>>>,
}

impl Recorder {
    fn push(&mut self, element: Element, pts: &[BackendCoord], pad: i32) {
        let Some(first) = pts.first() else {
            return;
        };
        let (mut lo, mut hi) = (*first, *first);
        for p in pts {
            lo = (lo.0.min(p.0), lo.1.min(p.1));
            hi = (hi.0.max(p.0), hi.1.max(p.1));
        }
        self.drawn.borrow_mut().push(Drawn {
            element,
            min: (lo.0 - pad, lo.1 - pad),
            max: (hi.0 + 1 + pad, hi.1 + 1 + pad),
        });
    }
}

/// Half a stroke's width beyond its centre line.
fn half_stroke<S: BackendStyle>(s: &S) -> i32 {
    (s.stroke_width() as i32 - 1).max(0) / 2
}

type Result<T> = std::result::Result<T, DrawingErrorKind<std::convert::Infallible>>;

impl DrawingBackend for Recorder {
    type ErrorType = std::convert::Infallible;

    fn get_size(&self) -> (u32, u32) {
        self.size
    }
    fn ensure_prepared(&mut self) -> Result<()> {
        Ok(())
    }
    fn present(&mut self) -> Result<()> {
        Ok(())
    }
    fn draw_pixel(&mut self, point: BackendCoord, color: BackendColor) -> Result<()> {
        if color.alpha > 0.0 {
            self.push(Element::Pixel, &[point], 0);
        }
        Ok(())
    }
    fn draw_line<S: BackendStyle>(
        &mut self,
        a: BackendCoord,
        b: BackendCoord,
        s: &S,
    ) -> Result<()> {
        if s.color().alpha > 0.0 {
            self.push(Element::Line, &[a, b], half_stroke(s));
        }
        Ok(())
    }
    fn draw_rect<S: BackendStyle>(
        &mut self,
        a: BackendCoord,
        b: BackendCoord,
        s: &S,
        fill: bool,
    ) -> Result<()> {
        if s.color().alpha > 0.0 {
            let pad = if fill { 0 } else { half_stroke(s) };
            self.push(Element::Rect, &[a, b], pad);
        }
        Ok(())
    }
    fn draw_path<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        path: I,
        s: &S,
    ) -> Result<()> {
        if s.color().alpha > 0.0 {
            let pts: Vec<_> = path.into_iter().collect();
            self.push(Element::Line, &pts, half_stroke(s));
        }
        Ok(())
    }
    fn draw_circle<S: BackendStyle>(
        &mut self,
        c: BackendCoord,
        r: u32,
        s: &S,
        _fill: bool,
    ) -> Result<()> {
        if s.color().alpha > 0.0 {
            let r = r as i32;
            self.push(
                Element::Circle,
                &[(c.0 - r, c.1 - r), (c.0 + r, c.1 + r)],
                0,
            );
        }
        Ok(())
    }
    fn fill_polygon<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        vert: I,
        s: &S,
    ) -> Result<()> {
        if s.color().alpha > 0.0 {
            let pts: Vec<_> = vert.into_iter().collect();
            self.push(Element::Polygon, &pts, 0);
        }
        Ok(())
    }
    fn draw_text<T: BackendTextStyle>(
        &mut self,
        text: &str,
        style: &T,
        pos: BackendCoord,
    ) -> Result<()> {
        if style.color().alpha == 0.0 || text.is_empty() {
            return Ok(());
        }
        let ((x0, y0), (x1, y1)) = style
            .layout_box(text)
            .map_err(|e| DrawingErrorKind::FontError(Box::new(e)))?;
        let (w, h) = (x1 - x0, y1 - y0);
        // The same placement as plotters' own text rasteriser.
        let dx = match style.anchor().h_pos {
            HPos::Left => 0,
            HPos::Right => -w,
            HPos::Center => -w / 2,
        };
        let dy = match style.anchor().v_pos {
            VPos::Top => 0,
            VPos::Center => -h / 2,
            VPos::Bottom => -h,
        };
        let t = style.transform();
        let corners = [(dx, dy), (dx + w, dy), (dx, dy + h), (dx + w, dy + h)].map(|(x, y)| {
            let (x, y) = t.transform(x, y);
            (pos.0 + x, pos.1 + y)
        });
        self.push(Element::Text(text.to_string()), &corners, 0);
        Ok(())
    }
}

/// Every element `fig` draws, with its box.
pub fn extents(fig: &impl Figure) -> std::result::Result<Vec<Drawn>, String> {
    register_font();
    let drawn = Rc::new(RefCell::new(Vec::new()));
    let root = Recorder {
        size: fig.size(),
        drawn: Rc::clone(&drawn),
    }
    .into_drawing_area();
    // Not `draw_on`: its white background is the canvas, not an element
    // (plotters fills it to one past the last pixel).
    fig.draw(&root)?;
    drop(root);
    Ok(drawn.take())
}

/// The elements of `fig` that leave its canvas (empty: all inside).
pub fn outside(fig: &impl Figure) -> std::result::Result<Vec<Drawn>, String> {
    let size = fig.size();
    Ok(extents(fig)?
        .into_iter()
        .filter(|d| !d.inside(size))
        .collect())
}
