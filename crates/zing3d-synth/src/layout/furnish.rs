//! Furnishing: what each room type holds and how its pieces are placed together (a dining set, beds
//! with their nightstands, rows of identical copies, a piece beside or in front of another).

use super::*;

impl Builder {
    /// Furniture and small objects for room `r`, by its type.
    #[allow(clippy::too_many_lines)]
    pub(super) fn furnish(&mut self, r: usize) {
        let t = self.rooms[r].room_type;
        let p = |b: &mut Self, prob: f64| b.rng.chance(prob);
        match t {
            RoomType::LivingRoom => {
                let sofa = self.place_wall(r, Kind::Sofa, None, None);
                if let Some(stand) = self.place_wall(r, Kind::TvStand, None, None) {
                    self.place_on(stand, Kind::Tv, Some(0));
                }
                // Twin armchairs side by side (one when the pair does not fit).
                let chair = models::build(Kind::Armchair, &mut self.rng, None);
                let gap = self.rng.range(0.15, 0.35);
                if self.place_row(r, vec![chair.clone(), chair], gap).is_none() {
                    self.place_wall(r, Kind::Armchair, None, None);
                }
                let model = models::build(Kind::CoffeeTable, &mut self.rng, None);
                let table = self.place_free(r, model, [0.25, 0.25]).map(|x| x.0);
                if let Some(table) = table {
                    if p(self, 0.8) {
                        self.place_on(table, Kind::RemoteControl, None);
                    }
                    self.place_on(table, Kind::Mug, None);
                    if p(self, 0.6) {
                        self.place_on(table, Kind::Cup, None);
                    }
                }
                if let Some(sofa) = sofa
                    && p(self, 0.5)
                {
                    let o = self.objects[sofa as usize - 1].clone();
                    let table = models::build(Kind::SideTable, &mut self.rng, None);
                    let sx = if p(self, 0.5) { -1.0 } else { 1.0 };
                    if let Some(t) = self.beside(r, &o, table, sx)
                        && p(self, 0.5)
                    {
                        self.place_on(t, Kind::TableLamp, None);
                    }
                }
                if p(self, 0.7) {
                    self.place_wall(r, Kind::FloorLamp, None, None);
                }
                if p(self, 0.8) {
                    self.place_wall(r, Kind::Plant, None, None);
                }
                if p(self, 0.7) {
                    self.bookshelf(r);
                }
                if p(self, 0.8) {
                    self.place_on_wall(r, Kind::PictureFrame, 1.35);
                }
            }
            RoomType::Kitchen => {
                let dining_room = self.rooms.iter().any(|x| x.room_type == RoomType::DiningRoom);
                let counter = self.place_wall(r, Kind::Counter, None, None);
                if let Some(c) = counter {
                    self.place_on(c, Kind::Sink, None);
                    if p(self, 0.8) {
                        self.place_on(c, Kind::Microwave, None);
                    }
                    if p(self, 0.7) {
                        self.place_on(c, Kind::Kettle, None);
                    }
                    if p(self, 0.6) {
                        self.place_on(c, Kind::Mug, None);
                    }
                    if p(self, 0.5) {
                        self.place_on(c, Kind::Bowl, None);
                    }
                }
                // With no dining room the kitchen has the table and chairs.
                if !dining_room {
                    self.dining_set(r, Kind::KitchenTable, 2);
                }
                self.place_wall(r, Kind::Fridge, None, None);
                self.place_wall(r, Kind::Stove, None, None);
                if p(self, 0.6) {
                    self.place_wall(r, Kind::TrashCan, None, None);
                }
                if p(self, 0.4) {
                    self.place_wall(r, Kind::Plant, None, None);
                }
                if p(self, 0.3)
                    && let Some(shelf) = self.place_on_wall(r, Kind::WallShelf, 1.1)
                {
                    let kind = *self.rng.pick(&[Kind::Bowl, Kind::Mug, Kind::Vase]);
                    self.place_on(shelf, kind, None);
                }
            }
            RoomType::Bedroom => {
                // The first bedroom is a twin room when the row fits.
                let first = !self.rooms[..r].iter().any(|x| x.room_type == RoomType::Bedroom);
                let (beds, stands) = self.beds(r, first);
                for &bed in &beds {
                    self.place_on(bed, Kind::Pillow, None);
                }
                if beds.len() == 1 && p(self, 0.5) {
                    self.place_on(beds[0], Kind::Pillow, None);
                }
                for (k, &ns) in stands.iter().enumerate() {
                    let small = if k == 0 { Kind::TableLamp } else { Kind::AlarmClock };
                    if k == 0 || p(self, 0.6) {
                        self.place_on(ns, small, None);
                    }
                }
                self.place_wall(r, Kind::Wardrobe, None, None);
                if p(self, 0.6) {
                    self.place_on_wall(r, Kind::PictureFrame, 1.4);
                }
                if p(self, 0.4) {
                    self.place_wall(r, Kind::Plant, None, None);
                }
            }
            RoomType::Bathroom => {
                self.place_wall(r, Kind::Toilet, None, None);
                if p(self, 0.8) {
                    self.place_wall(r, Kind::Bathtub, None, None);
                }
                self.place_wall(r, Kind::BathroomSink, None, None);
                self.place_on_wall(r, Kind::Mirror, 1.2);
                self.place_on_wall(r, Kind::Towel, 0.95);
                if p(self, 0.6) {
                    self.place_wall(r, Kind::TrashCan, None, None);
                }
            }
            RoomType::Office => {
                if let Some(desk) = self.place_wall(r, Kind::Desk, None, None) {
                    // Twin monitors side by side at the back of the desk.
                    let monitor = models::build(Kind::Monitor, &mut self.rng, None);
                    let gap = self.rng.range(0.02, 0.06);
                    if self.place_row_on(desk, vec![monitor.clone(), monitor], gap).is_none() {
                        self.place_on(desk, Kind::Monitor, None);
                    }
                    self.place_on(desk, Kind::Keyboard, None);
                    self.place_on(desk, Kind::Mouse, None);
                    if p(self, 0.5) {
                        self.place_on(desk, Kind::Mug, None);
                    }
                    if p(self, 0.4) {
                        self.place_on(desk, Kind::TableLamp, None);
                    }
                    let o = self.objects[desk as usize - 1].clone();
                    self.in_front(r, &o, Kind::OfficeChair, 0.55);
                    let tower = models::build(Kind::ComputerTower, &mut self.rng, None);
                    self.beside(r, &o, tower, 1.0);
                }
                self.bookshelf(r);
                if p(self, 0.6) {
                    self.place_wall(r, Kind::FilingCabinet, None, None);
                }
                if p(self, 0.4)
                    && let Some(shelf) = self.place_on_wall(r, Kind::WallShelf, 1.2)
                {
                    self.place_on(shelf, Kind::Books, None);
                    if p(self, 0.5) {
                        self.place_on(shelf, Kind::Vase, None);
                    }
                }
                if p(self, 0.5) {
                    self.place_wall(r, Kind::Plant, None, None);
                }
            }
            RoomType::DiningRoom => {
                self.dining_set(r, Kind::DiningTable, 6);
                if let Some(sb) = self.place_wall(r, Kind::Sideboard, None, None)
                    && p(self, 0.6)
                {
                    self.place_on(sb, Kind::Vase, None);
                }
                if p(self, 0.7) {
                    self.place_on_wall(r, Kind::PictureFrame, 1.4);
                }
                if p(self, 0.6) {
                    self.place_wall(r, Kind::Plant, None, None);
                }
            }
            RoomType::Hallway => {
                self.place_wall(r, Kind::ShoeRack, None, None);
                self.place_wall(r, Kind::CoatRack, None, None);
                if p(self, 0.6) {
                    self.place_wall(r, Kind::Bench, None, None);
                }
                self.place_on_wall(r, Kind::PictureFrame, 1.4);
                if p(self, 0.5) {
                    self.place_wall(r, Kind::Plant, None, None);
                }
            }
        }
    }

