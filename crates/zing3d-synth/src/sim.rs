//! The simulated VLM (`--vlm sim`): answers each chunk of a synthetic dataset from `truth.json` and the
//! instance images with the JSON text a real VLM would send. **It is a simulator for offline use and
//! tests, not a model**: it knows the truth and degrades it with seeded noise.
//!
//! The text goes through the same code path as a live backend's answer (prompt built, lenient parse,
//! strict validation, retry with feedback, accounting, run report), because [`SimVlm`] is just another
//! [`VlmBackend`].
//!
//! # The default profile ([`SimProfile::default`], `--sim-noise 1`)
//! Chosen to resemble what Gemini-class models do on indoor frames, not to flatten the engine:
//! - **Visibility.** A view lists an object when at least 0.08% of the image (and 25 pixels) shows it,
//!   and at least 64 pixels of the image as sent (the call's `image_sizes`): a downscaled image loses
//!   small objects.
//! - **Misses**, per object and chunk: 2% base, up to +25% when small in every view (under 0.4% of the
//!   image, or under 1229 pixels of the image as sent), +12% when far (beyond 3 m, full at 6 m), +12% when mostly hidden (visible pixels under half
//!   of its projected box) and +8% when cut by the image border in every view; about 10% overall.
//!   A listed object also loses single views with 10% probability.
//! - **Hallucinations**: 12% of chunks add an object that is not there (a few per scene), with boxes in
//!   one to three frames.
//! - **Labels**: the canonical label half of the time, a synonym otherwise ("chair", "wooden chair",
//!   "dining chair"), a colour word in front a third of the time; 3% confusions with a similar class (a
//!   mug called a cup). Descriptions vary between chunks.
//! - **Boxes**: the tight box of the visible pixels (so border-cut objects cover only their visible
//!   part), every edge pushed outward by 5-20% of the box size and jittered by 3%, clipped to the image.
//! - **Relations**: 70% of the true relations between listed objects; 5% of stated relations wrong.
//! - **Rooms**: 3% wrong room types (chunk and object).
//! - **Splits**: 3% of objects with two or more views are listed as two ids in one chunk.
//! - **Malformed answers**: 2% of first attempts are truncated mid-JSON.
//!
//! Every probability and the box push scale with one knob (`noise`, default 1; 0 gives the ideal
//! answer of the visible truth). Randomness is seeded per chunk and attempt, so answers do not depend
//! on concurrency.

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use serde::{Deserialize, Serialize};
use zing3d_datasets::{FrameEntry, ReadOptions};
use zing3d_eval::{SceneTruth, TruthObject};
use zing3d_geometry::{PinholeIntrinsics, Pose};
use zing3d_scene2d::PredicateKind;
use zing3d_vlm::{
    BoxConvention, BoxFuture, FrameBox, Object2d, Relation2d, SceneGraph2d, TokenUsage, VlmBackend, VlmCall,
    VlmReply,
};

use crate::error::{Result, SynthError};
use crate::rng::Rng;
use crate::scene::RoomType;
use crate::truth::stated;

/// Name of the simulator's report beside a built graph.
pub const SIM_REPORT_FILE: &str = "sim_report.json";

/// The noise profile of the simulator (probabilities at `noise = 1`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct SimProfile {
    /// Scale of every probability and of the box push (0 = ideal answers).
    pub noise: f64,
    /// Seed of the answers.
    pub seed: u64,
    /// Smallest share of the image an object must cover in a view to be listed there.
    pub min_visible_fraction: f64,
    /// Miss probability of any object.
    pub miss_base: f64,
    /// Added miss probability of a small object (under `small_fraction` of the image in every view).
    pub miss_small: f64,
    /// "Small": share of the image.
    pub small_fraction: f64,
    /// Fewest pixels of the image *as sent* an object must cover in a view to be listed there: a
    /// model sees the pixels it is sent, so a downscaled image loses small objects.
    pub min_sent_px: f64,
    /// "Small" also below this many pixels of the image as sent (0.4% of a 640 x 480 image, so that at
    /// that size it is the `small_fraction` rule).
    pub small_sent_px: f64,
    /// Added miss probability of a far object (3 m, full at 6 m).
    pub miss_far: f64,
    /// Added miss probability of a mostly hidden object.
    pub miss_occluded: f64,
    /// Added miss probability of an object cut by the border in every view.
    pub miss_border: f64,
    /// Probability of dropping one view of a listed object.
    pub view_drop: f64,
    /// Probability that a chunk holds a hallucinated object.
    pub hallucination: f64,
    /// Probability of a synonym instead of the canonical label.
    pub synonym: f64,
    /// Probability of a confusion with a similar class.
    pub confusion: f64,
    /// Smallest outward push of a box edge, share of the box size.
    pub box_push_min: f64,
    /// Largest outward push.
    pub box_push_max: f64,
    /// Standard deviation of the edge jitter, share of the box size.
    pub box_jitter: f64,
    /// Share of true relations that are stated (at noise 0 all are).
    pub relation_drop: f64,
    /// Probability that a stated relation is wrong.
    pub wrong_relation: f64,
    /// Probability of a wrong room type.
    pub wrong_room: f64,
    /// Probability that an object is split into two ids in a chunk.
    pub split: f64,
    /// Probability that a first answer is truncated.
    pub malformed: f64,
}

