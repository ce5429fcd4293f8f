//! A CPU renderer: z-buffered rasterization of the scene's cuboids into colour, planar depth (metres,
//! the OpenCV depth convention) and instance ids, with Lambertian shading and procedural textures.
//!
//! Pinhole projection with OpenCV camera axes (x right, y down, z forward): a point `p_c` in the
//! camera frame lands on pixel `u = fx * x / z + cx`, `v = fy * y / z + cy`, integer pixel
//! coordinates being pixel centres. Faces are clipped at the near plane, so walls around the camera
//! render correctly. Depth is interpolated as `1/z`, which is linear in screen space.
//!
//! The reported depth goes through the depth sensor model ([`SensorModel`]: axial noise, flying
//! pixels at depth edges, holes, quantisation); the exact depth is kept beside it.

use image::RgbImage;
use zing3d_geometry::nalgebra::{Point3, Vector3};
use zing3d_geometry::{PinholeIntrinsics, Pose};

use crate::rng::hash_unit;
use crate::scene::{Cuboid, Scene, Texture};
use crate::sensor::{Samples, SensorModel};

/// Renderer settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RenderConfig {
    /// Near clipping plane, metres.
    pub near_m: f64,
    /// Farthest depth the sensor reports, metres (beyond: 0, no depth).
    pub max_depth_m: f64,
    /// What the depth sensor does to the exact depth ([`SensorModel::ideal`]: nothing).
    pub sensor: SensorModel,
    /// Seed of the sensor's draws.
    pub seed: u64,
}

impl Default for RenderConfig {
    fn default() -> Self {
        Self { near_m: 0.05, max_depth_m: 8.0, sensor: SensorModel::default(), seed: 0 }
    }
}

/// One rendered view.
#[derive(Debug, Clone)]
pub struct RenderedView {
    /// Colour, sRGB.
    pub color: RgbImage,
    /// Depth in metres as the sensor reports it (noise, flying pixels, holes, quantisation), 0 = none,
    /// row-major.
    pub depth_m: Vec<f32>,
    /// Exact depth in metres, before the sensor model, 0 = none (beyond `max_depth_m` or nothing).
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
    hash_unit(a as u64, b as u64, seed)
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

/// The sRGB encoding of a linear value, 8 bits.
fn srgb_exact(linear: f32) -> u8 {
    let c = linear.clamp(0.0, 1.0);
    let s = if c <= 0.003_130_8 { 12.92 * c } else { 1.055 * c.powf(1.0 / 2.4) - 0.055 };
    (s * 255.0 + 0.5) as u8
}

/// Bins of the linear range in the table of [`srgb`].
const SRGB_BINS: usize = 4096;

/// The same as [`srgb_exact`] without a `powf` per channel (a sixth of the render time): the least
/// linear value of each output level, found once by bisection on the `f32` values, and the level at
/// the start of each of [`SRGB_BINS`] bins; a value's level is its bin's, stepped up past the levels
/// that start inside the bin (at most two). Equal to [`srgb_exact`] for every input since that is
/// monotonic.
fn srgb(linear: f32) -> u8 {
    struct Table {
        levels: [f32; 255],
        bin_start: Vec<u8>,
    }
    static TABLE: std::sync::OnceLock<Table> = std::sync::OnceLock::new();
    let t = TABLE.get_or_init(|| {
        let levels: [f32; 255] = std::array::from_fn(|k| {
            // Least c in [0, 1] with srgb_exact(c) > k, bisecting on the bits of non-negative floats
            // (ordered like the values).
            let (mut lo, mut hi) = (0u32, 1f32.to_bits());
            while lo < hi {
                let mid = lo + (hi - lo) / 2;
                if usize::from(srgb_exact(f32::from_bits(mid))) > k {
                    hi = mid;
                } else {
                    lo = mid + 1;
                }
            }
            f32::from_bits(lo)
        });
        let bin_start = (0..=SRGB_BINS)
            .map(|b| levels.partition_point(|&l| l <= b as f32 / SRGB_BINS as f32) as u8)
            .collect();
        Table { levels, bin_start }
    });
    if linear.is_nan() || linear <= 0.0 {
        return 0;
    }
    if linear >= 1.0 {
        return 255;
    }
    let bin = (linear * SRGB_BINS as f32) as usize;
    let mut level = t.bin_start[bin];
    while level < 255 && t.levels[usize::from(level)] <= linear {
        level += 1;
    }
    level
}

impl<'a> Renderer<'a> {
    /// A renderer of `scene`.
    #[must_use]
    pub fn new(scene: &'a Scene, cfg: RenderConfig) -> Self {
        Self { scene, cfg }
    }

