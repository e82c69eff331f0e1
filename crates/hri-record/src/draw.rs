//! The robot drawn: postures as line segments between the link origins of the URDF's joints
//! (forward kinematics of [`TfTree`]), in two views: **front** (the robot seen from in front,
//! its left arm on the right of the picture: horizontal = world y, vertical = world z) and
//! **side** (seen from its right: horizontal = world x, forward to the right). Left arm blue,
//! right arm red, torso and head grey, hands as dots.
//!
//! [`Strip`]: rows of snapshots, each row drawn in both views (two picture rows), saved as PNG
//! and SVG; [`save_animation`]: an animated GIF of a trajectory, both views side by side. Text
//! uses DejaVu Sans embedded in the binary, as in the experiment's figures, so drawing works
//! on a machine without system fonts. Every file is written atomically.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::{register_font, FontStyle};

use crate::tf::TfTree;
use crate::RecordError;

/// Font family the embedded DejaVu Sans is registered under ([`ensure_font`]).
pub const FONT: &str = "sans-serif";
const LEFT: RGBColor = RGBColor(31, 119, 180);
const RIGHT: RGBColor = RGBColor(214, 39, 40);
const BODY: RGBColor = RGBColor(70, 70, 70);
const GROUND: RGBColor = RGBColor(170, 170, 170);

/// The embedded font could not be registered ([`ensure_font`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[error("the embedded DejaVu font could not be registered")]
pub struct FontError;

/// Registers DejaVu Sans (regular and bold), embedded in the binary, as plotters' [`FONT`]
/// once per process: the one font setup of both plotting stacks (these drawings and the
/// experiment's figures), so text renders on a machine without system fonts.
pub fn ensure_font() -> Result<(), FontError> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| {
        register_font(FONT, FontStyle::Normal, dejavu::sans::regular()).is_ok()
            && register_font(FONT, FontStyle::Bold, dejavu::sans::bold()).is_ok()
    });
    if ok {
        Ok(())
    } else {
        Err(FontError)
    }
}

/// A view of the robot: which world axis is horizontal in the picture.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum View {
    /// Seen from in front: horizontal = world y (the robot's left on the picture's right).
    Front,
    /// Seen from the robot's right: horizontal = world x (forward to the right).
    Side,
}

impl View {
    /// Display name.
    pub fn name(self) -> &'static str {
        match self {
            View::Front => "front",
            View::Side => "side",
        }
    }

    fn h(self, p: &[f64; 3]) -> f64 {
        match self {
            View::Front => p[1],
            View::Side => p[0],
        }
    }
}

/// One posture to draw: its caption and its joint angles (all joints of the model, rad).
#[derive(Clone, Debug, PartialEq)]
pub struct Snapshot {
    /// Caption (e.g. `t = 2.5 s`).
    pub label: String,
    /// Joint angles, rad, the model's order.
    pub q: Vec<f64>,
}

/// A row of snapshots with a title (drawn once per view).
#[derive(Clone, Debug, PartialEq)]
pub struct StripRow {
    /// Row title (e.g. the primitive).
    pub title: String,
    /// The snapshots, left to right.
    pub snapshots: Vec<Snapshot>,
}

/// The segments of one posture, with their colours and the hands.
#[derive(Clone, Debug)]
struct Pose {
    segs: Vec<([f64; 3], [f64; 3], RGBColor)>,
    hands: Vec<([f64; 3], RGBColor)>,
}

fn colour_of(link: &str) -> RGBColor {
    if link.starts_with("left_arm") {
        LEFT
    } else if link.starts_with("right_arm") {
        RIGHT
    } else {
        BODY
    }
}

fn pose(tf: &mut TfTree, q: &[f64]) -> Result<Pose, RecordError> {
    let mut raw = Vec::new();
    tf.segments(q, &mut raw)?;
    let edges = tf.edges();
    let mut segs = Vec::with_capacity(raw.len());
    let mut hands = Vec::new();
    for (e, (a, b)) in edges.iter().zip(raw) {
        let c = colour_of(&e.child);
        segs.push((a, b, c));
        if e.child.ends_with("flange") {
            hands.push((b, c));
        }
    }
    Ok(Pose { segs, hands })
}