    /// A bookshelf against a wall with books on some boards and a small object on another.
    fn bookshelf(&mut self, r: usize) {
        if let Some(shelf) = self.place_wall(r, Kind::Bookshelf, None, None) {
            let boards = self.surfaces[shelf as usize - 1].len();
            let mut order: Vec<usize> = (0..boards).collect();
            self.rng.shuffle(&mut order);
            for (k, &b) in order.iter().enumerate().take(3) {
                let kind = if k < 2 {
                    Kind::Books
                } else {
                    *self.rng.pick(&[Kind::Vase, Kind::Plant, Kind::AlarmClock])
                };
                self.place_on(shelf, kind, Some(b));
            }
        }
    }

    /// A table (`kind`) with up to `chairs` identical chairs around it, on its two long sides: one a
    /// side for 2, two for 4, three for 6 when the table is long enough (1.7 m).
    fn dining_set(&mut self, r: usize, kind: Kind, chairs: usize) {
        let table = models::build(kind, &mut self.rng, None);
        let (lo, hi) = table.extent();
        // Chairs reach 0.44 m out from the long sides; a little room at the ends.
        let placed = self
            .place_free(r, table.clone(), [0.15, 0.45])
            .or_else(|| self.place_end_to_wall(r, table, [0.15, 0.45]));
        let Some((id, at, yaw)) = placed else { return };
        let palette = self.objects[id as usize - 1].colour.clone();
        let (s, c) = yaw.sin_cos();
        let length = hi.x - lo.x;
        let per_side = (chairs / 2).clamp(1, if length >= 1.7 { 3 } else { 2 });
        let chair = models::build(Kind::DiningChair, &mut self.rng, Some(&palette));
        for (ly, face) in [(lo.y - 0.12, 0.0), (hi.y + 0.12, std::f64::consts::PI)] {
            for k in 0..per_side {
                // Evenly along the side: the centres of `per_side` equal slices of the length.
                let lx = lo.x + length * (k as f64 + 0.5) / per_side as f64;
                // The chair's front (+y) faces the table: chairs on the -y side look +y.
                let off = if face == 0.0 { -0.1 } else { 0.1 };
                let (x, y) = (at.x + c * lx - s * (ly + off), at.y + s * lx + c * (ly + off));
                self.add(chair.clone(), r, Point3::new(x, y, 0.0), yaw + face, None);
            }
        }
    }

