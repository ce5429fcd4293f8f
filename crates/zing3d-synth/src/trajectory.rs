//! The camera path: at robot height, through every room by its doors, a slow look around in each room
//! on the first visit (views across the room, objects cut by the image border), and back through rooms
//! already seen to the start.
//!
//! In a two-storey house the camera tours the ground floor, ending at the room that opens onto the
//! stairwell, walks through its door onto the bottom landing, up the flight (heading up it, tilted
//! down, its height rising smoothly with the flight), across the top landing and through its door, and
//! tours the upper storey, where it ends.
//!
//! The path is a list of key poses (position, heading, tilt); frames are sampled evenly along a cost
//! that adds metres travelled (vertical ones too) and radians turned, so motion is smooth whatever the
//! frame budget.

use std::collections::VecDeque;

use zing3d_geometry::Pose;
use zing3d_geometry::nalgebra::{Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};

use crate::rng::Rng;
use crate::scene::{Scene, Stair};

/// Camera height above the floor, metres (a camera on a mobile robot).
pub const CAMERA_HEIGHT_M: f64 = 1.25;
/// Cost of one metre of travel, in frame-budget units.
const COST_PER_M: f64 = 1.0 / 0.3;
/// Cost of one radian of turn.
const COST_PER_RAD: f64 = 1.0 / 0.25;

#[derive(Debug, Clone, Copy)]
struct Key {
    x: f64,
    y: f64,
    /// Height of the walking surface under the camera (floor, landing or the flight's line).
    z: f64,
    /// Heading in the horizontal plane, radians (0 = +x), unwrapped.
    yaw: f64,
    /// Tilt down, radians.
    pitch: f64,
}

/// `world_from_camera` (OpenCV axes) of a camera at `position` looking along heading `yaw`, tilted
/// down by `pitch`, in a z-up world.
#[must_use]
pub fn camera_pose(position: Point3<f64>, yaw: f64, pitch: f64) -> Pose {
    let forward = Vector3::new(yaw.cos() * pitch.cos(), yaw.sin() * pitch.cos(), -pitch.sin());
    let right = forward.cross(&Vector3::z()).normalize();
    let down = forward.cross(&right);
    let r = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[right, down, forward]));
    Pose::from_parts(Translation3::from(position.coords), UnitQuaternion::from_rotation_matrix(&r))
}

/// Rooms in visiting order: a depth-first tour of the door graph from room `start` over the rooms of
/// its storey (walking back through rooms on the way to the next branch), then the way to room `end`
/// (none: the tour ends where it ends).
fn tour(scene: &Scene, start: usize, end: Option<usize>) -> Vec<usize> {
    let n = scene.rooms.len();
    let floor = scene.rooms[start].floor;
    let adj = |r: usize| -> Vec<usize> {
        let mut v: Vec<usize> = scene
            .doors
            .iter()
            .filter_map(|d| {
                if d.rooms.0 == r {
                    Some(d.rooms.1)
                } else if d.rooms.1 == r {
                    Some(d.rooms.0)
                } else {
                    None
                }
            })
            .collect();
        v.sort_unstable();
        v
    };
    let mut seen: Vec<bool> = scene.rooms.iter().map(|r| r.floor != floor).collect();
    let mut order = vec![start];
    seen[start] = true;
    let mut stack = vec![start];
    while let Some(&top) = stack.last() {
        if let Some(next) = adj(top).into_iter().find(|&r| !seen[r]) {
            seen[next] = true;
            stack.push(next);
            order.push(next);
        } else {
            stack.pop();
            if seen.iter().all(|&s| s) {
                break;
            }
            if let Some(&back) = stack.last() {
                order.push(back);
            }
        }
    }
    let Some(end) = end else { return order };
    // The way home (breadth-first shortest path).
    let last = *order.last().unwrap_or(&start);
    let mut prev = vec![usize::MAX; n];
    let mut q = VecDeque::from([last]);
    prev[last] = last;
    while let Some(r) = q.pop_front() {
        for m in adj(r) {
            if prev[m] == usize::MAX {
                prev[m] = r;
                q.push_back(m);
            }
        }
    }
    let mut home = Vec::new();
    let mut r = end;
    while r != last && prev[r] != usize::MAX {
        home.push(r);
        r = prev[r];
    }
    home.reverse();
    order.extend(home);
    order
}

fn unwrap_to(reference: f64, angle: f64) -> f64 {
    let mut a = angle;
    while a - reference > std::f64::consts::PI {
        a -= std::f64::consts::TAU;
    }
    while a - reference < -std::f64::consts::PI {
        a += std::f64::consts::TAU;
    }
    a
}

