//! Box agreement: do graph centroids project into the reviewer's 2D boxes?

use std::collections::{BTreeMap, HashMap};
use std::fmt;

use nalgebra::Point2;
use serde::{Deserialize, Serialize};
use zing3d_datasets::Dataset;
use zing3d_geometry::{PinholeIntrinsics, Pose};
use zing3d_graph::{ChunkSource, ObjectId, SceneGraph};
use zing3d_scene2d::{BoxConvention, BoxOutcome, ImageSizes, PixelBox, SceneGraph2d, pixel_box_from_model};

use crate::inventory::Inventory;

/// Grow fraction used by the acceptance test: boxes grow by 10% of the image size on every side.
pub const DEFAULT_GROW_FRACTION: f64 = 0.10;

/// What testing one reviewer box gave.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BoxTestOutcome {
    /// The centroid projects inside the grown box.
    Hit,
    /// The centroid projects outside the grown box.
    Miss,
    /// The centroid is behind (or on) the camera plane: counted as a miss.
    BehindCamera,
    /// Not tested: no graph object holds the member.
    NoGraphObject,
    /// Not tested: the box's frame index is outside the chunk's frame list, or the camera lookup
    /// knows no such frame.
    NoCamera,
    /// Not tested: the box is unusable (non-finite, inverted, empty or outside the image).
    BadBox,
    /// Not tested: the member's chunk or object is not among the chunks given.
    NoChunkObject,
}

impl BoxTestOutcome {
    /// Whether the box counts as tested (hit, miss or behind the camera).
    pub fn is_tested(&self) -> bool {
        matches!(self, BoxTestOutcome::Hit | BoxTestOutcome::Miss | BoxTestOutcome::BehindCamera)
    }
}

/// One reviewer box of one member, tested (or not) against its graph object's centroid.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BoxTest {
    /// The chunk object the box belongs to.
    pub member: ChunkSource,
    /// Frame name (empty when the frame index is out of range).
    pub frame: String,
    /// The graph object holding the member, if any.
    pub object: Option<ObjectId>,
    /// The reviewer box in pixels of the frame (continuous coordinates, clipped to the image).
    pub box_px: Option<PixelBox>,
    /// The projected centroid in continuous pixel coordinates (`x = 0` is the left edge of the image).
    pub centroid_px: Option<[f64; 2]>,
    /// The outcome.
    pub outcome: BoxTestOutcome,
}

/// Box agreement of one ground-truth object.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GidAgreement {
    /// The ground-truth id.
    pub gid: String,
    /// The reviewer's label.
    pub label: String,
    /// Boxes tested (hits, misses and centroids behind the camera).
    pub boxes_tested: usize,
    /// Boxes whose grown area holds the projected centroid.
    pub hits: usize,
    /// `hits / boxes_tested`; `None` when no box was tested.
    pub fraction: Option<f64>,
    /// Every box considered, tested or not, in member then box order.
    pub tests: Vec<BoxTest>,
}

impl GidAgreement {
    /// Number of boxes with this outcome.
    pub fn count(&self, outcome: BoxTestOutcome) -> usize {
        self.tests.iter().filter(|t| t.outcome == outcome).count()
    }
}

impl fmt::Display for GidAgreement {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let fraction = self.fraction.map_or_else(|| "-".to_owned(), |x| format!("{x:.3}"));
        write!(
            f,
            "{:<6} {:<28} tested {:>3}  hits {:>3}  fraction {}  behind {}  untested {}",
            self.gid,
            self.label,
            self.boxes_tested,
            self.hits,
            fraction,
            self.count(BoxTestOutcome::BehindCamera),
            self.tests.len() - self.boxes_tested
        )
    }
}

/// A reviewer box grown by `grow_fraction` of the image width (x) and height (y) on every side.
pub fn grown_box(b: &PixelBox, intrinsics: &PinholeIntrinsics, grow_fraction: f64) -> PixelBox {
    let gx = grow_fraction * f64::from(intrinsics.width);
    let gy = grow_fraction * f64::from(intrinsics.height);
    PixelBox { x_min: b.x_min - gx, y_min: b.y_min - gy, x_max: b.x_max + gx, y_max: b.y_max + gy }
}