    /// Renders the view of a camera. `frame` seeds the sensor's draws.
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
        let mut incidence_cos = vec![1.0f32; w * h];
        let mut luminance = vec![1.0f32; w * h];
        let mut exact_depth_m = vec![0.0f32; w * h];
        let mut instances = vec![0u32; w * h];
        let rot = world_from_camera.rotation.to_rotation_matrix();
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
                let ray_w = rot * ray;
                let p = cam_pos + ray_w * z;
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
                    incidence_cos[px] = (normal.dot(&ray_w).abs() / ray.norm()) as f32;
                    luminance[px] = (0.2126 * a[0] + 0.7152 * a[1] + 0.0722 * a[2]) * tex;
                }
                instances[px] = c.instance;
            }
        }
        let samples = Samples {
            width: w,
            height: h,
            depth_m: &exact_depth_m,
            surface: &owner,
            incidence_cos: &incidence_cos,
            luminance: &luminance,
        };
        let depth_m = self.cfg.sensor.measure(&samples, self.cfg.seed, frame);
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

#[cfg(test)]
mod tests {
    use zing3d_geometry::nalgebra::{Point3, Vector3};

    use super::*;
    use crate::scene::Material;
    use crate::sensor::DepthQuantisation;
    use crate::trajectory::camera_pose;

    const W: u32 = 160;
    const H: u32 = 120;

    fn k() -> PinholeIntrinsics {
        PinholeIntrinsics::from_hfov(W, H, 70f64.to_radians()).unwrap()
    }

    fn slab(centre: [f64; 3], half: [f64; 3], instance: u32, albedo: [f32; 3]) -> Cuboid {
        Cuboid {
            centre: Point3::from(centre),
            half: Vector3::from(half),
            yaw_rad: 0.0,
            instance,
            material: Material::new(albedo, Texture::Plain),
        }
    }

    fn scene(cuboids: Vec<Cuboid>) -> Scene {
        Scene {
            seed: 0,
            rooms: Vec::new(),
            doors: Vec::new(),
            objects: Vec::new(),
            cuboids,
            stairs: Vec::new(),
        }
    }

    /// A wall facing the camera, its face `d` metres ahead (the camera at 1.25 m looks along +x).
    fn wall(d: f64, albedo: [f32; 3]) -> Cuboid {
        slab([d + 0.05, 0.0, 1.25], [0.05, 20.0, 20.0], 0, albedo)
    }

    fn view(s: &Scene, sensor: SensorModel, frame: u64) -> RenderedView {
        let pose = camera_pose(Point3::new(0.0, 0.0, 1.25), 0.0, 0.0);
        Renderer::new(s, RenderConfig { sensor, seed: 7, ..RenderConfig::default() }).render(
            &k(),
            &pose,
            frame,
        )
    }

    const BRIGHT: [f32; 3] = [0.7, 0.7, 0.7];

    #[test]
    fn axial_noise_on_a_flat_wall_grows_with_the_square_of_depth() {
        let sensor = SensorModel { quantisation: DepthQuantisation::None, ..SensorModel::default() };
        let std_at = |d: f64| {
            let v = view(&scene(vec![wall(d, BRIGHT)]), sensor, 0);
            let e: Vec<f64> = v
                .depth_m
                .iter()
                .zip(&v.exact_depth_m)
                .filter(|&(&m, _)| m > 0.0)
                .map(|(&m, &x)| f64::from(m) - f64::from(x))
                .collect();
            assert!(e.len() > 18_000, "{}", e.len());
            let mean = e.iter().sum::<f64>() / e.len() as f64;
            (e.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / e.len() as f64).sqrt()
        };
        for d in [1.0, 2.0, 3.0, 4.0] {
            let (measured, model) = (std_at(d), sensor.axial_sigma_m(d, 0.0));
            assert!((measured / model - 1.0).abs() < 0.06, "at {d} m: std {measured} vs sigma {model}");
        }
        // Quadratic, not linear: from 1 m to 4 m the excess over the base grows (3.6 / 0.6)^2 = 36 times.
        let excess = |d| std_at(d) - 0.0012;
        let ratio = excess(4.0) / excess(1.0);
        assert!((30.0..42.0).contains(&ratio), "{ratio}");
    }

    #[test]
    fn mixed_pixels_appear_only_at_depth_edges() {
        // A pillar 1.5 m ahead in front of a wall at 3.5 m.
        let s = scene(vec![wall(3.5, BRIGHT), slab([1.6, 0.0, 1.25], [0.1, 0.25, 2.0], 1, BRIGHT)]);
        let v = view(&s, SensorModel::default(), 0);
        let (w, h) = (W as usize, H as usize);
        let x = &v.exact_depth_m;
        let at_edge = |px: usize| {
            let (i, j) = (px % w, px / w);
            [
                (i > 0, px.wrapping_sub(1)),
                (i + 1 < w, px + 1),
                (j > 0, px.wrapping_sub(w)),
                (j + 1 < h, px + w),
            ]
            .iter()
            .any(|&(ok, n)| ok && (x[n] - x[px]).abs() > 0.05)
        };
        let edges = (0..w * h).filter(|&px| at_edge(px)).count();
        let mut mixed = 0;
        for (px, (&m, &e)) in v.depth_m.iter().zip(x).enumerate() {
            if m > 0.0 && (m - e).abs() > 0.15 {
                assert!(at_edge(px), "pixel {px}: {m} for {e}, away from an edge");
                assert!(m > 1.5 && m < 3.5, "a mixed depth lies between the sides: {m}");
                mixed += 1;
            }
        }
        let share = f64::from(mixed) / edges as f64;
        assert!(edges > 100 && (0.2..0.5).contains(&share), "{mixed} mixed of {edges} edge pixels");
    }