impl Default for SimProfile {
    fn default() -> Self {
        Self {
            noise: 1.0,
            seed: 0,
            min_visible_fraction: 0.0008,
            miss_base: 0.02,
            miss_small: 0.25,
            small_fraction: 0.004,
            min_sent_px: 64.0,
            small_sent_px: 0.004 * 640.0 * 480.0,
            miss_far: 0.12,
            miss_occluded: 0.12,
            miss_border: 0.08,
            view_drop: 0.1,
            hallucination: 0.12,
            synonym: 0.5,
            confusion: 0.03,
            box_push_min: 0.05,
            box_push_max: 0.2,
            box_jitter: 0.03,
            relation_drop: 0.3,
            wrong_relation: 0.05,
            wrong_room: 0.03,
            split: 0.03,
            malformed: 0.02,
        }
    }
}

impl SimProfile {
    /// The default profile at `noise` with `seed`.
    #[must_use]
    pub fn with_noise(noise: f64, seed: u64) -> Self {
        Self { noise, seed, ..Self::default() }
    }

    /// Checks the knob.
    ///
    /// # Errors
    /// [`SynthError::Config`] for a negative or non-finite noise.
    pub fn validate(&self) -> Result<()> {
        if !(self.noise.is_finite() && self.noise >= 0.0 && self.noise <= 20.0) {
            return Err(SynthError::Config(format!("sim noise must be 0 to 20, not {}", self.noise)));
        }
        Ok(())
    }

    fn p(&self, base: f64) -> f64 {
        (base * self.noise).clamp(0.0, 0.95)
    }
}

/// What the simulator did over a run: the sim's own chunk-level precision, for reference.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SimReport {
    /// `zing3d-sim-report`.
    pub format: String,
    /// Noise knob.
    pub noise: f64,
    /// Seed.
    pub seed: u64,
    /// Chunks answered.
    pub chunks: usize,
    /// Objects listed over all chunks.
    pub chunk_objects: usize,
    /// Of those, real objects with a correct label (a name of the truth object).
    pub chunk_objects_correct: usize,
    /// `chunk_objects_correct / chunk_objects`.
    pub chunk_precision: f64,
    /// (chunk, truth object) pairs visible but not listed.
    pub missed: usize,
    /// Visible (chunk, truth object) pairs.
    pub visible: usize,
    /// Hallucinated objects.
    pub hallucinated: usize,
    /// Label confusions.
    pub confusions: usize,
    /// Objects split into two ids.
    pub splits: usize,
    /// Truncated answers.
    pub malformed: usize,
    /// Relations stated, and how many of them were made wrong.
    pub relations: usize,
    /// Wrong relations stated.
    pub wrong_relations: usize,
}

#[derive(Debug, Clone, Default)]
struct ChunkStats {
    objects: usize,
    correct: usize,
    missed: usize,
    visible: usize,
    hallucinated: usize,
    confusions: usize,
    splits: usize,
    malformed: usize,
    relations: usize,
    wrong_relations: usize,
}

/// One object's appearance in one view.
#[derive(Debug, Clone, Copy)]
struct ViewStat {
    pixels: usize,
    /// Tight box of the visible pixels: x0, y0, x1, y1 (exclusive ends).
    bbox: [f64; 4],
    border: bool,
}

/// The simulated VLM over a synthetic dataset.
#[derive(Debug)]
pub struct SimVlm {
    truth: SceneTruth,
    frames: HashMap<String, FrameEntry>,
    intrinsics: PinholeIntrinsics,
    profile: SimProfile,
    model: String,
    stats: Mutex<BTreeMap<usize, ChunkStats>>,
}