/// World-to-pixel mapping shared by every cell of a picture (equal aspect, same scale in both
/// views).
#[derive(Clone, Copy, Debug)]
struct Frame {
    /// Centre of the horizontal range per view (front, side), m.
    hc: [f64; 2],
    /// Centre of the vertical range, m.
    zc: f64,
    /// Pixels per metre.
    scale: f64,
}

impl Frame {
    fn fit(poses: &[&Pose], w: u32, h: u32) -> Frame {
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for p in poses {
            for (a, b, _) in &p.segs {
                for v in [a, b] {
                    for i in 0..3 {
                        lo[i] = lo[i].min(v[i]);
                        hi[i] = hi[i].max(v[i]);
                    }
                }
            }
        }
        let span_y = (hi[1] - lo[1]).max(0.1);
        let span_x = (hi[0] - lo[0]).max(0.1);
        let span_z = (hi[2] - lo[2]).max(0.1);
        let margin = 1.12;
        let scale = (w as f64 / (span_y.max(span_x) * margin)).min(h as f64 / (span_z * margin));
        Frame {
            hc: [(hi[1] + lo[1]) / 2.0, (hi[0] + lo[0]) / 2.0],
            zc: (hi[2] + lo[2]) / 2.0,
            scale,
        }
    }

    fn px(&self, view: View, p: &[f64; 3], w: u32, h: u32, top: i32) -> (i32, i32) {
        let hc = if view == View::Front {
            self.hc[0]
        } else {
            self.hc[1]
        };
        let x = w as f64 / 2.0 + (view.h(p) - hc) * self.scale;
        // Leave the caption band (top) out of the drawing's centre.
        let y = top as f64 + (h as f64 - top as f64) / 2.0 - (p[2] - self.zc) * self.scale;
        (x.round() as i32, y.round() as i32)
    }
}

fn draw_pose<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    pose: &Pose,
    frame: &Frame,
    view: View,
    caption: &str,
) -> Result<(), String> {
    let (w, h) = area.dim_in_pixel();
    let top = 22;
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    // Ground (z = 0) across the cell.
    let g = frame.px(view, &[0.0, 0.0, 0.0], w, h, top).1;
    area.draw(&PathElement::new(
        vec![(4, g), (w as i32 - 4, g)],
        GROUND.stroke_width(2),
    ))
    .map_err(e)?;
    // Far arm first in the side view (the left arm is behind the right one seen from the right).
    let mut order: Vec<usize> = (0..pose.segs.len()).collect();
    if view == View::Side {
        order.sort_by_key(|&i| match pose.segs[i].2 {
            c if c == LEFT => 0,
            c if c == BODY => 1,
            _ => 2,
        });
    }
    for i in order {
        let (a, b, c) = &pose.segs[i];
        let (pa, pb) = (frame.px(view, a, w, h, top), frame.px(view, b, w, h, top));
        area.draw(&PathElement::new(vec![pa, pb], c.stroke_width(4)))
            .map_err(e)?;
        area.draw(&Circle::new(pb, 2, c.filled())).map_err(e)?;
    }
    for (p, c) in &pose.hands {
        let pp = frame.px(view, p, w, h, top);
        area.draw(&Circle::new(pp, 6, c.filled())).map_err(e)?;
        area.draw(&Circle::new(pp, 6, BLACK.stroke_width(1)))
            .map_err(e)?;
    }
    area.draw(&Text::new(
        caption.to_string(),
        (6, 4),
        (FONT, 15).into_font().color(&BLACK),
    ))
    .map_err(e)?;
    Ok(())
}

/// A grid of postures: every row of snapshots drawn in the front view, then in the side view.
#[derive(Clone, Debug)]
pub struct Strip {
    title: String,
    rows: Vec<(String, Vec<(String, Pose)>)>,
    cell: (u32, u32),
    frame: Frame,
}

