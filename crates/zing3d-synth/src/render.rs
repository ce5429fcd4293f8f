//! A CPU renderer: z-buffered rasterization of the scene's cuboids into colour, planar depth (metres,
//! the OpenCV depth convention) and instance ids, with Lambertian shading and procedural textures.
//!
//! Pinhole projection with OpenCV camera axes (x right, y down, z forward): a point `p_c` in the
//! camera frame lands on pixel `u = fx * x / z + cx`, `v = fy * y / z + cy`, integer pixel
//! coordinates being pixel centres. Faces are clipped at the near plane, so walls around the camera
//! render correctly. Depth is interpolated as `1/z`, which is linear in screen space.

use image::RgbImage;
use zing3d_geometry::nalgebra::{Point3, Vector3};
use zing3d_geometry::{PinholeIntrinsics, Pose};

use crate::scene::{Cuboid, Scene, Texture};

/// Renderer settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RenderConfig {
    /// Near clipping plane, metres.
    pub near_m: f64,
    /// Farthest depth the sensor reports, metres (beyond: 0, no depth).
    pub max_depth_m: f64,
    /// Add depth noise of a structured-light sensor (sigma = 1.2 mm + 1.9 mm * (z - 0.4 m)^2).
    pub depth_noise: bool,
    /// Seed of the noise.
    pub seed: u64,
}

impl Default for RenderConfig {
    fn default() -> Self {
        Self { near_m: 0.05, max_depth_m: 8.0, depth_noise: true, seed: 0 }
    }
}

/// One rendered view.
#[derive(Debug, Clone)]
pub struct RenderedView {
    /// Colour, sRGB.
    pub color: RgbImage,
    /// Depth in metres as the sensor reports it (noise included), 0 = none, row-major.
    pub depth_m: Vec<f32>,
    /// Exact depth in metres, before noise, 0 = none.
    pub exact_depth_m: Vec<f32>,
    /// Instance id per pixel (0 = structure or nothing).
    pub instances: Vec<u32>,
}

/// The renderer over a scene.
#[derive(Debug)]
pub struct Renderer<'a> {
    scene: &'a Scene,
    cfg: RenderConfig,
}

/// Corner indices of the six faces (bit 0: +x, bit 1: +y, bit 2: +z) and their outward local normal.
const FACES: [([usize; 4], [f64; 3]); 6] = [
    ([0, 2, 6, 4], [-1.0, 0.0, 0.0]),
    ([1, 5, 7, 3], [1.0, 0.0, 0.0]),
    ([0, 4, 5, 1], [0.0, -1.0, 0.0]),
    ([2, 3, 7, 6], [0.0, 1.0, 0.0]),
    ([0, 1, 3, 2], [0.0, 0.0, -1.0]),
    ([4, 6, 7, 5], [0.0, 0.0, 1.0]),
];