impl SimVlm {
    /// The simulator over the synthetic dataset in `dir` (its `truth.json` and instance images).
    ///
    /// # Errors
    /// [`SynthError::NotSynthetic`] when `truth.json` or the instance images are missing; dataset and
    /// truth errors otherwise.
    pub fn open(dir: &Path, profile: SimProfile) -> Result<Self> {
        profile.validate()?;
        let truth = load_truth(dir)?;
        let dataset = zing3d_datasets::open(dir, &ReadOptions::default())?;
        let mut frames = HashMap::new();
        for e in dataset.entries() {
            if e.instance_path.is_none() {
                return Err(SynthError::NotSynthetic(format!("frame {} has no instance image", e.name)));
            }
            frames.insert(e.name.clone(), e.clone());
        }
        Ok(Self {
            truth,
            frames,
            intrinsics: *dataset.intrinsics(),
            model: format!("sim-noise-{}-seed-{}", profile.noise, profile.seed),
            profile,
            stats: Mutex::new(BTreeMap::new()),
        })
    }

    /// The profile.
    #[must_use]
    pub fn profile(&self) -> &SimProfile {
        &self.profile
    }

    /// The report so far.
    #[must_use]
    pub fn report(&self) -> SimReport {
        let stats = self.stats.lock().map(|s| s.clone()).unwrap_or_default();
        let mut r = SimReport {
            format: "zing3d-sim-report".into(),
            noise: self.profile.noise,
            seed: self.profile.seed,
            chunks: stats.len(),
            ..SimReport::default()
        };
        for s in stats.values() {
            r.chunk_objects += s.objects;
            r.chunk_objects_correct += s.correct;
            r.missed += s.missed;
            r.visible += s.visible;
            r.hallucinated += s.hallucinated;
            r.confusions += s.confusions;
            r.splits += s.splits;
            r.malformed += s.malformed;
            r.relations += s.relations;
            r.wrong_relations += s.wrong_relations;
        }
        r.chunk_precision =
            if r.chunk_objects > 0 { r.chunk_objects_correct as f64 / r.chunk_objects as f64 } else { 1.0 };
        r
    }

    /// Answers a chunk of named frames: the JSON text, and whether it was truncated.
    ///
    /// # Errors
    /// Unknown frame names or unreadable instance images.
    pub fn answer(&self, chunk_index: usize, frame_names: &[String], attempt: u64) -> Result<String> {
        self.answer_sent(chunk_index, frame_names, attempt, None, false)
    }