const TITLE_H: u32 = 44;
const ROW_TITLE_W: u32 = 120;

impl Strip {
    /// Computes the postures of `rows` (each snapshot must have all the model's joints) in
    /// cells of `cell` pixels.
    pub fn new(
        tf: &mut TfTree,
        title: &str,
        rows: &[StripRow],
        cell: (u32, u32),
    ) -> Result<Strip, RecordError> {
        if rows.is_empty() || rows.iter().any(|r| r.snapshots.is_empty()) {
            return Err(RecordError::Config {
                msg: "a strip needs at least one row of at least one snapshot".into(),
            });
        }
        let mut out = Vec::with_capacity(rows.len());
        for r in rows {
            let mut poses = Vec::with_capacity(r.snapshots.len());
            for s in &r.snapshots {
                let p = pose(tf, &s.q).map_err(|e| RecordError::Config {
                    msg: format!("row '{}', snapshot '{}': {e}", r.title, s.label),
                })?;
                poses.push((s.label.clone(), p));
            }
            out.push((r.title.clone(), poses));
        }
        let all: Vec<&Pose> = out
            .iter()
            .flat_map(|(_, ps)| ps.iter().map(|(_, p)| p))
            .collect();
        let frame = Frame::fit(&all, cell.0, cell.1 - 22);
        Ok(Strip {
            title: title.to_string(),
            rows: out,
            cell,
            frame,
        })
    }

    /// The picture's size, px.
    pub fn size(&self) -> (u32, u32) {
        let cols = self.rows.iter().map(|(_, p)| p.len()).max().unwrap_or(1) as u32;
        (
            ROW_TITLE_W + cols * self.cell.0,
            TITLE_H + 2 * self.rows.len() as u32 * self.cell.1,
        )
    }

    fn render<DB: DrawingBackend>(&self, root: DrawingArea<DB, Shift>) -> Result<(), String> {
        ensure_font().map_err(|e| e.to_string())?;
        let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
        root.fill(&WHITE).map_err(e)?;
        let (tw, _) = root.dim_in_pixel();
        root.draw(&Text::new(
            self.title.clone(),
            (tw as i32 / 2, 10),
            (FONT, 24)
                .into_font()
                .style(FontStyle::Bold)
                .color(&BLACK)
                .pos(plotters::style::text_anchor::Pos::new(
                    plotters::style::text_anchor::HPos::Center,
                    plotters::style::text_anchor::VPos::Top,
                )),
        ))
        .map_err(e)?;
        let (cw, ch) = (self.cell.0 as i32, self.cell.1 as i32);
        let mut r = 0;
        for (title, poses) in &self.rows {
            for view in [View::Front, View::Side] {
                let y0 = TITLE_H as i32 + r * ch;
                root.draw(&Text::new(
                    title.clone(),
                    (10, y0 + ch / 2 - 22),
                    (FONT, 22).into_font().style(FontStyle::Bold).color(&BLACK),
                ))
                .map_err(e)?;
                root.draw(&Text::new(
                    format!("{} view", view.name()),
                    (10, y0 + ch / 2 + 6),
                    (FONT, 16).into_font().color(&BLACK),
                ))
                .map_err(e)?;
                for (c, (label, p)) in poses.iter().enumerate() {
                    let x0 = ROW_TITLE_W as i32 + c as i32 * cw;
                    let cell = root.clone().shrink((x0, y0), (self.cell.0, self.cell.1));
                    cell.draw(&Rectangle::new(
                        [(0, 0), (cw - 1, ch - 1)],
                        RGBColor(225, 225, 225).stroke_width(1),
                    ))
                    .map_err(e)?;
                    draw_pose(&cell, p, &self.frame, view, label)?;
                }
                r += 1;
            }
        }
        root.present().map_err(e)?;
        Ok(())
    }

    /// The picture as SVG text.
    pub fn render_svg(&self) -> Result<String, String> {
        let mut svg = String::new();
        {
            let root = SVGBackend::with_string(&mut svg, self.size()).into_drawing_area();
            self.render(root)?;
        }
        Ok(svg)
    }