/// `frames` camera poses through the scene.
#[must_use]
pub fn trajectory(scene: &Scene, frames: usize, seed: u64) -> Vec<Pose> {
    let mut rng = Rng::derive(seed, "trajectory", 0);
    let stair = scene.stairs.first();
    let order = tour(scene, 0, Some(stair.map_or(0, |s| s.lower_room)));
    let mut keys: Vec<Key> = Vec::new();
    let mut scanned = vec![false; scene.rooms.len()];
    let start = scene.rooms[0].centre();
    keys.push(Key {
        x: start.x,
        y: start.y,
        z: start.z,
        yaw: rng.range(0.0, std::f64::consts::TAU),
        pitch: 0.3,
    });
    visit(scene, &order, &mut keys, &mut scanned, &mut rng);
    if let Some(s) = stair {
        climb(s, &mut keys);
        let upper = tour(scene, s.upper_room, None);
        visit(scene, &upper, &mut keys, &mut scanned, &mut rng);
    }
    sample(&keys, frames, &mut rng)
}

/// Turns towards `(x, y)` on the spot, then moves there (to surface height `z`).
fn push_turn_and_move(keys: &mut Vec<Key>, x: f64, y: f64, z: f64, pitch: f64) {
    let last = *keys.last().unwrap_or(&Key { x, y, z, yaw: 0.0, pitch });
    let heading = (y - last.y).atan2(x - last.x);
    let yaw = unwrap_to(last.yaw, heading);
    keys.push(Key { yaw, pitch, ..last });
    keys.push(Key { x, y, z, yaw, pitch });
}

/// From the centre of the room the stair opens into: through the door onto the bottom landing, up the
/// flight, across the top landing and through its door, to the centre of the upper room.
fn climb(s: &Stair, keys: &mut Vec<Key>) {
    let (lo, hi) = (s.lower_door, s.upper_door);
    // Square-on through each door: half a metre on either side of it.
    let into = |door: Point3<f64>, landing: Point3<f64>| {
        let d = Vector3::new(landing.x - door.x, landing.y - door.y, 0.0).normalize();
        (door - d * 0.5, door + d * 0.5)
    };
    let (a, _) = into(lo, s.bottom);
    push_turn_and_move(keys, a.x, a.y, lo.z, 0.22);
    push_turn_and_move(keys, s.bottom.x, s.bottom.y, s.bottom.z, 0.22);
    // Up the flight, heading up it and looking a little down at the steps.
    push_turn_and_move(keys, s.flight_start.x, s.flight_start.y, s.flight_start.z, 0.35);
    push_turn_and_move(keys, s.flight_end.x, s.flight_end.y, s.flight_end.z, 0.35);
    push_turn_and_move(keys, s.top.x, s.top.y, s.top.z, 0.25);
    let (beyond, _) = into(hi, s.top);
    push_turn_and_move(keys, hi.x, hi.y, hi.z, 0.22);
    push_turn_and_move(keys, beyond.x, beyond.y, hi.z, 0.22);
}

/// Walks the rooms of `order` (consecutive rooms share a door), looking around in each on its first
/// visit.
fn visit(scene: &Scene, order: &[usize], keys: &mut Vec<Key>, scanned: &mut [bool], rng: &mut Rng) {
    for (step, &r) in order.iter().enumerate() {
        let c = scene.rooms[r].centre();
        if step > 0 {
            let prev = order[step - 1];
            if let Some(d) = scene.doors.iter().find(|d| d.rooms == (prev.min(r), prev.max(r))) {
                // Approach the door square-on, step through, then head for the centre.
                let (ax, ay, bx, by) = if d.crossed_along_x {
                    let s = (c.x - d.centre.x).signum();
                    (d.centre.x - 0.5 * s, d.centre.y, d.centre.x + 0.5 * s, d.centre.y)
                } else {
                    let s = (c.y - d.centre.y).signum();
                    (d.centre.x, d.centre.y - 0.5 * s, d.centre.x, d.centre.y + 0.5 * s)
                };
                push_turn_and_move(keys, ax, ay, c.z, 0.22);
                push_turn_and_move(keys, bx, by, c.z, 0.22);
            }
            push_turn_and_move(keys, c.x, c.y, c.z, 0.25);
        } else if keys.last().is_some_and(|k| (k.x - c.x).hypot(k.y - c.y) > 1e-9 || k.z != c.z) {
            // Arriving from the stairs: head for the centre.
            push_turn_and_move(keys, c.x, c.y, c.z, 0.25);
        }
        if !scanned[r] {
            scanned[r] = true;
            // Look around once, on a small circle so views have parallax, tilting up and down.
            let last = *keys.last().unwrap_or(&Key { x: c.x, y: c.y, z: c.z, yaw: 0.0, pitch: 0.3 });
            let dir = if rng.chance(0.5) { 1.0 } else { -1.0 };
            let radius = rng.range(0.2, 0.4);
            let steps = 24;
            for i in 1..=steps {
                let t = f64::from(i) / f64::from(steps);
                let yaw = last.yaw + dir * std::f64::consts::TAU * t;
                let pitch = 0.3 + 0.15 * (std::f64::consts::TAU * 2.0 * t).sin();
                let off = yaw - dir * std::f64::consts::FRAC_PI_2;
                let (x, y) = (
                    c.x + radius * t.min(1.0 - t).min(0.25) * 4.0 * off.cos(),
                    c.y + radius * t.min(1.0 - t).min(0.25) * 4.0 * off.sin(),
                );
                keys.push(Key { x, y, z: c.z, yaw, pitch });
            }
        }
    }
}