    /// [`Self::answer`] for images sent at `sent` = (width, height) pixels (`None`: at their own size),
    /// written as the compact prompt asks when `compact` (descriptions cut to their first words, an
    /// object's room type left empty where it is the chunk's, no frame list, no indentation). The
    /// objects, boxes and relations do not depend on `compact`.
    ///
    /// # Errors
    /// As [`Self::answer`].
    pub fn answer_sent(
        &self,
        chunk_index: usize,
        frame_names: &[String],
        attempt: u64,
        sent: Option<(u32, u32)>,
        compact: bool,
    ) -> Result<String> {
        let prof = &self.profile;
        let mut rng = Rng::derive(prof.seed, "sim-chunk", chunk_index as u64 * 16 + attempt);
        let (w, h) = (f64::from(self.intrinsics.width), f64::from(self.intrinsics.height));
        let min_px = (prof.min_visible_fraction * w * h).max(25.0) as usize;
        // Pixels of the image as sent per pixel of the frame.
        let sent_scale = sent.map_or(1.0, |(sw, sh)| (f64::from(sw) * f64::from(sh) / (w * h)).min(1.0));
        // Per truth object: its views (frame index, stat) and best visible ratio / distance.
        let mut views: BTreeMap<u32, Vec<(usize, ViewStat)>> = BTreeMap::new();
        let mut poses: Vec<Pose> = Vec::new();
        for (fi, name) in frame_names.iter().enumerate() {
            let entry = self.frames.get(name).ok_or_else(|| {
                SynthError::NotSynthetic(format!("frame {name:?} is not in the synthetic dataset"))
            })?;
            let pose = entry.pose.clone().map_err(SynthError::NotSynthetic)?;
            poses.push(pose);
            let path = entry.instance_path.as_ref().ok_or_else(|| SynthError::NotSynthetic(name.clone()))?;
            let (iw, ih) = (self.intrinsics.width, self.intrinsics.height);
            let ids = zing3d_datasets::load_instances(path, iw, ih, entry.source_index)?;
            let mut acc: HashMap<u32, (usize, [u32; 4])> = HashMap::new();
            for (px, &id) in ids.iter().enumerate() {
                if id == 0 {
                    continue;
                }
                let (x, y) = ((px as u32) % iw, (px as u32) / iw);
                let e = acc.entry(id).or_insert((0, [x, y, x, y]));
                e.0 += 1;
                e.1 = [e.1[0].min(x), e.1[1].min(y), e.1[2].max(x), e.1[3].max(y)];
            }
            for (id, (n, b)) in acc {
                if n < min_px || (n as f64) * sent_scale < prof.min_sent_px {
                    continue;
                }
                let border = b[0] == 0 || b[1] == 0 || b[2] + 1 >= iw || b[3] + 1 >= ih;
                let bbox = [f64::from(b[0]), f64::from(b[1]), f64::from(b[2] + 1), f64::from(b[3] + 1)];
                views.entry(id).or_default().push((fi, ViewStat { pixels: n, bbox, border }));
            }
        }
        let mut stats = ChunkStats::default();
        let chunk_room = self.chunk_room(&poses);
        let mut objects: Vec<Object2d> = Vec::new();
        // Truth id -> answer id (first part, for relations).
        let mut listed: BTreeMap<u32, u32> = BTreeMap::new();
        let mut next_id = 1u32;
        for (&tid, vs) in &mut views {
            let Some(t) = self.truth.object(tid) else { continue };
            stats.visible += 1;
            vs.sort_by_key(|v| v.0);
            let best_frac = vs.iter().map(|v| v.1.pixels as f64 / (w * h)).fold(0.0, f64::max);
            let dist = vs
                .iter()
                .map(|v| {
                    let p = poses[v.0].translation.vector;
                    let c = t.centroid;
                    ((p.x - c[0]).powi(2) + (p.y - c[1]).powi(2) + (p.z - c[2]).powi(2)).sqrt()
                })
                .fold(f64::INFINITY, f64::min);
            let hidden = vs
                .iter()
                .map(|v| {
                    let area = self.projected_area(t, &poses[v.0]);
                    if area > 0.0 { (v.1.pixels as f64 / area).min(1.0) } else { 1.0 }
                })
                .fold(0.0, f64::max);
            let small = (1.0 - best_frac / prof.small_fraction)
                .max(1.0 - best_frac * w * h * sent_scale / prof.small_sent_px)
                .clamp(0.0, 1.0);
            let far = ((dist - 3.0) / 3.0).clamp(0.0, 1.0);
            let occluded = (1.0 - hidden / 0.5).clamp(0.0, 1.0);
            let border = if vs.iter().all(|v| v.1.border) { 1.0 } else { 0.0 };
            let p_miss = prof.p(prof.miss_base
                + prof.miss_small * small
                + prof.miss_far * far
                + prof.miss_occluded * occluded
                + prof.miss_border * border);
            if rng.chance(p_miss) {
                stats.missed += 1;
                continue;
            }
            let mut kept: Vec<(usize, ViewStat)> = vs.clone();
            if kept.len() > 1 {
                let before = kept.clone();
                kept.retain(|_| !rng.chance(prof.p(prof.view_drop)));
                if kept.is_empty() {
                    kept.push(before[rng.below(before.len())]);
                }
            }
            let (label, confused) = self.label_for(t, &mut rng);
            if confused {
                stats.confusions += 1;
            }
            let room = if rng.chance(prof.p(prof.wrong_room)) {
                self.other_room_type(&self.room_type_of(t), &mut rng)
            } else {
                self.room_type_of(t)
            };
            let description = describe(t, &label, &room, &mut rng);
            let category = t.category.clone();
            let boxes_for = |rng: &mut Rng, part: &[(usize, ViewStat)]| -> Vec<FrameBox> {
                part.iter()
                    .map(|(fi, v)| FrameBox { frame: *fi, box_2d: self.noisy_box(&v.bbox, rng), mask: None })
                    .collect()
            };
            let split = kept.len() >= 2 && rng.chance(prof.p(prof.split));
            let parts: Vec<Vec<(usize, ViewStat)>> = if split {
                stats.splits += 1;
                let mid = kept.len() / 2;
                vec![kept[..mid].to_vec(), kept[mid..].to_vec()]
            } else {
                vec![kept]
            };
            for (k, part) in parts.iter().enumerate() {
                let id = next_id;
                next_id += 1;
                if k == 0 {
                    listed.insert(tid, id);
                }
                objects.push(Object2d {
                    id,
                    label: label.clone(),
                    description: description.clone(),
                    category: category.clone(),
                    room_type: room.clone(),
                    boxes: boxes_for(&mut rng, part),
                });
                stats.objects += 1;
                if !confused {
                    stats.correct += 1;
                }
            }
        }
        // Hallucinations: an object that is not there.
        if !frame_names.is_empty() && rng.chance(prof.p(prof.hallucination)) {
            const PHANTOMS: [(&str, &str); 8] = [
                ("cardboard box", "container"),
                ("backpack", "other"),
                ("cushion", "textile"),
                ("water bottle", "container"),
                ("phone", "electronics"),
                ("basket", "container"),
                ("speaker", "electronics"),
                ("stool", "furniture"),
            ];
            let (label, category) = *rng.pick(&PHANTOMS);
            let n = 1 + rng.below(3.min(frame_names.len()));
            let start = rng.below(frame_names.len() - n + 1);
            let (bw, bh) = (rng.range(0.05, 0.15) * w, rng.range(0.05, 0.15) * h);
            let (x0, y0) = (rng.range(0.0, w - bw), rng.range(0.2 * h, h - bh));
            let boxes = (start..start + n)
                .map(|fi| {
                    let dx = (fi - start) as f64 * rng.range(-0.03, 0.03) * w;
                    FrameBox {
                        frame: fi,
                        box_2d: self.noisy_box(&[x0 + dx, y0, x0 + dx + bw, y0 + bh], &mut rng),
                        mask: None,
                    }
                })
                .collect();
            objects.push(Object2d {
                id: next_id,
                label: label.into(),
                description: format!("a {label}"),
                category: category.into(),
                room_type: chunk_room.clone(),
                boxes,
            });
            stats.objects += 1;
            stats.hallucinated += 1;
        }
        let relations = self.relations(&listed, &objects, &mut rng, &mut stats);
        let room_type = if rng.chance(prof.p(prof.wrong_room)) {
            self.other_room_type(&chunk_room, &mut rng)
        } else {
            chunk_room
        };
        let mut graph = SceneGraph2d { frames: frame_names.to_vec(), room_type, objects, relations };
        let text = if compact {
            graph.frames.clear();
            for o in &mut graph.objects {
                if o.room_type == graph.room_type {
                    o.room_type.clear();
                }
                o.description = o.description.split_whitespace().take(8).collect::<Vec<_>>().join(" ");
            }
            serde_json::to_string(&graph)
        } else {
            serde_json::to_string_pretty(&graph)
        };
        let mut text =
            text.map_err(|e| SynthError::Serialize { what: "sim answer", message: e.to_string() })?;
        if attempt == 0 && rng.chance(prof.p(prof.malformed)) {
            stats.malformed += 1;
            let cut = (text.len() as f64 * rng.range(0.3, 0.9)) as usize;
            let cut = (0..=cut).rev().find(|&i| text.is_char_boundary(i)).unwrap_or(0);
            text.truncate(cut);
        }
        if let Ok(mut s) = self.stats.lock() {
            // The last attempt of a chunk is the one that counts.
            s.insert(chunk_index, stats);
        }
        Ok(text)
    }