/// For each ground-truth object and each reviewer box of each of its members, projects the centroid of
/// the graph object holding that member into the box's frame and tests whether it falls inside the box
/// grown by `grow_fraction` x image width (x) / height (y) on every side.
///
/// Boxes are in Gemini's convention (`[ymin, xmin, ymax, xmax]` on 0..1000 of the image, see
/// [`BoxConvention::GeminiYxyx1000`]), converted with the image size of the frame's intrinsics. A
/// centroid `p_world` is projected as `p_camera = world_from_camera^-1 * p_world`, then
/// [`PinholeIntrinsics::project`] (pixel-centre coordinates), plus half a pixel to land in the box's
/// continuous coordinates. A centroid behind the camera counts as a miss; boxes that cannot be tested
/// (see [`BoxTestOutcome`]) are listed but not counted. When several graph objects hold the same member
/// (a malformed graph), the one with the smallest id is used.
///
/// `chunks` pairs each chunk index with its 2D scene graph; `cameras` maps a frame name to the frame's
/// intrinsics and `world_from_camera` pose (see [`cameras_from_dataset`]).
pub fn centroid_box_agreement(
    graph: &SceneGraph,
    inventory: &Inventory,
    chunks: &[(usize, SceneGraph2d)],
    cameras: &dyn Fn(&str) -> Option<(PinholeIntrinsics, Pose)>,
    grow_fraction: f64,
) -> Vec<GidAgreement> {
    let mut holder: BTreeMap<ChunkSource, ObjectId> = BTreeMap::new();
    for (id, node) in graph.objects() {
        for &s in &node.sources {
            holder.entry(s).or_insert(id);
        }
    }
    let chunk_of: BTreeMap<usize, &SceneGraph2d> = chunks.iter().map(|(i, c)| (*i, c)).collect();

    let mut out = Vec::with_capacity(inventory.num_objects());
    for entry in inventory.objects() {
        let mut tests = Vec::new();
        for &member in &entry.members {
            let chunk = usize::try_from(member.chunk).ok().and_then(|i| chunk_of.get(&i));
            let Some((chunk, object2d)) =
                chunk.and_then(|c| c.objects.iter().find(|o| o.id == member.chunk_object).map(|o| (c, o)))
            else {
                tests.push(BoxTest {
                    member,
                    frame: String::new(),
                    object: holder.get(&member).copied(),
                    box_px: None,
                    centroid_px: None,
                    outcome: BoxTestOutcome::NoChunkObject,
                });
                continue;
            };
            for frame_box in &object2d.boxes {
                let object = holder.get(&member).copied();
                let frame = chunk.frames.get(frame_box.frame).cloned();
                let mut test = BoxTest {
                    member,
                    frame: frame.clone().unwrap_or_default(),
                    object,
                    box_px: None,
                    centroid_px: None,
                    outcome: BoxTestOutcome::NoGraphObject,
                };
                let node = object.and_then(|id| graph.object(id));
                test.outcome = match (node, frame.as_deref().and_then(cameras)) {
                    (None, _) => BoxTestOutcome::NoGraphObject,
                    (Some(_), None) => BoxTestOutcome::NoCamera,
                    (Some(node), Some((intrinsics, world_from_camera))) => {
                        let sizes = ImageSizes::unscaled(intrinsics.width, intrinsics.height);
                        match pixel_box_from_model(frame_box.box_2d, BoxConvention::GeminiYxyx1000, sizes) {
                            BoxOutcome::Dropped(_) => BoxTestOutcome::BadBox,
                            BoxOutcome::Inside(b) | BoxOutcome::Clipped(b) => {
                                test.box_px = Some(b);
                                let p_camera = world_from_camera.inverse_transform_point(&node.centroid());
                                match intrinsics.project(&p_camera) {
                                    None => BoxTestOutcome::BehindCamera,
                                    Some(px) => {
                                        let px = Point2::new(px.x + 0.5, px.y + 0.5);
                                        test.centroid_px = Some([px.x, px.y]);
                                        if box_contains(&grown_box(&b, &intrinsics, grow_fraction), &px) {
                                            BoxTestOutcome::Hit
                                        } else {
                                            BoxTestOutcome::Miss
                                        }
                                    }
                                }
                            }
                        }
                    }
                };
                tests.push(test);
            }
        }
        let boxes_tested = tests.iter().filter(|t| t.outcome.is_tested()).count();
        let hits = tests.iter().filter(|t| t.outcome == BoxTestOutcome::Hit).count();
        out.push(GidAgreement {
            gid: entry.gid.clone(),
            label: entry.label.clone(),
            boxes_tested,
            hits,
            fraction: (boxes_tested > 0).then(|| hits as f64 / boxes_tested as f64),
            tests,
        });
    }
    out
}

