//! A ray-cast scene of coloured axis-aligned solids for the segment tests: depth, colour and
//! instance images of a few views, and chunk objects boxed from the instance images as a VLM would
//! box them.

use image::{Rgb, RgbImage};
use zing3d_geometry::nalgebra::{Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};
use zing3d_geometry::{Frame, PinholeIntrinsics, Pose};
use zing3d_scene2d::{ChunkObject, ObjectView, PixelBox};

/// An axis-aligned solid.
pub(crate) struct Solid {
    name: &'static str,
    min: [f64; 3],
    max: [f64; 3],
    rgb: [u8; 3],
}

impl Solid {
    pub(crate) fn new(name: &'static str, min: [f64; 3], max: [f64; 3], rgb: [u8; 3]) -> Self {
        Self { name, min, max, rgb }
    }

    /// Ray parameter of the first hit, if any (slab method).
    fn hit(&self, o: &Vector3<f64>, d: &Vector3<f64>) -> Option<f64> {
        let (mut t0, mut t1) = (0.0f64, f64::INFINITY);
        for a in 0..3 {
            if d[a].abs() < 1e-12 {
                if o[a] < self.min[a] || o[a] > self.max[a] {
                    return None;
                }
                continue;
            }
            let (mut ta, mut tb) = ((self.min[a] - o[a]) / d[a], (self.max[a] - o[a]) / d[a]);
            if ta > tb {
                std::mem::swap(&mut ta, &mut tb);
            }
            t0 = t0.max(ta);
            t1 = t1.min(tb);
        }
        (t0 <= t1 && t0 > 0.0).then_some(t0)
    }
}

/// The scene; instance id `i + 1` is solid `i`.
pub(crate) struct Scene {
    pub(crate) solids: Vec<Solid>,
    k: PinholeIntrinsics,
}

impl Scene {
    pub(crate) fn new(solids: Vec<Solid>) -> Self {
        Self { solids, k: PinholeIntrinsics::new(320, 240, 260.0, 260.0, 159.5, 119.5).unwrap() }
    }

    /// The name of instance `id` ("" for none).
    pub(crate) fn name_of(&self, id: u32) -> &'static str {
        id.checked_sub(1).and_then(|i| self.solids.get(i as usize)).map_or("", |s| s.name)
    }

    /// Five views from 2.6 m in front of the scene, 1.5 m high, pitched down, side by side.
    pub(crate) fn views(&self) -> Vec<Frame> {
        [-0.8, -0.4, 0.0, 0.4, 0.8].iter().enumerate().map(|(i, &x)| self.render(i, x)).collect()
    }

    fn render(&self, index: usize, x: f64) -> Frame {
        let pitch = 0.45f64;
        let z_c = Vector3::new(0.0, pitch.cos(), -pitch.sin());
        let x_c = Vector3::new(1.0, 0.0, 0.0);
        let y_c = z_c.cross(&x_c);
        let r = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x_c, y_c, z_c]));
        let pose =
            Pose::from_parts(Translation3::new(x, -1.4, 1.5), UnitQuaternion::from_rotation_matrix(&r));
        let (w, h) = (self.k.width, self.k.height);
        let mut depth = vec![0f32; (w * h) as usize];
        let mut instances = vec![0u32; (w * h) as usize];
        let mut color = RgbImage::new(w, h);
        let o = pose.translation.vector;
        for v in 0..h {
            for u in 0..w {
                let ray_c = self.k.unproject(f64::from(u), f64::from(v), 1.0).coords;
                let d = pose.rotation * ray_c;
                let best = self
                    .solids
                    .iter()
                    .enumerate()
                    .filter_map(|(i, s)| s.hit(&o, &d).map(|t| (t, i)))
                    .min_by(|a, b| a.0.total_cmp(&b.0));
                if let Some((t, i)) = best {
                    let at = (v * w + u) as usize;
                    depth[at] = t as f32; // planar depth: the ray has z = 1 in the camera frame
                    instances[at] = i as u32 + 1;
                    color.put_pixel(u, v, Rgb(self.solids[i].rgb));
                }
            }
        }
        let mut f = crate::test_frame::test_frame(index, depth, self.k, pose);
        f.color = color;
        f.instances = Some(instances);
        f
    }

    /// A chunk object boxed, in every view that shows it, around the pixels of the solids `names`
    /// (2 px of slack, as loosely as a model boxes).
    pub(crate) fn object(&self, id: u32, label: &str, frames: &[Frame], names: &[&str]) -> ChunkObject {
        let mut views = Vec::new();
        for (fi, f) in frames.iter().enumerate() {
            let inst = f.instances.as_ref().unwrap();
            let (w, h) = (f.depth.width(), f.depth.height());
            let (mut x0, mut y0, mut x1, mut y1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
            for (i, &id) in inst.iter().enumerate() {
                if names.contains(&self.name_of(id)) {
                    let (u, v) = ((i as u32 % w) as f64, (i as u32 / w) as f64);
                    (x0, y0, x1, y1) = (x0.min(u), y0.min(v), x1.max(u), y1.max(v));
                }
            }
            if x0 <= x1 {
                let (w, h) = (f64::from(w), f64::from(h));
                views.push(ObjectView {
                    frame: fi,
                    box_2d: [0.0; 4],
                    box_px: PixelBox {
                        x_min: (x0 - 2.0).max(0.0),
                        y_min: (y0 - 2.0).max(0.0),
                        x_max: (x1 + 2.0).min(w - 1.0),
                        y_max: (y1 + 2.0).min(h - 1.0),
                    },
                    mask: None,
                });
            }
        }
        Self::chunk_object(id, label, views)
    }

    /// A chunk object boxed around the projection of the world box `min..max` in every view.
    pub(crate) fn object_at(
        &self,
        id: u32,
        label: &str,
        frames: &[Frame],
        min: [f64; 3],
        max: [f64; 3],
    ) -> ChunkObject {
        let views = frames
            .iter()
            .enumerate()
            .map(|(fi, f)| {
                let camera_from_world = f.world_from_camera.inverse();
                let (mut x0, mut y0, mut x1, mut y1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
                for c in 0..8 {
                    let p = Point3::new(
                        if c & 1 == 0 { min[0] } else { max[0] },
                        if c & 2 == 0 { min[1] } else { max[1] },
                        if c & 4 == 0 { min[2] } else { max[2] },
                    );
                    let px = self.k.project(&(camera_from_world * p)).unwrap();
                    (x0, y0, x1, y1) = (x0.min(px.x), y0.min(px.y), x1.max(px.x), y1.max(px.y));
                }
                ObjectView {
                    frame: fi,
                    box_2d: [0.0; 4],
                    box_px: PixelBox { x_min: x0, y_min: y0, x_max: x1, y_max: y1 },
                    mask: None,
                }
            })
            .collect();
        Self::chunk_object(id, label, views)
    }

    fn chunk_object(id: u32, label: &str, views: Vec<ObjectView>) -> ChunkObject {
        ChunkObject {
            id,
            label: label.into(),
            description: String::new(),
            category: "furniture".into(),
            room_type: String::new(),
            views,
        }
    }
}