    fn room_type_of(&self, t: &TruthObject) -> String {
        self.truth.room(t.room).map_or_else(|| "unknown".into(), |r| r.room_type.clone())
    }

    fn other_room_type(&self, not: &str, rng: &mut Rng) -> String {
        let others: Vec<&str> = RoomType::ALL.iter().map(|r| r.name()).filter(|n| *n != not).collect();
        (*rng.pick(&others)).to_string()
    }

    /// The room most of the chunk's cameras stand in.
    fn chunk_room(&self, poses: &[Pose]) -> String {
        let mut votes: BTreeMap<u32, usize> = BTreeMap::new();
        for p in poses {
            let t = p.translation.vector;
            if let Some(r) = self.truth.rooms.iter().find(|r| {
                t.x >= r.extent_min[0]
                    && t.x <= r.extent_max[0]
                    && t.y >= r.extent_min[1]
                    && t.y <= r.extent_max[1]
                    && t.z >= r.extent_min[2]
                    && t.z <= r.extent_max[2]
            }) {
                *votes.entry(r.id).or_default() += 1;
            }
        }
        votes
            .into_iter()
            .max_by_key(|&(id, n)| (n, std::cmp::Reverse(id)))
            .and_then(|(id, _)| self.truth.room(id))
            .map_or_else(|| "hallway".into(), |r| r.room_type.clone())
    }