    /// The beds of a bedroom and the nightstands beside them: in a twin room (`twin`) two identical
    /// single beds with a nightstand beside each, the nightstands identical too; otherwise (or when
    /// that row does not fit) a double bed between two identical nightstands.
    fn beds(&mut self, r: usize, twin: bool) -> (Vec<u32>, Vec<u32>) {
        let stand = models::build(Kind::Nightstand, &mut self.rng, None);
        if twin {
            let bed = models::build(Kind::SingleBed, &mut self.rng, None);
            let row = vec![bed.clone(), stand.clone(), bed, stand.clone()];
            if let Some(ids) = self.place_row(r, row, 0.08) {
                return (vec![ids[0], ids[2]], vec![ids[1], ids[3]]);
            }
        }
        let bed = models::build(Kind::Bed, &mut self.rng, None);
        if let Some(ids) = self.place_row(r, vec![stand.clone(), bed.clone(), stand.clone()], 0.08) {
            return (vec![ids[1]], vec![ids[0], ids[2]]);
        }
        // The bed alone, and a nightstand wherever one fits beside it.
        let Some(bed) = self.place_row(r, vec![bed], 0.0).and_then(|ids| ids.first().copied()) else {
            return (Vec::new(), Vec::new());
        };
        let o = self.objects[bed as usize - 1].clone();
        let stands = [-1.0, 1.0].into_iter().filter_map(|sx| self.beside(r, &o, stand.clone(), sx)).collect();
        (vec![bed], stands)
    }

    /// Places `row` side by side against one wall of room `r`, left to right in the models' own frame
    /// (x across), `gap_m` apart, each with its back to the wall; all of them or none. Returns their
    /// ids in row order.
    fn place_row(&mut self, r: usize, row: Vec<Model>, gap_m: f64) -> Option<Vec<u32>> {
        let extents: Vec<_> = row.iter().map(Model::extent).collect();
        let offsets = row_offsets(&extents, gap_m);
        let half_width =
            (extents.iter().map(|(lo, hi)| hi.x - lo.x).sum::<f64>() + gap_m * (row.len() - 1) as f64) / 2.0
                + 0.03;
        let room = self.rooms[r].clone();
        for _ in 0..PLACE_TRIES {
            let side = *self.rng.pick(&Side::ALL);
            let yaw = side.yaw();
            let (s, c) = yaw.sin_cos();
            let (along, inward) = ([c, s], [-s, c]);
            // The row's centre, drawn where the whole row lies along the wall.
            let (a, b) = match side {
                Side::South | Side::North => (room.min[0] + half_width, room.max[0] - half_width),
                Side::West | Side::East => (room.min[1] + half_width, room.max[1] - half_width),
            };
            if a >= b {
                continue;
            }
            let u = self.rng.range(a, b);
            let wall = match side {
                Side::South => [u, room.min[1]],
                Side::North => [u, room.max[1]],
                Side::West => [room.min[0], u],
                Side::East => [room.max[0], u],
            };
            let spots: Vec<[f64; 2]> = extents
                .iter()
                .zip(&offsets)
                .map(|((lo, _), &u)| {
                    let back = -lo.y + 0.03;
                    [wall[0] + along[0] * u + inward[0] * back, wall[1] + along[1] * u + inward[1] * back]
                })
                .collect();
            let fps: Vec<Rect> = row.iter().zip(&spots).map(|(m, p)| footprint(m, p[0], p[1], yaw)).collect();
            if fps.iter().all(|fp| self.is_free(r, fp)) {
                self.occupied[r].extend(fps);
                let ids = row
                    .into_iter()
                    .zip(spots)
                    .map(|(m, p)| self.add(m, r, Point3::new(p[0], p[1], 0.0), yaw, None))
                    .collect();
                return Some(ids);
            }
        }
        None
    }