    /// The picture as RGB pixels (row-major, 3 bytes a pixel).
    pub fn render_rgb(&self) -> Result<Vec<u8>, String> {
        let (w, h) = self.size();
        let mut buf = vec![255u8; (w * h * 3) as usize];
        {
            let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
            self.render(root)?;
        }
        Ok(buf)
    }

    /// Writes `<stem>.png` and `<stem>.svg` atomically; returns their paths.
    pub fn save(&self, stem: &Path) -> Result<(PathBuf, PathBuf), RecordError> {
        let png = with_suffix(stem, "png");
        let svg = with_suffix(stem, "svg");
        let derr = |p: &Path| {
            let p = p.to_path_buf();
            move |msg: String| RecordError::Draw { path: p, msg }
        };
        let (w, h) = self.size();
        let rgb = self.render_rgb().map_err(derr(&png))?;
        write_file(&png, &encode_png(&rgb, w, h).map_err(derr(&png))?)?;
        write_file(&svg, self.render_svg().map_err(derr(&svg))?.as_bytes())?;
        Ok((png, svg))
    }
}

/// `stem` with `.ext` appended (a stem may contain dots: `trial.BC.3` stays whole).
pub fn with_suffix(stem: &Path, ext: &str) -> PathBuf {
    let mut s = stem.as_os_str().to_owned();
    s.push(".");
    s.push(ext);
    PathBuf::from(s)
}

fn encode_png(rgb: &[u8], w: u32, h: u32) -> Result<Vec<u8>, String> {
    use image::ImageEncoder;
    let mut out = Vec::new();
    image::codecs::png::PngEncoder::new(&mut out)
        .write_image(rgb, w, h, image::ColorType::Rgb8)
        .map_err(|e| e.to_string())?;
    Ok(out)
}

fn write_file(path: &Path, bytes: &[u8]) -> Result<(), RecordError> {
    pvrnn_core::fileio::write_atomic(path, bytes).map_err(|e| RecordError::Io {
        path: path.to_path_buf(),
        // The bare cause: RecordError::Io names the file.
        msg: match e {
            pvrnn_core::fileio::FileError::Io { source, .. } => source.to_string(),
            other => other.to_string(),
        },
    })
}

/// Writes an animated GIF of `frames` (caption and posture each) to `path`, both views side by
/// side in cells of `cell` pixels, `delay_ms` per frame (rounded to 10 ms), looping. The
/// scale is fixed over the animation.
pub fn save_animation(
    tf: &mut TfTree,
    title: &str,
    frames: &[Snapshot],
    cell: (u32, u32),
    delay_ms: u32,
    path: &Path,
) -> Result<PathBuf, RecordError> {
    if frames.is_empty() {
        return Err(RecordError::Config {
            msg: "an animation needs at least one posture".into(),
        });
    }
    let derr = |msg: String| RecordError::Draw {
        path: path.to_path_buf(),
        msg,
    };
    ensure_font().map_err(|e| derr(e.to_string()))?;
    let poses: Vec<Pose> = frames
        .iter()
        .map(|s| pose(tf, &s.q))
        .collect::<Result<_, _>>()?;
    let refs: Vec<&Pose> = poses.iter().collect();
    let frame = Frame::fit(&refs, cell.0, cell.1 - 22);
    let (w, h) = (2 * cell.0, cell.1 + 30);
    let mut gif_bytes = Vec::new();
    {
        let mut enc = gif::Encoder::new(&mut gif_bytes, w as u16, h as u16, &[])
            .map_err(|e| derr(e.to_string()))?;
        enc.set_repeat(gif::Repeat::Infinite)
            .map_err(|e| derr(e.to_string()))?;
        let mut buf = vec![255u8; (w * h * 3) as usize];
        for (s, p) in frames.iter().zip(&poses) {
            buf.iter_mut().for_each(|v| *v = 255);
            {
                let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
                let e = |e: DrawingAreaErrorKind<_>| derr(e.to_string());
                root.fill(&WHITE).map_err(e)?;
                root.draw(&Text::new(
                    format!("{title}   {}", s.label),
                    (8, 6),
                    (FONT, 18).into_font().style(FontStyle::Bold).color(&BLACK),
                ))
                .map_err(e)?;
                for (i, view) in [View::Front, View::Side].into_iter().enumerate() {
                    let cellar = root
                        .clone()
                        .shrink((i as i32 * cell.0 as i32, 30), (cell.0, cell.1));
                    draw_pose(&cellar, p, &frame, view, &format!("{} view", view.name()))
                        .map_err(derr)?;
                }
                root.present().map_err(e)?;
            }
            let mut f = gif::Frame::from_rgb_speed(w as u16, h as u16, &buf, 10);
            f.delay = (delay_ms / 10).max(1) as u16;
            enc.write_frame(&f).map_err(|e| derr(e.to_string()))?;
        }
    }
    write_file(path, &gif_bytes)?;
    Ok(path.to_path_buf())
}