    /// A name for a truth object: canonical or a synonym, maybe with its colour; or a confusion.
    fn label_for(&self, t: &TruthObject, rng: &mut Rng) -> (String, bool) {
        let prof = &self.profile;
        let confusable = crate::models::confusable_of(&t.label);
        if !confusable.is_empty() && rng.chance(prof.p(prof.confusion)) {
            return ((*rng.pick(confusable)).to_string(), true);
        }
        let base = if !t.synonyms.is_empty() && rng.chance(prof.p(prof.synonym)) {
            rng.pick(&t.synonyms).clone()
        } else {
            t.label.clone()
        };
        if rng.chance(prof.p(0.33)) && !t.colour.is_empty() && t.colour != "multicoloured" {
            (format!("{} {base}", t.colour), false)
        } else {
            (base, false)
        }
    }

    /// Area (pixels, clipped to the image) of the truth box projected into a view; 0 when behind.
    fn projected_area(&self, t: &TruthObject, world_from_camera: &Pose) -> f64 {
        let k = &self.intrinsics;
        let camera_from_world = world_from_camera.inverse();
        let (mut x0, mut y0, mut x1, mut y1) =
            (f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY);
        for i in 0..8 {
            let c = zing3d_geometry::nalgebra::Point3::new(
                if i & 1 == 1 { t.aabb_max[0] } else { t.aabb_min[0] },
                if i & 2 == 2 { t.aabb_max[1] } else { t.aabb_min[1] },
                if i & 4 == 4 { t.aabb_max[2] } else { t.aabb_min[2] },
            );
            let p = camera_from_world * c;
            if p.z <= 0.05 {
                return 0.0;
            }
            let (u, v) = (k.fx * p.x / p.z + k.cx, k.fy * p.y / p.z + k.cy);
            x0 = x0.min(u);
            y0 = y0.min(v);
            x1 = x1.max(u);
            y1 = y1.max(v);
        }
        let (w, h) = (f64::from(k.width), f64::from(k.height));
        ((x1.min(w) - x0.max(0.0)).max(0.0)) * ((y1.min(h) - y0.max(0.0)).max(0.0))
    }

    /// A tight pixel box made loose: edges pushed out and jittered, clipped; Gemini's
    /// `[ymin, xmin, ymax, xmax]` on 0..1000.
    fn noisy_box(&self, b: &[f64; 4], rng: &mut Rng) -> [f64; 4] {
        let prof = &self.profile;
        let (w, h) = (f64::from(self.intrinsics.width), f64::from(self.intrinsics.height));
        let (bw, bh) = (b[2] - b[0], b[3] - b[1]);
        let mut edge = |size: f64| {
            let push = rng.range(prof.box_push_min, prof.box_push_max) * prof.noise;
            (push + prof.box_jitter * prof.noise * rng.normal()) * size
        };
        let x0 = (b[0] - edge(bw)).clamp(0.0, w);
        let y0 = (b[1] - edge(bh)).clamp(0.0, h);
        let x1 = (b[2] + edge(bw)).clamp(0.0, w);
        let y1 = (b[3] + edge(bh)).clamp(0.0, h);
        let (x0, x1) = (x0.min(x1 - 1.0).max(0.0), x1.max(x0 + 1.0).min(w));
        let (y0, y1) = (y0.min(y1 - 1.0).max(0.0), y1.max(y0 + 1.0).min(h));
        [
            (y0 / h * 1000.0).round(),
            (x0 / w * 1000.0).round(),
            (y1 / h * 1000.0).round(),
            (x1 / w * 1000.0).round(),
        ]
    }

