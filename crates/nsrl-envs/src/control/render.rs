//! A small native rasteriser for dm_control's cartpole as its `fixed`
//! camera sees it, so pixel-based learners run without MuJoCo or OpenGL.
//!
//! The camera of the XML sits at `(0, −4, 1)` looking along +y with
//! MuJoCo's default vertical field of view of 45°; the image is a pinhole
//! projection of the scene with flat colours (no lighting, shadows,
//! reflections or anti-aliasing), painted back to front:
//!
//! 1. the skybox: one flat colour (dm_control's gradient skybox texture
//!    starts from `rgb1 = (.4, .6, .8)`, i.e. RGB (102, 153, 204), the colour
//!    the thesis's Chapter 6 darkens);
//! 2. the floor: the plane `z = −0.05` out to its far edge at `y = 4`, seen
//!    below the horizon (one flat colour: the mean of the `grid` checker's
//!    two colours);
//! 3. the rails: the two capsules at `z = 1` (`decoration` material),
//!    drawn as one horizontal band at least one pixel high;
//! 4. the pole: the capsule from the hinge at the cart's centre, radius
//!    0.045 m, drawn at least 1.5 pixels wide so that its angle stays
//!    visible at 32 × 32;
//! 5. the cart: the box's front face (`0.4 × 0.2` m, at `y = −0.15`), which
//!    hides the bottom of the pole as in MuJoCo.
//!
//! Pixels are sampled at their centres. The output is `f32` in `[0, 1]`,
//! row 0 at the top, `H × W × 3` (nsrl's image convention, as
//! [`crate::pixels`]). It is not MuJoCo's picture pixel for pixel, but the
//! same geometry: the cart's position and the pole's angle appear where the
//! `fixed` camera would show them.

/// Colours of the scene, each an RGB triple in `[0, 255]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SceneColors {
    /// The skybox (background), RGB (102, 153, 204).
    pub skybox: [f64; 3],
    /// dm_control's `self` material (cart and pole), rgba `.7 .5 .3`:
    /// RGB (178.5, 127.5, 76.5).
    pub body: [f64; 3],
    /// The floor: the mean of the `grid` texture's `.1 .2 .3` and `.2 .3 .4`.
    pub floor: [f64; 3],
    /// The rails: the `decoration` material, rgba `.3 .5 .7`.
    pub rail: [f64; 3],
}

impl Default for SceneColors {
    fn default() -> Self {
        SceneColors {
            skybox: [102.0, 153.0, 204.0],
            body: [0.7 * 255.0, 0.5 * 255.0, 0.3 * 255.0],
            floor: [0.15 * 255.0, 0.25 * 255.0, 0.35 * 255.0],
            rail: [0.3 * 255.0, 0.5 * 255.0, 0.7 * 255.0],
        }
    }
}

/// What [`Renderer::render_into`] draws: the cart position, the pole angle
/// and the pole's length (a hidden parameter may change it).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// Cart position `x`, m.
    pub x: f64,
    /// Pole angle `θ` from upright, rad (positive tilts towards +x, which
    /// is to the right in the image).
    pub theta: f64,
    /// Length of the pole, m (1).
    pub pole_length: f64,
}

/// The camera's vertical field of view, degrees (MuJoCo's default `fovy`).
pub const FOVY_DEG: f64 = 45.0;
/// The camera's position along y (it looks along +y), m.
const CAMERA_Y: f64 = -4.0;
/// The camera's height, m.
const CAMERA_Z: f64 = 1.0;
/// Height of the slider (rails, cart centre, hinge), m.
const RAIL_Z: f64 = 1.0;
/// Half-thickness of a rail capsule, m.
const RAIL_RADIUS: f64 = 0.02;
/// Half-size of the cart box along x and z, m.
const CART_HALF: [f64; 2] = [0.2, 0.1];
/// Depth of the cart box's front face (y = −0.15), m from the camera.
const CART_FRONT_DEPTH: f64 = 4.0 - 0.15;
/// The pole's radius, m.
const POLE_RADIUS: f64 = 0.045;
/// Height of the floor plane and the y of its far edge, m.
const FLOOR_Z: f64 = -0.05;
const FLOOR_FAR_Y: f64 = 4.0;

/// Renders cartpole frames of a fixed size.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Renderer {
    height: usize,
    width: usize,
    /// Focal length in pixels (`(H/2) / tan(fovy/2)`).
    focal: f64,
}

impl Renderer {
    /// Smallest allowed image side, pixels.
    pub const MIN_SIZE: usize = 16;
    /// Largest allowed image side, pixels.
    pub const MAX_SIZE: usize = 512;

    /// A renderer for `height × width` images (each side in
    /// [`Renderer::MIN_SIZE`]`..=`[`Renderer::MAX_SIZE`]; `None` otherwise).
    pub fn new(height: usize, width: usize) -> Option<Self> {
        let ok = |s: usize| (Self::MIN_SIZE..=Self::MAX_SIZE).contains(&s);
        if !ok(height) || !ok(width) {
            return None;
        }
        let focal = 0.5 * height as f64 / (0.5 * FOVY_DEG.to_radians()).tan();
        Some(Renderer {
            height,
            width,
            focal,
        })
    }

    /// Image height, pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// Image width, pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// The number of `f32` values of one frame (`H · W · 3`).
    pub fn len(&self) -> usize {
        self.height * self.width * 3
    }

    /// Always false (a frame has at least 16 × 16 pixels).
    pub fn is_empty(&self) -> bool {
        false
    }

    /// The image column (fractional, 0 at the left edge) where world `x`
    /// at `depth` metres from the camera appears.
    pub fn column_of(&self, x: f64, depth: f64) -> f64 {
        0.5 * self.width as f64 + x / depth * self.focal
    }

