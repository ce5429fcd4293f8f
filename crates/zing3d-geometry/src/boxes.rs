//! Bounding boxes: axis-aligned ([`Aabb`]) and gravity-aligned oriented ([`GravityBox`]), their overlap and
//! distances.
//!
//! A gravity-aligned box is an upright rectangular prism: its vertical axis is the world's up direction
//! (a [`WorldUp`] of the dataset) and it may rotate freely about that axis. Furniture sits upright, so this
//! is the box that fits it best without the instability of a full 3-D PCA box. It is fitted as the
//! minimum-area rectangle of the points' horizontal footprint times their vertical extent. That rectangle
//! has a side on an edge of the footprint's convex hull (Freeman and Shapira 1975), so every hull edge is
//! tried as a side: O(h^2) for a hull of h points, which stays small for object footprints.

use nalgebra::{Point2, Point3, Rotation3, Vector2, Vector3};
use serde::{Deserialize, Serialize};

use crate::pose::WorldUp;

/// An axis-aligned box in world coordinates, metres.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Aabb {
    /// Minimum corner.
    pub min: Point3<f64>,
    /// Maximum corner.
    pub max: Point3<f64>,
}

impl Aabb {
    /// A box from two corners (reordered per axis).
    pub fn new(a: Point3<f64>, b: Point3<f64>) -> Self {
        Self { min: a.inf(&b), max: a.sup(&b) }
    }

    /// The eight corners: the four with the smallest z counter-clockwise from `min` (seen from +z), then
    /// the four above them in the same order.
    pub fn corners(&self) -> [Point3<f64>; 8] {
        let (lo, hi) = (self.min, self.max);
        let p = Point3::new;
        [
            p(lo.x, lo.y, lo.z),
            p(hi.x, lo.y, lo.z),
            p(hi.x, hi.y, lo.z),
            p(lo.x, hi.y, lo.z),
            p(lo.x, lo.y, hi.z),
            p(hi.x, lo.y, hi.z),
            p(hi.x, hi.y, hi.z),
            p(lo.x, hi.y, hi.z),
        ]
    }

    /// The tightest box around the finite points; `None` if there are none.
    pub fn from_points(points: &[Point3<f32>]) -> Option<Self> {
        let mut it = points.iter().filter(|p| p.iter().all(|v| v.is_finite()));
        let first = it.next()?.cast::<f64>();
        let (mut min, mut max) = (first, first);
        for p in it {
            let p = p.cast::<f64>();
            min = min.inf(&p);
            max = max.sup(&p);
        }
        Some(Self { min, max })
    }

    /// Centre of the box.
    pub fn center(&self) -> Point3<f64> {
        nalgebra::center(&self.min, &self.max)
    }

    /// Side lengths, metres.
    pub fn extent(&self) -> Vector3<f64> {
        self.max - self.min
    }

    /// Volume, cubic metres.
    pub fn volume(&self) -> f64 {
        let e = self.extent();
        e.x.max(0.0) * e.y.max(0.0) * e.z.max(0.0)
    }

    /// Whether the point lies inside or on the box.
    pub fn contains(&self, p: &Point3<f64>) -> bool {
        (0..3).all(|a| p[a] >= self.min[a] && p[a] <= self.max[a])
    }

    /// The smallest box containing both.
    pub fn union(&self, other: &Aabb) -> Aabb {
        Aabb { min: self.min.inf(&other.min), max: self.max.sup(&other.max) }
    }

    /// The overlap of two boxes, if they overlap (touching faces give a flat box).
    pub fn intersection(&self, other: &Aabb) -> Option<Aabb> {
        let min = self.min.sup(&other.min);
        let max = self.max.inf(&other.max);
        (0..3).all(|a| min[a] <= max[a]).then_some(Aabb { min, max })
    }

    /// Volume of the overlap, cubic metres.
    pub fn intersection_volume(&self, other: &Aabb) -> f64 {
        self.intersection(other).map_or(0.0, |b| b.volume())
    }

    /// Intersection over union of volumes, in `[0, 1]` (0 when both are degenerate).
    pub fn iou(&self, other: &Aabb) -> f64 {
        iou_from(self.intersection_volume(other), self.volume(), other.volume())
    }

    /// Distance from a point to the box (0 inside), metres.
    pub fn distance_to_point(&self, p: &Point3<f64>) -> f64 {
        let d = Vector3::from_fn(|a, _| (self.min[a] - p[a]).max(p[a] - self.max[a]).max(0.0));
        d.norm()
    }