    /// Places `row` side by side at the back of the first surface of object `parent`, along its width,
    /// `gap_m` apart, facing the way it faces; all of them or none. Returns their ids in row order.
    fn place_row_on(&mut self, parent: u32, row: Vec<Model>, gap_m: f64) -> Option<Vec<u32>> {
        let p = parent as usize - 1;
        let r = self.objects[p].room;
        let yaw = self.objects[p].yaw_rad;
        let (sf, _) = *self.surfaces[p].first()?;
        let (s, c) = yaw.sin_cos();
        let (along, front) = ([c, s], [-s, c]);
        // Half sizes of the (world-aligned) surface along the parent's width and depth.
        let half_along = along[0].abs() * sf.half[0] + along[1].abs() * sf.half[1];
        let half_front = front[0].abs() * sf.half[0] + front[1].abs() * sf.half[1];
        let extents: Vec<_> = row.iter().map(Model::extent).collect();
        let offsets = row_offsets(&extents, gap_m);
        let width: f64 =
            extents.iter().map(|(lo, hi)| hi.x - lo.x).sum::<f64>() + gap_m * (row.len() - 1) as f64;
        let slack = half_along + 0.06 - width / 2.0;
        if slack < 0.0 {
            return None;
        }
        let area = Rect {
            min: [sf.centre[0] - sf.half[0] - 0.06, sf.centre[1] - sf.half[1] - 0.06],
            max: [sf.centre[0] + sf.half[0] + 0.06, sf.centre[1] + sf.half[1] + 0.06],
        };
        let back = [sf.centre[0] - front[0] * half_front, sf.centre[1] - front[1] * half_front];
        for _ in 0..PLACE_TRIES {
            let t = self.rng.range(-slack, slack) * 0.5;
            let spots: Vec<[f64; 2]> = extents
                .iter()
                .zip(&offsets)
                .map(|((lo, _), &u)| {
                    let d = -lo.y + 0.02;
                    [back[0] + along[0] * (u + t) + front[0] * d, back[1] + along[1] * (u + t) + front[1] * d]
                })
                .collect();
            let fps: Vec<Rect> = row.iter().zip(&spots).map(|(m, q)| footprint(m, q[0], q[1], yaw)).collect();
            let free = fps.iter().all(|fp| {
                let grown = Rect {
                    min: [fp.min[0] - 0.03, fp.min[1] - 0.03],
                    max: [fp.max[0] + 0.03, fp.max[1] + 0.03],
                };
                fp.inside(&area) && !self.surfaces[p][0].1.iter().any(|o| o.overlaps(&grown))
            });
            if free {
                self.surfaces[p][0].1.extend(fps);
                let ids = row
                    .into_iter()
                    .zip(spots)
                    .map(|(m, q)| self.add(m, r, Point3::new(q[0], q[1], sf.z), yaw, Some(parent)))
                    .collect();
                return Some(ids);
            }
        }
        None
    }

    /// Places `model` against the same wall as `o`, beside it (`side` -1 left, +1 right in o's frame).
    fn beside(&mut self, r: usize, o: &SceneObject, model: Model, side: f64) -> Option<u32> {
        let (lo, hi) = model.extent();
        let (s, c) = o.yaw_rad.sin_cos();
        let lx = side * (o.half.x + (hi.x - lo.x) / 2.0 + 0.08);
        let ly = -o.half.y + (hi.y - lo.y) / 2.0;
        let base = Point3::new(o.centre.x, o.centre.y, 0.0);
        let (x, y) = (base.x + c * lx - s * ly, base.y + s * lx + c * ly);
        let fp = footprint(&model, x, y, o.yaw_rad);
        if self.is_free(r, &fp) {
            self.occupied[r].push(fp);
            return Some(self.add(model, r, Point3::new(x, y, 0.0), o.yaw_rad, None));
        }
        None
    }

    /// Places `kind` in front of `o`, facing it, at `gap` from its front.
    fn in_front(&mut self, r: usize, o: &SceneObject, kind: Kind, gap: f64) -> Option<u32> {
        let model = models::build(kind, &mut self.rng, None);
        let (s, c) = o.yaw_rad.sin_cos();
        let ly = o.half.y + gap * 0.5;
        let (x, y) = (o.centre.x - s * ly, o.centre.y + c * ly);
        let yaw = o.yaw_rad + std::f64::consts::PI;
        let fp = footprint(&model, x, y, yaw);
        let room = &self.rooms[r];
        let inside = fp.min[0] > room.min[0]
            && fp.max[0] < room.max[0]
            && fp.min[1] > room.min[1]
            && fp.max[1] < room.max[1];
        if inside && !self.occupied[r].iter().any(|q| q.overlaps(&fp)) {
            self.occupied[r].push(fp);
            return Some(self.add(model, r, Point3::new(x, y, 0.0), yaw, None));
        }
        None
    }
}