    /// True relations between listed objects (a share of them), some made wrong.
    fn relations(
        &self,
        listed: &BTreeMap<u32, u32>,
        objects: &[Object2d],
        rng: &mut Rng,
        stats: &mut ChunkStats,
    ) -> Vec<Relation2d> {
        let prof = &self.profile;
        let mut out = Vec::new();
        for r in &self.truth.relations {
            let (Some(&s), Some(&o)) = (listed.get(&r.subject), listed.get(&r.object)) else { continue };
            if rng.chance(prof.p(prof.relation_drop)) {
                continue;
            }
            stats.relations += 1;
            if rng.chance(prof.p(prof.wrong_relation)) && objects.len() >= 2 {
                stats.wrong_relations += 1;
                // A wrong statement: the converse of support, or two unrelated objects said to touch.
                if PredicateKind::of(&r.predicate) == PredicateKind::OnTopOf {
                    out.push(Relation2d { subject: o, predicate: stated(PredicateKind::OnTopOf), object: s });
                } else {
                    let a = objects[rng.below(objects.len())].id;
                    let b = objects[rng.below(objects.len())].id;
                    let related = |x: u32, y: u32| {
                        self.truth.relations.iter().any(|t| {
                            let (ts, to) = (listed.get(&t.subject), listed.get(&t.object));
                            (ts == Some(&x) && to == Some(&y)) || (ts == Some(&y) && to == Some(&x))
                        })
                    };
                    if a != b && !related(a, b) {
                        out.push(Relation2d {
                            subject: a,
                            predicate: stated(PredicateKind::OnTopOf),
                            object: b,
                        });
                    } else {
                        out.push(Relation2d {
                            subject: o,
                            predicate: stated(PredicateKind::Inside),
                            object: s,
                        });
                    }
                }
            } else {
                out.push(Relation2d { subject: s, predicate: r.predicate.clone(), object: o });
            }
        }
        out
    }
}

/// A one-sentence description that varies between chunks.
fn describe(t: &TruthObject, label: &str, room: &str, rng: &mut Rng) -> String {
    let colour = if t.colour == "multicoloured" { "colourful" } else { t.colour.as_str() };
    let base = label.strip_prefix(&format!("{} ", t.colour)).unwrap_or(label);
    match rng.below(4) {
        0 => format!("a {colour} {base}"),
        1 => format!("{colour} {base} in the {room}"),
        2 => format!("a {base}, {colour}"),
        _ => format!("{colour} {base}, partly visible"),
    }
}

impl VlmBackend for SimVlm {
    fn name(&self) -> &str {
        "sim"
    }

    fn model(&self) -> &str {
        &self.model
    }

    fn box_convention(&self) -> BoxConvention {
        BoxConvention::GeminiYxyx1000
    }

    fn settings_key(&self) -> String {
        format!("noise={};seed={}", self.profile.noise, self.profile.seed)
    }

    fn wants_images(&self) -> bool {
        false
    }

    fn cacheable(&self) -> bool {
        false
    }

    fn call<'a>(&'a self, call: &'a VlmCall) -> BoxFuture<'a, zing3d_vlm::Result<VlmReply>> {
        let attempt = u64::from(call.feedback.is_some());
        let result = self
            .answer_sent(
                call.chunk_index,
                &call.frame_names,
                attempt,
                call.image_sizes.first().map(|s| (s.sent_width_px, s.sent_height_px)),
                call.prompt.contains(zing3d_vlm::COMPACT_ANSWER_RULE),
            )
            .map(|text| VlmReply {
                // A simulator has no tokenizer: the runner estimates every count, as for a server that
                // reports none, from the images and text the call carries.
                tokens: TokenUsage::default(),
                text,
                http_requests: 0,
                request_bytes: 0,
            })
            .map_err(|e| zing3d_vlm::Error::Config(format!("sim: {e}")));
        Box::pin(std::future::ready(result))
    }
}

/// The truth of a synthetic dataset folder, for the simulators.
///
/// # Errors
/// [`SynthError::NotSynthetic`] without `truth.json`; its load errors.
pub(crate) fn load_truth(dir: &Path) -> Result<SceneTruth> {
    let path = dir.join(crate::TRUTH_FILE);
    if !path.is_file() {
        return Err(SynthError::NotSynthetic(format!(
            "{} has no {} (the sim backend answers only synthetic datasets made by `zing3d synth`)",
            dir.display(),
            crate::TRUTH_FILE
        )));
    }
    Ok(SceneTruth::load(&path)?)
}