    /// Smallest distance between the boxes (0 when they overlap), metres.
    pub fn distance_to_box(&self, other: &Aabb) -> f64 {
        let d =
            Vector3::from_fn(|a, _| (self.min[a] - other.max[a]).max(other.min[a] - self.max[a]).max(0.0));
        d.norm()
    }

    /// The box grown by `margin_m` on every side.
    pub fn inflated(&self, margin_m: f64) -> Aabb {
        let m = Vector3::repeat(margin_m);
        Aabb { min: self.min - m, max: self.max + m }
    }
}

fn iou_from(inter: f64, a: f64, b: f64) -> f64 {
    let union = a + b - inter;
    if union <= 0.0 { 0.0 } else { (inter / union).clamp(0.0, 1.0) }
}

/// An upright box: a rectangle in the horizontal plane, rotated by `yaw_rad` about up, times a vertical
/// interval. Coordinates of the rectangle and interval are in the *gravity frame*
/// (`gravity_from_world` of [`WorldUp`], whose +Z is up).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GravityBox {
    /// Centre in world coordinates, metres.
    pub center: Point3<f64>,
    /// Half side lengths along the box's own axes: x and y horizontal, z vertical; metres.
    pub half_extents: Vector3<f64>,
    /// Rotation of the box's x axis about up, in the gravity frame, radians.
    pub yaw_rad: f64,
    /// The world's up direction the box is aligned with.
    pub up: WorldUp,
}

impl GravityBox {
    /// Fits the minimum-footprint upright box around the finite points; `None` if there are none.
    pub fn fit(points: &[Point3<f32>], up: WorldUp) -> Option<Self> {
        let g_from_w = up.gravity_from_world();
        let local: Vec<Point3<f64>> = points
            .iter()
            .filter(|p| p.iter().all(|v| v.is_finite()))
            .map(|p| g_from_w * p.cast::<f64>())
            .collect();
        if local.is_empty() {
            return None;
        }
        let (mut zmin, mut zmax) = (f64::INFINITY, f64::NEG_INFINITY);
        for p in &local {
            zmin = zmin.min(p.z);
            zmax = zmax.max(p.z);
        }
        let footprint: Vec<Point2<f64>> = local.iter().map(|p| Point2::new(p.x, p.y)).collect();
        let hull = convex_hull(&footprint);
        let (center2, half2, yaw) = min_area_rectangle(&hull);
        let center_g = Point3::new(center2.x, center2.y, 0.5 * (zmin + zmax));
        Some(Self {
            center: g_from_w.inverse() * center_g,
            half_extents: Vector3::new(half2.x, half2.y, 0.5 * (zmax - zmin)),
            yaw_rad: yaw,
            up,
        })
    }

    /// The box's axis-aligned bounds in the world frame.
    pub fn to_aabb(&self) -> Aabb {
        let corners = self.corners();
        let mut b = Aabb { min: corners[0], max: corners[0] };
        for c in &corners[1..] {
            b.min = b.min.inf(c);
            b.max = b.max.sup(c);
        }
        b
    }

    /// Volume, cubic metres.
    pub fn volume(&self) -> f64 {
        8.0 * self.half_extents.x * self.half_extents.y * self.half_extents.z
    }

    fn center_g(&self) -> Point3<f64> {
        self.up.gravity_from_world() * self.center
    }

    /// The footprint rectangle's corners in the gravity frame's horizontal plane, counter-clockwise.
    pub fn footprint(&self) -> [Point2<f64>; 4] {
        let c = self.center_g();
        let (s, co) = self.yaw_rad.sin_cos();
        let ax = Vector2::new(co, s) * self.half_extents.x;
        let ay = Vector2::new(-s, co) * self.half_extents.y;
        let c2 = Point2::new(c.x, c.y);
        [c2 - ax - ay, c2 + ax - ay, c2 + ax + ay, c2 - ax + ay]
    }

    /// Bottom and top heights in the gravity frame, metres.
    pub fn vertical_interval(&self) -> (f64, f64) {
        let z = self.center_g().z;
        (z - self.half_extents.z, z + self.half_extents.z)
    }

    /// The eight corners in world coordinates (bottom four, then top four).
    pub fn corners(&self) -> [Point3<f64>; 8] {
        let w_from_g: Rotation3<f64> = self.up.gravity_from_world().inverse();
        let f = self.footprint();
        let (z0, z1) = self.vertical_interval();
        let mut out = [Point3::origin(); 8];
        for (i, p) in f.iter().enumerate() {
            out[i] = w_from_g * Point3::new(p.x, p.y, z0);
            out[i + 4] = w_from_g * Point3::new(p.x, p.y, z1);
        }
        out
    }