/// Samples `frames` poses evenly by cost along the key poses.
fn sample(keys: &[Key], frames: usize, rng: &mut Rng) -> Vec<Pose> {
    let cost = |a: &Key, b: &Key| {
        (b.x - a.x).hypot(b.y - a.y).hypot(b.z - a.z) * COST_PER_M
            + ((b.yaw - a.yaw).abs() + (b.pitch - a.pitch).abs()) * COST_PER_RAD
    };
    let mut acc = vec![0.0];
    for w in keys.windows(2) {
        acc.push(acc.last().copied().unwrap_or(0.0) + cost(&w[0], &w[1]));
    }
    let total = acc.last().copied().unwrap_or(0.0);
    let bob_phase = rng.range(0.0, std::f64::consts::TAU);
    (0..frames)
        .map(|f| {
            let s = if frames > 1 { total * f as f64 / (frames - 1) as f64 } else { 0.0 };
            let i = acc.partition_point(|&a| a <= s).saturating_sub(1).min(keys.len().saturating_sub(2));
            let (a, b) = (keys[i], keys[(i + 1).min(keys.len() - 1)]);
            let span = acc.get(i + 1).copied().unwrap_or(total) - acc[i];
            let t = if span > 0.0 { ((s - acc[i]) / span).clamp(0.0, 1.0) } else { 0.0 };
            let lerp = |p: f64, q: f64| p + (q - p) * t;
            let z = lerp(a.z, b.z) + CAMERA_HEIGHT_M + 0.02 * (f as f64 * 0.7 + bob_phase).sin();
            camera_pose(
                Point3::new(lerp(a.x, b.x), lerp(a.y, b.y), z),
                lerp(a.yaw, b.yaw),
                lerp(a.pitch, b.pitch),
            )
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::layout::{LayoutConfig, generate};

    #[test]
    fn camera_looks_along_its_heading_with_opencv_axes() {
        let pose = camera_pose(Point3::new(1.0, 2.0, 1.25), 0.0, 0.0);
        // Camera z (forward) is world +x, camera x (right) is world -y, camera y (down) is world -z.
        let f = pose.rotation * Vector3::z();
        let r = pose.rotation * Vector3::x();
        let d = pose.rotation * Vector3::y();
        assert!((f - Vector3::x()).norm() < 1e-12);
        assert!((r + Vector3::y()).norm() < 1e-12);
        assert!((d + Vector3::z()).norm() < 1e-12);
    }

    #[test]
    fn the_tour_visits_every_room_and_returns() {
        for seed in 0..6 {
            let scene = generate(&LayoutConfig { seed, rooms: 2 + seed as usize, ..LayoutConfig::default() });
            let order = tour(&scene, 0, Some(0));
            assert_eq!(order.first(), Some(&0));
            assert_eq!(order.last(), Some(&0), "seed {seed}: {order:?}");
            for r in 0..scene.rooms.len() {
                assert!(order.contains(&r), "seed {seed}: room {r} not visited in {order:?}");
            }
            // Consecutive rooms share a door.
            for w in order.windows(2) {
                let p = (w[0].min(w[1]), w[0].max(w[1]));
                assert!(scene.doors.iter().any(|d| d.rooms == p), "seed {seed}: no door {p:?}");
            }
        }
    }

    #[test]
    fn poses_move_smoothly_at_robot_height() {
        let scene = generate(&LayoutConfig { seed: 3, rooms: 4, ..LayoutConfig::default() });
        let poses = trajectory(&scene, 150, 3);
        assert_eq!(poses.len(), 150);
        for w in poses.windows(2) {
            let step = (w[1].translation.vector - w[0].translation.vector).norm();
            let turn = w[0].rotation.angle_to(&w[1].rotation);
            assert!(step < 0.6, "step {step}");
            assert!(turn < 0.6, "turn {turn}");
        }
        assert!(poses.iter().all(|p| (p.translation.vector.z - CAMERA_HEIGHT_M).abs() < 0.05));
        // Every room holds some camera positions.
        for r in &scene.rooms {
            assert!(poses.iter().any(|p| r.contains_xy(p.translation.vector.x, p.translation.vector.y)));
        }
    }
}
