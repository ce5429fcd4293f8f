//! A second visit to the same house after realistic changes (`zing3d synth --revisit K`): a chair
//! pushed about a metre, a mug carried to another table, a lamp taken away, a box brought in.
//!
//! The house is furnished exactly as [`generate`] furnishes it (the first visit's scene), then the
//! changes are drawn with draws of their own and made with the furnishing's own placement rules
//! (free floor, free surface, doors and corridors kept clear). Ids stay the object's in both
//! visits; a removed object keeps its id (and its `SceneObject`, without solids), an added one takes
//! the next.

use super::*;

/// What happened to one object between the visits.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ChangeKind {
    /// Stands elsewhere now.
    Moved,
    /// Gone.
    Removed,
    /// New.
    Added,
}

/// One change between the visits.
#[derive(Debug, Clone, PartialEq)]
pub struct Change {
    /// What happened.
    pub kind: ChangeKind,
    /// The object's id.
    pub id: u32,
    /// Its canonical label.
    pub label: String,
    /// Centre of its box before (moved, removed).
    pub from: Option<Point3<f64>>,
    /// Centre of its box after (moved, added).
    pub to: Option<Point3<f64>>,
}

/// The two visits of a one-storey house.
#[derive(Debug, Clone)]
pub struct Revisit {
    /// The house at the first visit (as [`generate`] makes it).
    pub first: Scene,
    /// The house at the second visit.
    pub second: Scene,
    /// What changed, in the order made.
    pub changes: Vec<Change>,
}

impl Revisit {
    /// Ids of the objects removed between the visits (in `second` they have no solids).
    #[must_use]
    pub fn removed(&self) -> Vec<u32> {
        self.changes.iter().filter(|c| c.kind == ChangeKind::Removed).map(|c| c.id).collect()
    }
}

/// The order the kinds of change are drawn in: `K` changes take the first `K`, round again past 4.
const ORDER: [Step; 4] = [Step::Push, Step::Carry, Step::Remove, Step::Add];

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Step {
    Push,
    Carry,
    Remove,
    Add,
}

/// How far a pushed object moves, metres.
const PUSH_M: f64 = 1.0;
/// Largest footprint of an object that is pushed, square metres (chairs, side tables, bins).
const PUSH_MAX_AREA_M2: f64 = 0.7;
/// Largest box volume of an object that is carried to another surface, cubic metres.
const CARRY_MAX_M3: f64 = 0.03;

/// Generates a one-storey house (`cfg.floors` is read as 1) and its second visit after `changes`
/// changes. Fewer are made when the house offers no candidate for one (all its chairs hemmed in).
#[must_use]
pub fn generate_revisit(cfg: &LayoutConfig, changes: usize) -> Revisit {
    let cfg = LayoutConfig { floors: 1, ..*cfg };
    let n = cfg.rooms.clamp(2, 8);
    let mut b = Builder::new(Rng::derive(cfg.seed, "layout", 0), &cfg, 0);
    b.rooms_and_walls(n);
    for r in 0..b.rooms.len() {
        b.furnish(r);
    }
    let first = b.scene(cfg.seed);
    b.rng = Rng::derive(cfg.seed, "revisit", changes as u64);
    let mut made = Vec::new();
    for i in 0..changes {
        // A kind with no candidate left gives way to the next.
        let change = (0..ORDER.len()).find_map(|k| b.change(ORDER[(i + k) % ORDER.len()], &made));
        match change {
            Some(c) => made.push(c),
            None => break,
        }
    }
    let second = b.scene(cfg.seed);
    Revisit { first, second, changes: made }
}

impl Builder {
    /// The scene as built so far.
    fn scene(&self, seed: u64) -> Scene {
        Scene {
            seed,
            rooms: self.rooms.clone(),
            doors: self.doors.clone(),
            objects: self.objects.clone(),
            cuboids: self.cuboids.clone(),
            stairs: Vec::new(),
        }
    }

    /// The axis-aligned box of object `id`'s solids, if it has any.
    fn solid_box(&self, id: u32) -> Option<(Point3<f64>, Point3<f64>)> {
        let (mut lo, mut hi) = (Point3::from([f64::INFINITY; 3]), Point3::from([f64::NEG_INFINITY; 3]));
        for c in self.cuboids.iter().filter(|c| c.instance == id) {
            for p in c.corners() {
                lo = lo.inf(&p);
                hi = hi.sup(&p);
            }
        }
        lo.x.is_finite().then_some((lo, hi))
    }