fn box_contains(b: &PixelBox, p: &Point2<f64>) -> bool {
    p.x >= b.x_min && p.x <= b.x_max && p.y >= b.y_min && p.y <= b.y_max
}

/// A camera lookup by frame name over a dataset's frames: the colour image's intrinsics (the depth
/// image's when the dataset has no separate colour intrinsics; reviewer boxes refer to the colour image)
/// and each frame's `world_from_camera` pose. Frames whose pose failed to load are absent.
pub fn cameras_from_dataset(dataset: &Dataset) -> impl Fn(&str) -> Option<(PinholeIntrinsics, Pose)> + use<> {
    let intrinsics = dataset.color_intrinsics().copied().unwrap_or(*dataset.intrinsics());
    let poses: HashMap<String, Pose> =
        dataset.entries().iter().filter_map(|e| e.pose.as_ref().ok().map(|p| (e.name.clone(), *p))).collect();
    move |name: &str| poses.get(name).map(|p| (intrinsics, *p))
}

#[cfg(test)]
mod tests {
    use nalgebra::{Point3, Translation3, UnitQuaternion, Vector3};
    use zing3d_scene2d::{FrameBox, Object2d};

    use super::*;
    use crate::fixtures::{graph_at, inventory_of};

    /// 100x100 image, f = 100, principal point at the image centre (pixel-centre coordinates).
    fn camera() -> PinholeIntrinsics {
        PinholeIntrinsics::new(100, 100, 100.0, 100.0, 49.5, 49.5).expect("valid intrinsics")
    }

    fn object(id: u32, boxes: &[(usize, [f64; 4])]) -> Object2d {
        Object2d {
            id,
            label: format!("object {id}"),
            description: String::new(),
            category: String::new(),
            room_type: String::new(),
            boxes: boxes.iter().map(|&(frame, box_2d)| FrameBox { frame, box_2d, mask: None }).collect(),
        }
    }

    fn chunk(objects: Vec<Object2d>) -> SceneGraph2d {
        SceneGraph2d {
            frames: vec!["f0".into(), "f1".into()],
            room_type: "room".into(),
            objects,
            relations: Vec::new(),
        }
    }

    /// f0: identity pose. f1: the camera turned 180 degrees about y (looking along -z of the world).
    fn cameras(name: &str) -> Option<(PinholeIntrinsics, Pose)> {
        match name {
            "f0" => Some((camera(), Pose::identity())),
            "f1" => Some((
                camera(),
                Pose::from_parts(
                    Translation3::identity(),
                    UnitQuaternion::from_axis_angle(&Vector3::y_axis(), std::f64::consts::PI),
                ),
            )),
            _ => None,
        }
    }