/// Writes the simulator's answers for every chunk of a synthetic dataset in the reviewer format
/// (`chunk_NN.json` and `inventory.json`), so `replay:` and the inventory evaluation run on synthetic
/// scenes. Malformed answers are not written (the profile's `malformed` is ignored here).
///
/// # Errors
/// As [`SimVlm::open`] and [`SimVlm::answer`]; IO errors naming the file.
pub fn write_reference_answers(
    dataset_dir: &Path,
    chunk_size: usize,
    profile: SimProfile,
    out_dir: &Path,
) -> Result<PathBuf> {
    if chunk_size == 0 {
        return Err(SynthError::Config("the answers' chunk size must be at least 1 frame".into()));
    }
    let sim = SimVlm::open(dataset_dir, SimProfile { malformed: 0.0, ..profile })?;
    let dataset = zing3d_datasets::open(dataset_dir, &ReadOptions::default())?;
    std::fs::create_dir_all(out_dir).map_err(|e| SynthError::io("create", out_dir, e))?;
    let names: Vec<String> = dataset.entries().iter().map(|e| e.name.clone()).collect();
    let mut members: BTreeMap<String, (String, Vec<[u32; 2]>)> = BTreeMap::new();
    for (ci, chunk) in names.chunks(chunk_size).enumerate() {
        let text = sim.answer(ci, chunk, 0)?;
        let graph: SceneGraph2d = serde_json::from_str(&text)
            .map_err(|e| SynthError::Serialize { what: "sim answer", message: e.to_string() })?;
        let path = out_dir.join(format!("chunk_{ci:02}.json"));
        zing3d_io::write_atomic(&path, text.as_bytes()).map_err(|e| SynthError::io("write", &path, e))?;
        // Identity of each listed object: the truth object most of its box centres fall on.
        for o in &graph.objects {
            let gid = sim.identify(chunk, o).map_or_else(|| format!("H{ci}_{}", o.id), |t| format!("G{t}"));
            let label = sim
                .truth
                .object(gid.trim_start_matches('G').parse().unwrap_or(0))
                .map_or_else(|| o.label.clone(), |t| t.label.clone());
            members.entry(gid).or_insert_with(|| (label, Vec::new())).1.push([ci as u32, o.id]);
        }
    }
    let inventory = serde_json::json!({
        "objects": members.into_iter().map(|(gid, (label, m))| serde_json::json!({"gid": gid, "label": label, "members": m})).collect::<Vec<_>>()
    });
    let path = out_dir.join("inventory.json");
    let text = serde_json::to_string_pretty(&inventory)
        .map_err(|e| SynthError::Serialize { what: "inventory", message: e.to_string() })?;
    zing3d_io::write_atomic(&path, text.as_bytes()).map_err(|e| SynthError::io("write", &path, e))?;
    Ok(out_dir.to_path_buf())
}

impl SimVlm {
    /// The truth object a listed object shows: the instance id under most of its box centres.
    fn identify(&self, chunk: &[String], o: &Object2d) -> Option<u32> {
        let mut votes: BTreeMap<u32, usize> = BTreeMap::new();
        for b in &o.boxes {
            let entry = self.frames.get(chunk.get(b.frame)?)?;
            let (w, h) = (self.intrinsics.width, self.intrinsics.height);
            let ids =
                zing3d_datasets::load_instances(entry.instance_path.as_ref()?, w, h, entry.source_index)
                    .ok()?;
            // Box in Gemini convention -> pixel window; count ids inside it.
            let [y0, x0, y1, x1] = b.box_2d;
            let (px0, px1) = ((x0 / 1000.0 * f64::from(w)) as u32, (x1 / 1000.0 * f64::from(w)) as u32);
            let (py0, py1) = ((y0 / 1000.0 * f64::from(h)) as u32, (y1 / 1000.0 * f64::from(h)) as u32);
            let mut counts: BTreeMap<u32, usize> = BTreeMap::new();
            for y in py0..py1.min(h) {
                for x in px0..px1.min(w) {
                    let id = ids[(y * w + x) as usize];
                    if id != 0 {
                        *counts.entry(id).or_default() += 1;
                    }
                }
            }
            // The listed object is the truth object whose names fit its label best among those inside.
            let best = counts
                .iter()
                .max_by_key(|&(id, n)| {
                    let fits = self.truth.object(*id).is_some_and(|t| {
                        t.names().any(|name| o.label.ends_with(name))
                            || crate::models::confusable_of(&t.label).iter().any(|c| o.label == *c)
                    });
                    (fits, *n)
                })
                .map(|(&id, _)| id);
            if let Some(id) = best {
                *votes.entry(id).or_default() += 1;
            }
        }
        let phantom = o.description == format!("a {}", o.label);
        if phantom {
            return None;
        }
        votes.into_iter().max_by_key(|&(id, n)| (n, std::cmp::Reverse(id))).map(|(id, _)| id)
    }
}