    /// The image row (fractional, 0 at the top edge) where height `z` at
    /// `depth` metres from the camera appears.
    pub fn row_of(&self, z: f64, depth: f64) -> f64 {
        0.5 * self.height as f64 - (z - CAMERA_Z) / depth * self.focal
    }

    /// A new frame of `pose` in `colors`.
    pub fn render(&self, pose: &Pose, colors: &SceneColors) -> Vec<f32> {
        let mut out = Vec::new();
        self.render_into(pose, colors, &mut out);
        out
    }

    /// Draws a frame of `pose` in `colors` into `out` (resized to
    /// [`Renderer::len`]).
    pub fn render_into(&self, pose: &Pose, colors: &SceneColors, out: &mut Vec<f32>) {
        let rgb = |c: &[f64; 3]| c.map(|v| (v / 255.0) as f32);
        let (sky, floor, rail, body) = (
            rgb(&colors.skybox),
            rgb(&colors.floor),
            rgb(&colors.rail),
            rgb(&colors.body),
        );
        out.clear();
        out.resize(self.len(), 0.0);
        let (h, w, f) = (self.height, self.width, self.focal);
        // Scene depths from the camera.
        let d_pole = -CAMERA_Y;
        let d_floor_far = FLOOR_FAR_Y - CAMERA_Y;
        // The floor's far edge: rows below it see the floor.
        let floor_row = self.row_of(FLOOR_Z, d_floor_far);
        // The rail band: rows within the rail's radius (at least half a
        // pixel) of the slider's height.
        let rail_row = self.row_of(RAIL_Z, d_pole);
        let rail_half = (RAIL_RADIUS / d_pole * f).max(0.5);
        // The pole segment in the image plane (pixels), from the hinge at
        // the cart's centre to the tip; its half-width at least 0.75 px.
        let (s, c) = pose.theta.sin_cos();
        let p0 = (self.column_of(pose.x, d_pole), self.row_of(RAIL_Z, d_pole));
        let p1 = (
            self.column_of(pose.x + pose.pole_length * s, d_pole),
            self.row_of(RAIL_Z + pose.pole_length * c, d_pole),
        );
        let pole_half = (POLE_RADIUS / d_pole * f).max(0.75);
        // The cart's front face, in pixels.
        let cart_c = [
            self.column_of(pose.x - CART_HALF[0], CART_FRONT_DEPTH),
            self.column_of(pose.x + CART_HALF[0], CART_FRONT_DEPTH),
        ];
        let cart_r = [
            self.row_of(RAIL_Z + CART_HALF[1], CART_FRONT_DEPTH),
            self.row_of(RAIL_Z - CART_HALF[1], CART_FRONT_DEPTH),
        ];
        for r in 0..h {
            let y = r as f64 + 0.5;
            let row_bg = if y > floor_row {
                floor
            } else if (y - rail_row).abs() <= rail_half {
                rail
            } else {
                sky
            };
            let in_cart_rows = y >= cart_r[0] && y <= cart_r[1];
            for col in 0..w {
                let x = col as f64 + 0.5;
                let mut px = row_bg;
                if dist_to_segment((x, y), p0, p1) <= pole_half {
                    px = body;
                }
                if in_cart_rows && x >= cart_c[0] && x <= cart_c[1] {
                    px = body;
                }
                let i = (r * w + col) * 3;
                out[i..i + 3].copy_from_slice(&px);
            }
        }
    }
}

/// Euclidean distance from point `p` to the segment `a`–`b`.
fn dist_to_segment(p: (f64, f64), a: (f64, f64), b: (f64, f64)) -> f64 {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let len2 = dx * dx + dy * dy;
    let t = if len2 > 0.0 {
        (((p.0 - a.0) * dx + (p.1 - a.1) * dy) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let (ex, ey) = (p.0 - (a.0 + t * dx), p.1 - (a.1 + t * dy));
    (ex * ex + ey * ey).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pose(x: f64, theta: f64) -> Pose {
        Pose {
            x,
            theta,
            pole_length: 1.0,
        }
    }

    fn px(img: &[f32], w: usize, r: usize, c: usize) -> [f32; 3] {
        let i = (r * w + c) * 3;
        [img[i], img[i + 1], img[i + 2]]
    }

    #[test]
    fn geometry_by_hand_at_64() {
        // f = 32 / tan(22.5°) = 77.25 px; at depth 4 one metre is 19.31 px.
        let r = Renderer::new(64, 64).unwrap();
        assert!((r.focal - 77.254_833_995).abs() < 1e-6);
        // The horizon (z = 1) is the middle row; the floor's far edge at
        // depth 8 is 1.05 / 8 · 77.25 = 10.14 px below it.
        assert!((r.row_of(1.0, 4.0) - 32.0).abs() < 1e-12);
        assert!((r.row_of(-0.05, 8.0) - 42.139).abs() < 1e-3);
        let c = SceneColors::default();
        let img = r.render(&pose(0.0, 0.0), &c);
        let body = c.body.map(|v| (v / 255.0) as f32);
        let floor = c.floor.map(|v| (v / 255.0) as f32);
        // Cart centre, pole above it (tip 19.3 px up at row 12.7), floor at
        // the bottom, sky at the top.
        assert_eq!(px(&img, 64, 32, 32), body);
        assert_eq!(px(&img, 64, 20, 32), body);
        assert_eq!(px(&img, 64, 60, 5), floor);
        assert_ne!(px(&img, 64, 8, 32), body, "above the pole's tip");
    }

    #[test]
    fn sizes_are_checked() {
        assert!(Renderer::new(32, 32).is_some());
        assert!(Renderer::new(8, 32).is_none());
        assert!(Renderer::new(32, 1024).is_none());
    }
}