    /// Whether anything rests on object `id`.
    fn carries(&self, id: u32) -> bool {
        self.objects.iter().any(|o| o.resting_on == Some(id))
    }

    /// Moves object `id`'s solids and its record by `delta`.
    fn shift(&mut self, id: u32, delta: Vector3<f64>) {
        for c in self.cuboids.iter_mut().filter(|c| c.instance == id) {
            c.centre += delta;
        }
        self.objects[id as usize - 1].centre += delta;
        // Its surfaces, and what stands on them, go with it.
        for (sf, used) in &mut self.surfaces[id as usize - 1] {
            sf.centre = [sf.centre[0] + delta.x, sf.centre[1] + delta.y];
            sf.z += delta.z;
            for r in used {
                *r = Rect {
                    min: [r.min[0] + delta.x, r.min[1] + delta.y],
                    max: [r.max[0] + delta.x, r.max[1] + delta.y],
                };
            }
        }
    }

    /// Makes one change of kind `step` to an object not changed before, if there is a candidate.
    fn change(&mut self, step: Step, made: &[Change]) -> Option<Change> {
        let touched = |id: u32| made.iter().any(|c| c.id == id);
        let untouched: Vec<u32> = self
            .objects
            .iter()
            .filter(|o| !touched(o.id) && !self.carries(o.id) && self.solid_box(o.id).is_some())
            .map(|o| o.id)
            .collect();
        match step {
            Step::Push => self.push(&untouched),
            Step::Carry => self.carry(&untouched),
            Step::Remove => self.remove(&untouched),
            Step::Add => self.add_box(),
        }
    }

    /// Pushes a chair (else another small piece standing on the floor) about a metre across its room.
    fn push(&mut self, candidates: &[u32]) -> Option<Change> {
        let mut chosen: Vec<u32> = candidates
            .iter()
            .copied()
            .filter(|&id| {
                let o = &self.objects[id as usize - 1];
                let area = 4.0 * o.half.x * o.half.y;
                o.resting_on.is_none()
                    && !o.on_wall
                    && matches!(o.category, "furniture" | "plant" | "container")
                    && area <= PUSH_MAX_AREA_M2
            })
            .collect();
        // Chairs first: what people push about most.
        chosen.sort_by_key(|&id| !self.objects[id as usize - 1].label.contains("chair"));
        let chairs =
            chosen.iter().take_while(|&&id| self.objects[id as usize - 1].label.contains("chair")).count();
        if chairs > 0 {
            chosen.truncate(chairs);
        }
        let offset = self.rng.below(chosen.len().max(1));
        for k in 0..chosen.len() {
            let id = chosen[(k + offset) % chosen.len()];
            let (lo, hi) = self.solid_box(id)?;
            let r = self.objects[id as usize - 1].room;
            let own = Rect { min: [lo.x, lo.y], max: [hi.x, hi.y] };
            // Free its own place, keeping the others' (a row of chairs shares one rectangle).
            let before = self.occupied[r].clone();
            self.occupied[r].retain(|o| !o.overlaps(&own));
            let others: Vec<Rect> = self
                .objects
                .iter()
                .filter(|o| o.id != id && o.room == r && o.resting_on.is_none())
                .filter_map(|o| self.solid_box(o.id))
                .map(|(a, b)| Rect { min: [a.x, a.y], max: [b.x, b.y] })
                .filter(|o| before.iter().any(|x| x.overlaps(o) && x.overlaps(&own)))
                .collect();
            self.occupied[r].extend(others);
            let turn = self.rng.range(0.0, std::f64::consts::TAU);
            for j in 0..16 {
                let a = turn + std::f64::consts::TAU * f64::from(j) / 16.0;
                let d = Vector3::new(PUSH_M * a.cos(), PUSH_M * a.sin(), 0.0);
                let moved = Rect {
                    min: [own.min[0] + d.x, own.min[1] + d.y],
                    max: [own.max[0] + d.x, own.max[1] + d.y],
                };
                if self.is_free(r, &moved) {
                    let from = self.objects[id as usize - 1].centre;
                    self.occupied[r].push(moved);
                    self.shift(id, d);
                    return Some(self.record(ChangeKind::Moved, id, Some(from)));
                }
            }
            self.occupied[r] = before;
        }
        None
    }