fn hash2(a: i64, b: i64, seed: u64) -> f32 {
    let mut h = (a as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ (b as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F)
        ^ seed;
    h ^= h >> 31;
    h = h.wrapping_mul(0xBF58_476D_1CE4_E5B9);
    h ^= h >> 29;
    (h >> 40) as f32 / (1u64 << 24) as f32
}

/// Brightness factor of a texture at a surface point, from two surface coordinates (metres).
fn texture(t: Texture, u: f64, v: f64, instance: u32) -> f32 {
    let s = u64::from(instance);
    match t {
        Texture::Plain => 0.97 + 0.06 * hash2((u * 40.0).floor() as i64, (v * 40.0).floor() as i64, s),
        Texture::Wood => {
            let g = (v * 45.0 + 2.5 * (u * 4.0).sin()).sin() as f32;
            0.86 + 0.1 * g + 0.04 * hash2((u * 120.0) as i64, (v * 200.0) as i64, s)
        }
        Texture::Tiles => {
            let (fu, fv) = ((u / 0.3).rem_euclid(1.0), (v / 0.3).rem_euclid(1.0));
            if fu < 0.04 || fv < 0.04 {
                0.55
            } else {
                0.93 + 0.1 * hash2((u / 0.3).floor() as i64, (v / 0.3).floor() as i64, s)
            }
        }
        Texture::Fabric => 0.88 + 0.14 * hash2((u * 250.0).floor() as i64, (v * 250.0).floor() as i64, s),
        Texture::Spines => 0.8 + 0.3 * hash2(0, (v * 30.0).floor() as i64, s),
        Texture::Leaves => 0.7 + 0.45 * hash2((u * 35.0).floor() as i64, (v * 35.0).floor() as i64, s),
        Texture::Screen => 0.9 + 0.5 * (v * 3.0).rem_euclid(1.0) as f32,
    }
}

fn srgb(linear: f32) -> u8 {
    let c = linear.clamp(0.0, 1.0);
    let s = if c <= 0.003_130_8 { 12.92 * c } else { 1.055 * c.powf(1.0 / 2.4) - 0.055 };
    (s * 255.0 + 0.5) as u8
}

impl<'a> Renderer<'a> {
    /// A renderer of `scene`.
    #[must_use]
    pub fn new(scene: &'a Scene, cfg: RenderConfig) -> Self {
        Self { scene, cfg }
    }

    /// Renders the view of a camera. `frame` seeds the depth noise.
    #[must_use]
    #[allow(clippy::too_many_lines)]
    pub fn render(&self, k: &PinholeIntrinsics, world_from_camera: &Pose, frame: u64) -> RenderedView {
        let (w, h) = (k.width as usize, k.height as usize);
        let mut zbuf = vec![f32::INFINITY; w * h];
        // Winning (cuboid index, face index) per pixel.
        let mut owner = vec![u32::MAX; w * h];
        let camera_from_world = world_from_camera.inverse();
        let cam_pos = world_from_camera.translation.vector;
        let near = self.cfg.near_m;
        for (ci, c) in self.scene.cuboids.iter().enumerate() {
            // Cull by distance and behind-camera tests on the corners.
            let corners_w = c.corners();
            let corners: [Point3<f64>; 8] = std::array::from_fn(|i| camera_from_world * corners_w[i]);
            if corners.iter().all(|p| p.z < near) {
                continue;
            }
            if corners.iter().all(|p| p.z > 0.0 && (k.fx * p.x / p.z + k.cx) < -1.0)
                || corners.iter().all(|p| p.z > 0.0 && (k.fx * p.x / p.z + k.cx) > w as f64)
                || corners.iter().all(|p| p.z > 0.0 && (k.fy * p.y / p.z + k.cy) < -1.0)
                || corners.iter().all(|p| p.z > 0.0 && (k.fy * p.y / p.z + k.cy) > h as f64)
            {
                continue;
            }
            let (s, co) = c.yaw_rad.sin_cos();
            for (fi, (idx, n)) in FACES.iter().enumerate() {
                let normal_w = Vector3::new(co * n[0] - s * n[1], s * n[0] + co * n[1], n[2]);
                let face_centre = idx.iter().map(|&i| corners_w[i].coords).sum::<Vector3<f64>>() / 4.0;
                if normal_w.dot(&(face_centre - cam_pos)) >= 0.0 {
                    continue;
                }
                let poly: Vec<Point3<f64>> = idx.iter().map(|&i| corners[i]).collect();
                let clipped = clip_near(&poly, near);
                if clipped.len() < 3 {
                    continue;
                }
                let screen: Vec<[f64; 3]> = clipped
                    .iter()
                    .map(|p| [k.fx * p.x / p.z + k.cx, k.fy * p.y / p.z + k.cy, 1.0 / p.z])
                    .collect();
                let tag = (ci as u32) * 8 + fi as u32;
                for t in 1..screen.len() - 1 {
                    raster(&screen[0], &screen[t], &screen[t + 1], w, h, &mut zbuf, &mut owner, tag);
                }
            }
        }
        let mut color = RgbImage::new(k.width, k.height);
        let mut depth_m = vec![0.0f32; w * h];
        let mut exact_depth_m = vec![0.0f32; w * h];
        let mut instances = vec![0u32; w * h];
        let rot = world_from_camera.rotation;
        let light = Vector3::new(0.35, 0.55, 0.76).normalize();
        let fill = Vector3::new(-0.5, -0.3, 0.4).normalize();
        for j in 0..h {
            for i in 0..w {
                let px = j * w + i;
                let tag = owner[px];
                if tag == u32::MAX {
                    color.put_pixel(i as u32, j as u32, image::Rgb([150, 185, 225]));
                    continue;
                }
                let z = f64::from(zbuf[px]);
                let c: &Cuboid = &self.scene.cuboids[(tag / 8) as usize];
                let n = FACES[(tag % 8) as usize].1;
                let (s, co) = c.yaw_rad.sin_cos();
                let normal = Vector3::new(co * n[0] - s * n[1], s * n[0] + co * n[1], n[2]);
                let ray = Vector3::new((i as f64 - k.cx) / k.fx, (j as f64 - k.cy) / k.fy, 1.0);
                let p = cam_pos + rot * (ray * z);
                let (u, v) = if n[2] != 0.0 {
                    (p.x, p.y)
                } else if (normal.x).abs() > (normal.y).abs() {
                    (p.y, p.z)
                } else {
                    (p.x, p.z)
                };
                let shade = 0.42 + 0.5 * normal.dot(&light).max(0.0) + 0.15 * normal.dot(&fill).max(0.0);
                let tex = texture(c.material.texture, u, v, c.instance);
                let a = c.material.albedo;
                let f = shade as f32 * tex;
                color.put_pixel(
                    i as u32,
                    j as u32,
                    image::Rgb([srgb(a[0] * f), srgb(a[1] * f), srgb(a[2] * f)]),
                );
                if z <= self.cfg.max_depth_m {
                    exact_depth_m[px] = z as f32;
                    let noisy = if self.cfg.depth_noise {
                        let sigma = 0.0012 + 0.0019 * (z - 0.4).max(0.0).powi(2);
                        // Sum of three uniforms: a cheap, bounded bell.
                        let g = (hash2(px as i64, frame as i64, self.cfg.seed)
                            + hash2(px as i64 + 7, frame as i64, self.cfg.seed ^ 1)
                            + hash2(px as i64 + 13, frame as i64, self.cfg.seed ^ 2)
                            - 1.5)
                            * 2.0;
                        z + sigma * f64::from(g)
                    } else {
                        z
                    };
                    depth_m[px] = noisy as f32;
                }
                instances[px] = c.instance;
            }
        }
        RenderedView { color, depth_m, exact_depth_m, instances }
    }
}

/// Clips a convex polygon (camera frame) to `z >= near` (Sutherland-Hodgman).
fn clip_near(poly: &[Point3<f64>], near: f64) -> Vec<Point3<f64>> {
    let mut out = Vec::with_capacity(poly.len() + 2);
    for i in 0..poly.len() {
        let (a, b) = (poly[i], poly[(i + 1) % poly.len()]);
        let (ina, inb) = (a.z >= near, b.z >= near);
        if ina {
            out.push(a);
        }
        if ina != inb {
            let t = (near - a.z) / (b.z - a.z);
            out.push(a + (b - a) * t);
        }
    }
    out
}

/// Rasterizes one screen-space triangle `[u, v, 1/z]` with a depth test.
#[allow(clippy::too_many_arguments)]
fn raster(
    a: &[f64; 3],
    b: &[f64; 3],
    c: &[f64; 3],
    w: usize,
    h: usize,
    zbuf: &mut [f32],
    owner: &mut [u32],
    tag: u32,
) {
    let area = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
    if area.abs() < 1e-12 {
        return;
    }
    let min_x = a[0].min(b[0]).min(c[0]).ceil().max(0.0) as usize;
    let max_x = a[0].max(b[0]).max(c[0]).floor().min(w as f64 - 1.0);
    let min_y = a[1].min(b[1]).min(c[1]).ceil().max(0.0) as usize;
    let max_y = a[1].max(b[1]).max(c[1]).floor().min(h as f64 - 1.0);
    if max_x < 0.0 || max_y < 0.0 {
        return;
    }
    let (max_x, max_y) = (max_x as usize, max_y as usize);
    let inv = 1.0 / area;
    for y in min_y..=max_y {
        let py = y as f64;
        for x in min_x..=max_x {
            let px = x as f64;
            let w0 = ((b[0] - px) * (c[1] - py) - (b[1] - py) * (c[0] - px)) * inv;
            let w1 = ((c[0] - px) * (a[1] - py) - (c[1] - py) * (a[0] - px)) * inv;
            let w2 = 1.0 - w0 - w1;
            if w0 < -1e-9 || w1 < -1e-9 || w2 < -1e-9 {
                continue;
            }
            let inv_z = w0 * a[2] + w1 * b[2] + w2 * c[2];
            if inv_z <= 0.0 {
                continue;
            }
            let z = (1.0 / inv_z) as f32;
            let i = y * w + x;
            if z < zbuf[i] {
                zbuf[i] = z;
                owner[i] = tag;
            }
        }
    }
}