/// Evenly spaced indices `0..n` (`k` of them, first and last included when `k > 1`).
pub fn spaced(n: usize, k: usize) -> Vec<usize> {
    match (n, k) {
        (0, _) | (_, 0) => vec![],
        (_, 1) => vec![0],
        _ => (0..k)
            .map(|i| ((i * (n - 1)) as f64 / (k - 1) as f64).round() as usize)
            .collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spaced_covers_the_ends() {
        assert_eq!(spaced(10, 4), vec![0, 3, 6, 9]);
        assert_eq!(spaced(5, 1), vec![0]);
        assert!(spaced(0, 3).is_empty());
    }

    #[test]
    fn a_raised_arm_is_drawn_higher() {
        // The left shoulder's pitch (joint 2) lifts the arm sideways: its hand rises in the
        // front view. Check the geometry the drawing uses, and that a strip renders.
        let mut tf = TfTree::torobo().unwrap();
        let rest = vec![0.0; 16];
        let mut up = rest.clone();
        up[1] = 1.2;
        let a = pose(&mut tf, &rest).unwrap();
        let b = pose(&mut tf, &up).unwrap();
        let z = |p: &Pose| p.hands.iter().find(|(_, c)| *c == LEFT).unwrap().0[2];
        assert!((z(&b) - z(&a)).abs() > 0.1, "{} vs {}", z(&a), z(&b));
        let strip = Strip::new(
            &mut tf,
            "test",
            &[StripRow {
                title: "A".into(),
                snapshots: vec![
                    Snapshot {
                        label: "rest".into(),
                        q: rest,
                    },
                    Snapshot {
                        label: "up".into(),
                        q: up,
                    },
                ],
            }],
            (200, 220),
        )
        .unwrap();
        let (w, h) = strip.size();
        let rgb = strip.render_rgb().unwrap();
        assert_eq!(rgb.len(), (w * h * 3) as usize);
        // Some pixels are the left arm's blue.
        assert!(rgb.chunks(3).any(|p| p == [LEFT.0, LEFT.1, LEFT.2]));
        assert!(strip.render_svg().unwrap().contains("<svg"));
    }

    #[test]
    fn bad_inputs_are_errors() {
        let mut tf = TfTree::torobo().unwrap();
        assert!(Strip::new(&mut tf, "t", &[], (100, 100)).is_err());
        let bad = StripRow {
            title: "A".into(),
            snapshots: vec![Snapshot {
                label: "s".into(),
                q: vec![0.0; 12],
            }],
        };
        let e = Strip::new(&mut tf, "t", &[bad], (100, 100)).unwrap_err();
        assert!(e.to_string().contains("row 'A'"), "{e}");
        let dir = tempfile::tempdir().unwrap();
        assert!(save_animation(
            &mut tf,
            "t",
            &[],
            (100, 100),
            100,
            &dir.path().join("a.gif")
        )
        .is_err());
    }
}