    #[test]
    fn a_dark_surface_has_holes_a_bright_one_almost_none_and_holes_are_depth_only() {
        let holes = |albedo| {
            let v = view(&scene(vec![wall(2.0, albedo)]), SensorModel::default(), 3);
            v.depth_m.iter().filter(|&&d| d == 0.0).count() as f64 / v.depth_m.len() as f64
        };
        let (dark, bright) = (holes([0.05, 0.05, 0.06]), holes(BRIGHT));
        assert!((0.3..0.7).contains(&dark), "dark {dark}");
        assert!(bright < 0.01, "bright {bright}");
        let s = scene(vec![wall(2.0, [0.05, 0.05, 0.06]), slab([1.0, 0.3, 1.0], [0.1, 0.1, 0.1], 4, BRIGHT)]);
        let (a, b) = (view(&s, SensorModel::default(), 3), view(&s, SensorModel::ideal(), 3));
        assert_eq!(a.color, b.color);
        assert_eq!(a.instances, b.instances);
        assert_eq!(a.exact_depth_m, b.exact_depth_m);
    }

    #[test]
    fn glancing_floor_turns_into_holes_past_75_degrees() {
        // Looking level over a floor 0.3 m below: incidence grows towards the horizon.
        let v = view(
            &scene(vec![slab([0.0, 0.0, 0.9], [30.0, 30.0, 0.05], 0, BRIGHT)]),
            SensorModel::default(),
            0,
        );
        let k = k();
        let (mut low, mut high) = ((0, 0), (0, 0));
        for (px, (&m, &e)) in v.depth_m.iter().zip(&v.exact_depth_m).enumerate() {
            if e <= 0.0 {
                continue;
            }
            let r = Vector3::new((px % W as usize) as f64 - k.cx, (px / W as usize) as f64 - k.cy, k.fx);
            let r = Vector3::new(r.x / k.fx, r.y / k.fy, 1.0);
            let theta = (r.y.abs() / r.norm()).acos().to_degrees();
            let bin = if theta < 74.0 {
                &mut low
            } else if theta > 85.5 {
                &mut high
            } else {
                continue;
            };
            bin.0 += 1;
            bin.1 += usize::from(m == 0.0);
        }
        assert!(low.0 > 1000 && high.0 > 100, "{low:?} {high:?}");
        assert!((low.1 as f64) < 0.01 * low.0 as f64, "holes below 75 degrees: {low:?}");
        assert_eq!(high.1, high.0, "every pixel past 85 degrees is a hole");
    }

    #[test]
    fn quantised_depth_lies_on_the_inverse_depth_grid() {
        let s = scene(vec![wall(3.0, BRIGHT), slab([1.2, 0.0, 1.25], [0.1, 0.25, 2.0], 1, BRIGHT)]);
        let v = view(&s, SensorModel::default(), 0);
        let valid: Vec<f64> = v.depth_m.iter().filter(|&&d| d > 0.0).map(|&d| f64::from(d)).collect();
        assert!(valid.len() > 15_000);
        for d in valid {
            let k = 1.0 / (0.001 * d);
            assert!((k - k.round()).abs() < 0.01, "{d} is off the grid ({k})");
        }
        let mm = SensorModel { quantisation: DepthQuantisation::Millimetres, ..SensorModel::default() };
        let v = view(&s, mm, 0);
        assert!(
            v.depth_m
                .iter()
                .all(|&d| ((f64::from(d) * 1000.0) - (f64::from(d) * 1000.0).round()).abs() < 1e-3)
        );
    }

    #[test]
    fn srgb_by_table_equals_the_formula() {
        let mut x = 0.0f32;
        while x < 1.01 {
            assert_eq!(srgb(x), srgb_exact(x), "{x}");
            x += 1.3e-5;
        }
        for x in [-1.0, 0.0, 0.003_130_8, 0.5, 1.0, 2.0, f32::NAN] {
            assert_eq!(srgb(x), srgb_exact(x), "{x}");
        }
    }

    #[test]
    fn the_ideal_sensor_reports_exact_depth() {
        let s =
            scene(vec![wall(3.0, [0.05, 0.05, 0.05]), slab([1.2, 0.0, 1.25], [0.1, 0.25, 2.0], 1, BRIGHT)]);
        let v = view(&s, SensorModel::ideal(), 2);
        assert_eq!(v.depth_m, v.exact_depth_m);
        assert!(v.depth_m.iter().all(|&d| d > 0.0));
    }
}