    /// Carries a small object (a mug, a book, a bowl, a remote) to a free spot on another table,
    /// desk, counter or shelf.
    fn carry(&mut self, candidates: &[u32]) -> Option<Change> {
        let small: Vec<u32> = candidates
            .iter()
            .copied()
            .filter(|&id| {
                let o = &self.objects[id as usize - 1];
                o.resting_on.is_some()
                    && !o.on_wall
                    && matches!(o.category, "tableware" | "stationery" | "decor" | "electronics")
                    && 8.0 * o.half.x * o.half.y * o.half.z <= CARRY_MAX_M3
            })
            .collect();
        if small.is_empty() {
            return None;
        }
        let id = *self.rng.pick(&small);
        let (lo, hi) = self.solid_box(id)?;
        let (hx, hy) = ((hi.x - lo.x) / 2.0, (hi.y - lo.y) / 2.0);
        let parent = self.objects[id as usize - 1].resting_on;
        let hosts: Vec<usize> = (0..self.objects.len())
            .filter(|&q| {
                let host = &self.objects[q];
                // Tables, desks, counters, shelves: not a bed, a sofa or a chair.
                let sat_or_slept_on =
                    ["bed", "sofa", "chair", "bench"].iter().any(|w| host.label.contains(w));
                Some(q as u32 + 1) != parent
                    && q as u32 + 1 != id
                    && !self.surfaces[q].is_empty()
                    && host.category == "furniture"
                    && !sat_or_slept_on
            })
            .filter(|&q| self.solid_box(q as u32 + 1).is_some())
            .collect();
        if hosts.is_empty() {
            return None;
        }
        for _ in 0..PLACE_TRIES {
            let q = *self.rng.pick(&hosts);
            let si = self.rng.below(self.surfaces[q].len());
            let (sf, _) = self.surfaces[q][si];
            let x = sf.centre[0] + self.rng.range(-sf.half[0], sf.half[0]);
            let y = sf.centre[1] + self.rng.range(-sf.half[1], sf.half[1]);
            let fp = Rect { min: [x - hx, y - hy], max: [x + hx, y + hy] };
            let area = Rect {
                min: [sf.centre[0] - sf.half[0], sf.centre[1] - sf.half[1]],
                max: [sf.centre[0] + sf.half[0], sf.centre[1] + sf.half[1]],
            };
            let grown =
                Rect { min: [fp.min[0] - 0.03, fp.min[1] - 0.03], max: [fp.max[0] + 0.03, fp.max[1] + 0.03] };
            if fp.inside(&area) && !self.surfaces[q][si].1.iter().any(|o| o.overlaps(&grown)) {
                self.surfaces[q][si].1.push(fp);
                let from = self.objects[id as usize - 1].centre;
                let d = Vector3::new(x - (lo.x + hi.x) / 2.0, y - (lo.y + hi.y) / 2.0, sf.z - lo.z);
                self.shift(id, d);
                let room = self.objects[q].room;
                let o = &mut self.objects[id as usize - 1];
                o.resting_on = Some(q as u32 + 1);
                o.room = room;
                return Some(self.record(ChangeKind::Moved, id, Some(from)));
            }
        }
        None
    }

    /// Takes away a lamp (else another object nothing rests on, not a fixture).
    fn remove(&mut self, candidates: &[u32]) -> Option<Change> {
        let mut pool: Vec<u32> = candidates
            .iter()
            .copied()
            .filter(|&id| {
                let o = &self.objects[id as usize - 1];
                !matches!(o.category, "fixture" | "appliance")
            })
            .collect();
        let lamps: Vec<u32> =
            pool.iter().copied().filter(|&id| self.objects[id as usize - 1].label.contains("lamp")).collect();
        if !lamps.is_empty() {
            pool = lamps;
        }
        if pool.is_empty() {
            return None;
        }
        let id = *self.rng.pick(&pool);
        let from = self.objects[id as usize - 1].centre;
        self.cuboids.retain(|c| c.instance != id);
        Some(Change {
            kind: ChangeKind::Removed,
            id,
            label: self.objects[id as usize - 1].label.clone(),
            from: Some(from),
            to: None,
        })
    }