    #[test]
    fn centroid_in_box_hits_and_growth_rescues_a_near_miss() {
        // (0.2, 0, 2) projects to u = 100 * 0.1 + 49.5 + 0.5 = 60, v = 50 (continuous pixels).
        let g = graph_at(&[("a", &[(0, 1)], Point3::new(0.2, 0.0, 2.0))]);
        let inv = inventory_of(&[("G1", "a", &[(0, 1)])]);
        // Box 1 holds x 55..65 (hit); box 2 holds x 65..80: 5 px short, inside once grown by 10 px.
        let chunks = [(
            0,
            chunk(vec![object(1, &[(0, [400.0, 550.0, 600.0, 650.0]), (0, [400.0, 650.0, 600.0, 800.0])])]),
        )];
        let strict = centroid_box_agreement(&g, &inv, &chunks, &cameras, 0.0);
        assert_eq!((strict[0].boxes_tested, strict[0].hits), (2, 1));
        assert_eq!(strict[0].fraction, Some(0.5));
        let centroid = strict[0].tests[0].centroid_px.expect("projected");
        assert!((centroid[0] - 60.0).abs() < 1e-9 && (centroid[1] - 50.0).abs() < 1e-9, "{centroid:?}");
        let b = strict[0].tests[1].box_px.expect("converted");
        assert_eq!((b.x_min, b.y_min, b.x_max, b.y_max), (65.0, 40.0, 80.0, 60.0));
        let grown = centroid_box_agreement(&g, &inv, &chunks, &cameras, DEFAULT_GROW_FRACTION);
        assert_eq!((grown[0].boxes_tested, grown[0].hits), (2, 2));
        assert_eq!(grown[0].fraction, Some(1.0));
    }

    #[test]
    fn behind_camera_is_a_miss_and_untestable_boxes_are_not_counted() {
        let g = graph_at(&[("a", &[(0, 1)], Point3::new(0.0, 0.0, 2.0))]);
        let inv = inventory_of(&[("G1", "a", &[(0, 1), (0, 2), (3, 1)])]);
        let full = [0.0, 0.0, 1000.0, 1000.0];
        let chunks = [(
            0,
            chunk(vec![
                // f1 looks away from the centroid; frame 5 does not exist; an inverted box.
                object(1, &[(0, full), (1, full), (5, full), (0, [600.0, 600.0, 400.0, 400.0])]),
                // Member (0, 2) is in no graph object.
                object(2, &[(0, full)]),
            ]),
        )];
        let r = centroid_box_agreement(&g, &inv, &chunks, &cameras, 0.1);
        let outcomes: Vec<BoxTestOutcome> = r[0].tests.iter().map(|t| t.outcome).collect();
        use BoxTestOutcome::*;
        assert_eq!(outcomes, [Hit, BehindCamera, NoCamera, BadBox, NoGraphObject, NoChunkObject]);
        assert_eq!((r[0].boxes_tested, r[0].hits), (2, 1));
        assert_eq!(r[0].fraction, Some(0.5));
        assert!(r[0].to_string().contains("behind 1"), "{}", r[0]);
    }

    #[test]
    fn a_gid_with_no_testable_box_has_no_fraction() {
        let g = graph_at(&[]);
        let inv = inventory_of(&[("G1", "a", &[(0, 1)])]);
        let chunks = [(0, chunk(vec![object(1, &[(0, [0.0, 0.0, 1000.0, 1000.0])])]))];
        let r = centroid_box_agreement(&g, &inv, &chunks, &cameras, 0.1);
        assert_eq!((r[0].boxes_tested, r[0].fraction), (0, None));
    }

    #[test]
    fn grown_box_uses_image_width_for_x_and_height_for_y() {
        let k = PinholeIntrinsics::new(640, 480, 525.0, 525.0, 319.5, 239.5).expect("valid");
        let b = grown_box(&PixelBox { x_min: 100.0, y_min: 100.0, x_max: 200.0, y_max: 200.0 }, &k, 0.1);
        assert_eq!((b.x_min, b.y_min, b.x_max, b.y_max), (36.0, 52.0, 264.0, 248.0));
    }
}