    /// Horizontal area shared by the two footprints, square metres.
    pub fn footprint_overlap_area(&self, other: &GravityBox) -> f64 {
        polygon_area(&clip_convex(&self.footprint(), &other.footprint()))
    }

    /// Volume of the overlap, cubic metres. Both boxes are taken in this box's up frame.
    pub fn intersection_volume(&self, other: &GravityBox) -> f64 {
        let (a0, a1) = self.vertical_interval();
        let (b0, b1) = other.in_frame_of(self).vertical_interval();
        let dz = (a1.min(b1) - a0.max(b0)).max(0.0);
        if dz == 0.0 {
            return 0.0;
        }
        dz * self.footprint_overlap_area(&other.in_frame_of(self))
    }

    /// Intersection over union of volumes, in `[0, 1]`.
    pub fn iou(&self, other: &GravityBox) -> f64 {
        iou_from(self.intersection_volume(other), self.volume(), other.volume())
    }

    /// Distance from a world point to the box (0 inside), metres.
    pub fn distance_to_point(&self, p: &Point3<f64>) -> f64 {
        let c = self.center_g();
        let q = self.up.gravity_from_world() * p - c;
        let (s, co) = self.yaw_rad.sin_cos();
        let local = Vector3::new(co * q.x + s * q.y, -s * q.x + co * q.y, q.z);
        Vector3::from_fn(|a, _| (local[a].abs() - self.half_extents[a]).max(0.0)).norm()
    }

    /// Smallest distance between the two boxes (0 when they overlap), metres.
    ///
    /// Exact: for upright prisms the squared distance is the squared footprint distance plus the squared
    /// vertical gap.
    pub fn distance_to_box(&self, other: &GravityBox) -> f64 {
        let o = other.in_frame_of(self);
        let (a0, a1) = self.vertical_interval();
        let (b0, b1) = o.vertical_interval();
        let dz = (a0 - b1).max(b0 - a1).max(0.0);
        let dxy = convex_polygon_distance(&self.footprint(), &o.footprint());
        (dxy * dxy + dz * dz).sqrt()
    }

    /// The same box re-expressed with `frame`'s up direction (identical when the ups agree; otherwise the
    /// axis-aligned bounds are used, a conservative approximation).
    fn in_frame_of(&self, frame: &GravityBox) -> GravityBox {
        if (self.up.up().into_inner() - frame.up.up().into_inner()).norm() < 1e-9 {
            return *self;
        }
        let b = self.to_aabb();
        let pts: Vec<Point3<f32>> = [b.min, b.max].iter().map(|p| p.cast::<f32>()).collect();
        GravityBox::fit(&pts, frame.up).unwrap_or(*self)
    }
}

fn cross(o: &Point2<f64>, a: &Point2<f64>, b: &Point2<f64>) -> f64 {
    (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x)
}

/// Convex hull, counter-clockwise, by Andrew's monotone chain.
pub(crate) fn convex_hull(points: &[Point2<f64>]) -> Vec<Point2<f64>> {
    let mut pts: Vec<Point2<f64>> = points.to_vec();
    pts.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    pts.dedup();
    if pts.len() < 3 {
        return pts;
    }
    let half_hull = |iter: &mut dyn Iterator<Item = &Point2<f64>>| {
        let mut h: Vec<Point2<f64>> = Vec::with_capacity(pts.len());
        for p in iter {
            while h.len() >= 2 && cross(&h[h.len() - 2], &h[h.len() - 1], p) <= 0.0 {
                h.pop();
            }
            h.push(*p);
        }
        h.pop();
        h
    };
    let mut hull = half_hull(&mut pts.iter());
    hull.extend(half_hull(&mut pts.iter().rev()));
    hull
}