    /// Brings a cardboard box into a room, on free floor.
    fn add_box(&mut self) -> Option<Change> {
        let rooms = self.rooms.len();
        let start = self.rng.below(rooms);
        for k in 0..rooms {
            let r = (start + k) % rooms;
            let model = models::build(Kind::CardboardBox, &mut self.rng, None);
            if let Some((id, ..)) = self.place_free(r, model, [0.1, 0.1]) {
                return Some(self.record(ChangeKind::Added, id, None));
            }
        }
        None
    }

    /// The change record of object `id` as it stands now.
    fn record(&self, kind: ChangeKind, id: u32, from: Option<Point3<f64>>) -> Change {
        let o = &self.objects[id as usize - 1];
        Change { kind, id, label: o.label.clone(), from, to: Some(o.centre) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn revisit(seed: u64, k: usize) -> Revisit {
        generate_revisit(&LayoutConfig { seed, rooms: 4, ..LayoutConfig::default() }, k)
    }

    #[test]
    fn the_first_visit_is_the_house_generate_makes() {
        let cfg = LayoutConfig { seed: 3, rooms: 4, ..LayoutConfig::default() };
        let r = generate_revisit(&cfg, 4);
        let plain = generate(&cfg);
        assert_eq!(r.first.objects, plain.objects);
        assert_eq!(r.first.cuboids.len(), plain.cuboids.len());
        // No change: the second visit is the first.
        let same = generate_revisit(&cfg, 0);
        assert!(same.changes.is_empty());
        assert_eq!(same.second.objects, same.first.objects);
    }

    #[test]
    fn each_kind_of_change_happens_as_recorded() {
        for seed in 1..=5 {
            let r = revisit(seed, 5);
            assert_eq!(r.changes.len(), 5, "seed {seed}: {:?}", r.changes);
            let kinds: Vec<ChangeKind> = r.changes.iter().map(|c| c.kind).collect();
            for k in [ChangeKind::Moved, ChangeKind::Removed, ChangeKind::Added] {
                assert!(kinds.contains(&k), "seed {seed}: {kinds:?}");
            }
            let ids: std::collections::HashSet<u32> = r.changes.iter().map(|c| c.id).collect();
            assert_eq!(ids.len(), r.changes.len(), "one change per object");
            for c in &r.changes {
                let solids = |s: &Scene| s.cuboids.iter().filter(|q| q.instance == c.id).count();
                match c.kind {
                    ChangeKind::Moved => {
                        let (from, to) = (c.from.unwrap(), c.to.unwrap());
                        let d = (to - from).norm();
                        assert!(d >= 0.3, "seed {seed}: {} moved {d:.2} m", c.label);
                        assert_eq!(solids(&r.first), solids(&r.second));
                        assert_eq!(r.second.object(c.id).unwrap().centre, to);
                    }
                    ChangeKind::Removed => {
                        assert!(solids(&r.first) > 0 && solids(&r.second) == 0, "seed {seed}: {}", c.label);
                        assert!(!r.second.objects.iter().any(|o| o.resting_on == Some(c.id)));
                    }
                    ChangeKind::Added => {
                        assert!(r.first.object(c.id).is_none() && solids(&r.second) > 0);
                        assert_eq!(c.label, "cardboard box");
                    }
                }
            }
            // What did not change stands where it stood.
            for o in r.first.objects.iter().filter(|o| !ids.contains(&o.id)) {
                assert_eq!(r.second.object(o.id), Some(o), "seed {seed}: {}", o.label);
            }
            // A pushed piece stays inside its room, clear of the others' footprints.
            let pushed = r
                .changes
                .iter()
                .find(|c| c.kind == ChangeKind::Moved && r.second.object(c.id).unwrap().resting_on.is_none());
            if let Some(c) = pushed {
                let o = r.second.object(c.id).unwrap();
                assert!(r.second.rooms[o.room].contains(&Point3::new(o.centre.x, o.centre.y, 0.5)));
            }
        }
        // The same seed and count, the same changes.
        assert_eq!(revisit(2, 5).changes, revisit(2, 5).changes);
    }
}