/// Minimum-area enclosing rectangle of a convex polygon: (centre, half extents, yaw of its x axis).
fn min_area_rectangle(hull: &[Point2<f64>]) -> (Point2<f64>, Vector2<f64>, f64) {
    match hull.len() {
        0 => return (Point2::origin(), Vector2::zeros(), 0.0),
        1 => return (hull[0], Vector2::zeros(), 0.0),
        _ => {}
    }
    let mut best = (f64::INFINITY, Point2::origin(), Vector2::zeros(), 0.0);
    for i in 0..hull.len() {
        let e = hull[(i + 1) % hull.len()] - hull[i];
        let len = e.norm();
        if len < 1e-12 {
            continue;
        }
        let ux = e / len;
        let uy = Vector2::new(-ux.y, ux.x);
        let (mut x0, mut x1, mut y0, mut y1) =
            (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
        for p in hull {
            let (a, b) = (p.coords.dot(&ux), p.coords.dot(&uy));
            x0 = x0.min(a);
            x1 = x1.max(a);
            y0 = y0.min(b);
            y1 = y1.max(b);
        }
        let area = (x1 - x0) * (y1 - y0);
        if area < best.0 - 1e-12 {
            let c = ux * (0.5 * (x0 + x1)) + uy * (0.5 * (y0 + y1));
            best = (area, Point2::from(c), Vector2::new(0.5 * (x1 - x0), 0.5 * (y1 - y0)), ux.y.atan2(ux.x));
        }
    }
    // Canonical yaw in [0, pi/2): swap axes rather than carry an equivalent rotation.
    let (mut half, mut yaw) = (best.2, best.3);
    while yaw < 0.0 {
        yaw += std::f64::consts::FRAC_PI_2;
        half = Vector2::new(half.y, half.x);
    }
    while yaw >= std::f64::consts::FRAC_PI_2 {
        yaw -= std::f64::consts::FRAC_PI_2;
        half = Vector2::new(half.y, half.x);
    }
    (best.1, half, yaw)
}

/// Area of a simple polygon (absolute value of the shoelace sum).
pub(crate) fn polygon_area(poly: &[Point2<f64>]) -> f64 {
    if poly.len() < 3 {
        return 0.0;
    }
    let mut s = 0.0;
    for i in 0..poly.len() {
        let (a, b) = (poly[i], poly[(i + 1) % poly.len()]);
        s += a.x * b.y - b.x * a.y;
    }
    0.5 * s.abs()
}

/// Intersection of two convex counter-clockwise polygons (Sutherland-Hodgman).
pub(crate) fn clip_convex(subject: &[Point2<f64>], clip: &[Point2<f64>]) -> Vec<Point2<f64>> {
    let mut out: Vec<Point2<f64>> = subject.to_vec();
    for i in 0..clip.len() {
        if out.is_empty() {
            break;
        }
        let (a, b) = (clip[i], clip[(i + 1) % clip.len()]);
        let input = std::mem::take(&mut out);
        for j in 0..input.len() {
            let (p, q) = (input[j], input[(j + 1) % input.len()]);
            let (cp, cq) = (cross(&a, &b, &p), cross(&a, &b, &q));
            if cp >= 0.0 {
                out.push(p);
            }
            if (cp >= 0.0) != (cq >= 0.0) {
                let t = cp / (cp - cq);
                out.push(p + (q - p) * t);
            }
        }
    }
    out
}

fn point_segment_distance(p: &Point2<f64>, a: &Point2<f64>, b: &Point2<f64>) -> f64 {
    let ab = b - a;
    let len2 = ab.norm_squared();
    let t = if len2 > 0.0 { ((p - a).dot(&ab) / len2).clamp(0.0, 1.0) } else { 0.0 };
    (p - (a + ab * t)).norm()
}

fn inside_convex(p: &Point2<f64>, poly: &[Point2<f64>]) -> bool {
    (0..poly.len()).all(|i| cross(&poly[i], &poly[(i + 1) % poly.len()], p) >= -1e-12)
}

/// Distance between two convex counter-clockwise polygons (0 when they overlap).
pub(crate) fn convex_polygon_distance(a: &[Point2<f64>], b: &[Point2<f64>]) -> f64 {
    if a.iter().any(|p| inside_convex(p, b)) || b.iter().any(|p| inside_convex(p, a)) {
        return 0.0;
    }
    if polygon_area(&clip_convex(a, b)) > 0.0 {
        return 0.0;
    }
    let mut best = f64::INFINITY;
    for (x, y) in [(a, b), (b, a)] {
        for p in x {
            for i in 0..y.len() {
                best = best.min(point_segment_distance(p, &y[i], &y[(i + 1) % y.len()]));
            }
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn cube(c: [f32; 3], half: f32, n: usize) -> Vec<Point3<f32>> {
        let mut pts = Vec::new();
        for i in 0..n {
            for j in 0..n {
                for k in 0..n {
                    let f = |t: usize| -half + 2.0 * half * t as f32 / (n - 1) as f32;
                    pts.push(Point3::new(c[0] + f(i), c[1] + f(j), c[2] + f(k)));
                }
            }
        }
        pts
    }

    #[test]
    fn aabb_overlap_and_distances() {
        let a = Aabb::new(Point3::new(0.0, 0.0, 0.0), Point3::new(2.0, 2.0, 2.0));
        let b = Aabb::new(Point3::new(1.0, 1.0, 1.0), Point3::new(3.0, 3.0, 3.0));
        assert_eq!(a.intersection_volume(&b), 1.0);
        assert!((a.iou(&b) - 1.0 / 15.0).abs() < 1e-12);
        let c = Aabb::new(Point3::new(5.0, 2.0, 6.0), Point3::new(6.0, 3.0, 7.0));
        assert!((a.distance_to_box(&c) - 5.0).abs() < 1e-12); // gaps 3, 0, 4
        assert_eq!(a.distance_to_point(&Point3::new(1.0, 1.0, 1.0)), 0.0);
        assert_eq!(a.distance_to_point(&Point3::new(1.0, 5.0, 1.0)), 3.0);
        assert_eq!(a.iou(&a), 1.0);
        assert!(Aabb::from_points(&[]).is_none());
    }

    #[test]
    fn rotated_rectangle_is_recovered() {
        // A 2 x 0.5 x 1 m box rotated 30 degrees about z, sampled densely.
        let yaw = 30f64.to_radians();
        let mut pts = Vec::new();
        for i in 0..=20 {
            for j in 0..=10 {
                for k in 0..=4 {
                    let (x, y) = (-1.0 + i as f64 * 0.1, -0.25 + j as f64 * 0.05);
                    let (s, c) = yaw.sin_cos();
                    pts.push(Point3::new(
                        (c * x - s * y + 3.0) as f32,
                        (s * x + c * y) as f32,
                        (k as f64 * 0.25) as f32,
                    ));
                }
            }
        }
        let b = GravityBox::fit(&pts, WorldUp::z_up()).unwrap();
        assert!((b.volume() - 1.0).abs() < 1e-3, "{b:?}");
        assert!((b.center - Point3::new(3.0, 0.0, 0.5)).norm() < 1e-4);
        let mut long = b.half_extents.x.max(b.half_extents.y);
        long -= 1.0;
        assert!(long.abs() < 1e-4);
        assert!(b.iou(&b) > 0.999);
        assert!(b.to_aabb().volume() > b.volume());
    }

    #[test]
    fn y_up_box_heights_follow_gravity() {
        let pts = cube([0.0, 1.0, 0.0], 0.5, 5);
        let b = GravityBox::fit(&pts, WorldUp::y_up()).unwrap();
        let (z0, z1) = b.vertical_interval();
        assert!((z0 - 0.5).abs() < 1e-6 && (z1 - 1.5).abs() < 1e-6);
        // A box resting on top: touching, zero gap, overlapping footprints.
        let top = GravityBox::fit(&cube([0.0, 1.75, 0.0], 0.25, 3), WorldUp::y_up()).unwrap();
        assert!(b.distance_to_box(&top) < 1e-6);
        assert!((b.footprint_overlap_area(&top) - 0.25).abs() < 1e-6);
        let far = GravityBox::fit(&cube([3.0, 1.0, 0.0], 0.5, 3), WorldUp::y_up()).unwrap();
        assert!((b.distance_to_box(&far) - 2.0).abs() < 1e-6);
        assert!((b.distance_to_point(&Point3::new(0.0, 3.0, 0.0)) - 1.5).abs() < 1e-6);
    }

    proptest! {
        #[test]
        fn gravity_box_contains_its_points(pts in proptest::collection::vec((-2.0f32..2.0, -2.0f32..2.0, 0.0f32..1.0), 1..60)) {
            let pts: Vec<Point3<f32>> = pts.iter().map(|&(x, y, z)| Point3::new(x, y, z)).collect();
            let b = GravityBox::fit(&pts, WorldUp::z_up()).unwrap();
            let aabb = Aabb::from_points(&pts).unwrap();
            prop_assert!(b.volume() <= aabb.volume() + 1e-6);
            for p in &pts {
                prop_assert!(b.distance_to_point(&p.cast::<f64>()) < 1e-5);
            }
        }

        #[test]
        fn aabb_iou_symmetric_and_bounded(a in (-1.0f64..1.0, -1.0f64..1.0, 0.1f64..2.0), b in (-1.0f64..1.0, -1.0f64..1.0, 0.1f64..2.0)) {
            let ba = Aabb::new(Point3::new(a.0, a.1, 0.0), Point3::new(a.0 + a.2, a.1 + a.2, a.2));
            let bb = Aabb::new(Point3::new(b.0, b.1, 0.0), Point3::new(b.0 + b.2, b.1 + b.2, b.2));
            let (x, y) = (ba.iou(&bb), bb.iou(&ba));
            prop_assert!((x - y).abs() < 1e-12 && (0.0..=1.0).contains(&x));
            prop_assert_eq!(ba.distance_to_box(&bb) == 0.0, ba.intersection(&bb).is_some());
        }
    }
}
