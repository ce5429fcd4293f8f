//! A bag as posed RGB-D frames: one pass over its files finds the topics and keeps what a frame
//! needs (image headers, camera infos, every transform); then colour, depth and pose are chosen,
//! matched by their sensor stamps, and each frame's `world_from_camera` looked up in the TF tree.
//! The options and reports are in `types.rs`, reading frames' images again in `reader.rs`.

mod reader;
mod types;

use std::collections::BTreeMap;
use std::io::{Read, Seek};

use nalgebra::{Matrix3, Rotation3, UnitQuaternion};
use zing3d_geometry::{PinholeIntrinsics, Pose};

pub use self::reader::BagReader;
pub use self::types::{
    BagFrame, BagFrames, BagOptions, CameraAxes, Msg, Role, ScannedBag, Selection, TopicInfo,
};
use self::types::{ChannelData, Stamped};
use crate::container::{Channel, ScanSummary, scan};
use crate::error::{Result, RosError};
use crate::msgs::{self, CameraInfo, MessageKind, PoseMessage};
use crate::tf::TfBuffer;

/// The latest stamp a header can hold (`int32` seconds): recording times used in place of a zero stamp
/// are clamped to it, so that differences of stamps never overflow.
const MAX_STAMP_NS: i64 = i32::MAX as i64 * 1_000_000_000 + 999_999_999;

fn kind_of(channel: &Channel) -> Option<MessageKind> {
    if !channel.message_encoding.eq_ignore_ascii_case("cdr") {
        return None;
    }
    MessageKind::of(&channel.type_name)
}

/// Scans every file once.
///
/// # Errors
/// When a file is not MCAP or cannot be read.
pub fn scan_bag<R: Read + Seek>(files: Vec<R>) -> Result<ScannedBag> {
    let mut channels: BTreeMap<(usize, u16), ChannelData> = BTreeMap::new();
    let mut tf = TfBuffer::default();
    let mut warnings = Vec::new();
    let (mut truncated, mut messages) = (false, 0);
    for (file, reader) in files.into_iter().enumerate() {
        let summary: ScanSummary = scan(reader, |channel, at, payload| {
            let data = channels.entry((file, channel.id)).or_insert_with(|| ChannelData {
                channel: Some(channel.clone()),
                kind: kind_of(channel),
                first_log_ns: at.log_time_ns,
                ..ChannelData::default()
            });
            data.count += 1;
            data.first_log_ns = data.first_log_ns.min(at.log_time_ns);
            data.last_log_ns = data.last_log_ns.max(at.log_time_ns);
            if let Err(e) = take(data, &mut tf, &channel.topic, Msg { file, at }, payload) {
                data.decode_errors += 1;
                data.first_decode_error.get_or_insert(e);
            }
        })?;
        truncated |= summary.truncated;
        messages += summary.messages;
        warnings.extend(summary.warnings);
        for channel in summary.channels.into_values() {
            channels.entry((file, channel.id)).or_insert_with(|| ChannelData {
                kind: kind_of(&channel),
                channel: Some(channel),
                ..ChannelData::default()
            });
        }
    }
    for data in channels.values() {
        if let (Some(c), Some(e)) = (&data.channel, &data.first_decode_error) {
            warnings.push(format!(
                "{} of {} messages on {} ({}) did not decode: {e}",
                data.decode_errors, data.count, c.topic, c.type_name
            ));
        }
    }
    if let Some(first) = &tf.first_rejection {
        warnings.push(format!("{} transforms were refused, the first: {first}", tf.rejected));
    }
    tf.finish();
    let topics = list_topics(&channels);
    Ok(ScannedBag { channels, topics, tf, warnings, truncated, messages })
}

/// Keeps what a message gives its channel.
fn take(
    data: &mut ChannelData,
    tf: &mut TfBuffer,
    topic: &str,
    msg: Msg,
    payload: &[u8],
) -> std::result::Result<(), String> {
    let Some(kind) = data.kind else { return Ok(()) };
    match kind {
        MessageKind::Image | MessageKind::CompressedImage => {
            let header = if kind == MessageKind::Image {
                let img = msgs::decode_image(payload)?;
                if data.encoding.is_none() {
                    data.encoding = Some(img.encoding.clone());
                    data.size = Some((img.width, img.height));
                }
                img.header
            } else {
                let img = msgs::decode_compressed_image(payload)?;
                if data.encoding.is_none() {
                    data.encoding = Some(img.format.clone());
                }
                img.header
            };
            let stamp_ns = if header.stamp_ns == 0 {
                data.zero_stamps += 1;
                i64::try_from(msg.at.log_time_ns).unwrap_or(i64::MAX).min(MAX_STAMP_NS)
            } else {
                header.stamp_ns
            };
            data.first_header.get_or_insert(header);
            data.images.push(Stamped { stamp_ns, msg });
        }
        MessageKind::CameraInfo => {
            let info = msgs::decode_camera_info(payload)?;
            match &data.camera_info {
                None => {
                    data.first_header = Some(info.header.clone());
                    data.size = Some((info.width, info.height));
                    data.camera_info = Some(info);
                }
                Some(first)
                    if first.k != info.k || (first.width, first.height) != (info.width, info.height) =>
                {
                    data.camera_info_changes += 1;
                }
                Some(_) => {}
            }
        }
        MessageKind::Tf => {
            let is_static = topic.ends_with("tf_static");
            for t in msgs::decode_tf(payload)? {
                data.first_header.get_or_insert_with(|| t.header.clone());
                tf.insert(&t.header.frame_id, &t.child_frame_id, t.header.stamp_ns, &t.transform, is_static);
            }
        }
        MessageKind::Odometry | MessageKind::PoseStamped | MessageKind::PoseWithCovarianceStamped => {
            let pose = msgs::decode_pose(kind, payload)?;
            data.first_header.get_or_insert_with(|| pose.header.clone());
            data.poses.push(pose);
        }
    }
    Ok(())
}

/// Every topic, merged over the files, sorted by name.
fn list_topics(channels: &BTreeMap<(usize, u16), ChannelData>) -> Vec<TopicInfo> {
    let mut by_topic: BTreeMap<String, TopicInfo> = BTreeMap::new();
    let mut spans: BTreeMap<String, (u64, u64)> = BTreeMap::new();
    for data in channels.values() {
        let Some(c) = &data.channel else { continue };
        let info = by_topic.entry(c.topic.clone()).or_insert_with(|| TopicInfo {
            topic: c.topic.clone(),
            type_name: c.type_name.clone(),
            count: 0,
            rate_hz: None,
            role: ScannedBag::role(data),
            encoding: data.encoding.clone(),
            width: data.size.map(|s| s.0),
            height: data.size.map(|s| s.1),
            frame_id: data.first_header.as_ref().map(|h| h.frame_id.clone()),
        });
        info.count += data.count;
        if data.count > 0 {
            let span = spans.entry(c.topic.clone()).or_insert((u64::MAX, 0));
            *span = (span.0.min(data.first_log_ns), span.1.max(data.last_log_ns));
        }
    }
    for (topic, (first, last)) in spans {
        if let Some(info) = by_topic.get_mut(&topic)
            && info.count > 1
            && last > first
        {
            info.rate_hz = Some((info.count - 1) as f64 / ((last - first) as f64 / 1e9));
        }
    }
    by_topic.into_values().collect()
}

/// A topic's namespace: its path without the last name (and without an image transport's suffix).
fn namespace(topic: &str) -> &str {
    let base = ["/compressedDepth", "/compressed", "/theora", "/zstd"]
        .iter()
        .find_map(|s| topic.strip_suffix(s))
        .unwrap_or(topic);
    base.rsplit_once('/').map_or("", |(ns, _)| ns)
}

/// The same images raw and through image transports (one base topic): the raw topic; `None` for
/// topics of different bases.
fn raw_of_one(topics: &[String]) -> Option<Vec<String>> {
    let bases: std::collections::BTreeSet<&str> = topics.iter().map(|t| base_topic(t)).collect();
    (bases.len() == 1).then(|| topics.iter().filter(|t| base_topic(t) == t.as_str()).cloned().collect())
}

/// The topic without an image transport's suffix.
fn base_topic(topic: &str) -> &str {
    ["/compressedDepth", "/compressed"].iter().find_map(|s| topic.strip_suffix(s)).unwrap_or(topic)
}

fn is_depth_like(data: &ChannelData) -> bool {
    let topic = data.channel.as_ref().map_or("", |c| c.topic.as_str()).to_ascii_lowercase();
    let enc = data.encoding.as_deref().unwrap_or("").to_ascii_lowercase();
    topic.contains("depth")
        || enc.contains("compresseddepth")
        || ["16uc1", "32fc1", "mono16"].contains(&enc.as_str())
}

impl ScannedBag {
    fn role(data: &ChannelData) -> Option<Role> {
        let topic = data.channel.as_ref().map_or("", |c| c.topic.as_str());
        Some(match data.kind? {
            MessageKind::Image | MessageKind::CompressedImage if is_depth_like(data) => Role::Depth,
            MessageKind::Image | MessageKind::CompressedImage => Role::Color,
            MessageKind::CameraInfo => Role::CameraInfo,
            MessageKind::Tf if topic.ends_with("tf_static") => Role::TfStatic,
            MessageKind::Tf => Role::Tf,
            MessageKind::Odometry => Role::Odometry,
            MessageKind::PoseStamped | MessageKind::PoseWithCovarianceStamped => Role::Pose,
        })
    }

    /// Every topic, merged over the files, sorted by name.
    pub fn topics(&self) -> &[TopicInfo] {
        &self.topics
    }

    fn topic(&self, name: &str) -> Option<&TopicInfo> {
        self.topics.iter().find(|t| t.topic == name)
    }

    /// The `frame_id` of a topic's first message (empty when it names none).
    fn frame_of(&self, topic: &str) -> String {
        self.topic(topic).and_then(|t| t.frame_id.clone()).unwrap_or_default()
    }

    /// The channels of a topic (one per file that has it).
    fn of_topic(&self, topic: &str) -> Vec<&ChannelData> {
        self.channels.values().filter(|d| d.channel.as_ref().is_some_and(|c| c.topic == topic)).collect()
    }

    fn topics_with(&self, role: Role) -> Vec<String> {
        self.topics.iter().filter(|t| t.role == Some(role)).map(|t| t.topic.clone()).collect()
    }

    fn describe(&self, topics: &[String]) -> String {
        let words: Vec<String> = topics
            .iter()
            .map(|t| {
                let info = self.topic(t);
                let enc = info.and_then(|i| i.encoding.clone()).map(|e| format!(", {e}")).unwrap_or_default();
                format!("{t} ({}{enc})", info.map_or("?", |i| i.type_name.as_str()))
            })
            .collect();
        if words.is_empty() { "none".into() } else { words.join(", ") }
    }

    fn unreadable(&self) -> String {
        let odd: Vec<String> = self
            .topics
            .iter()
            .filter(|t| t.role.is_none())
            .map(|t| {
                format!(
                    "{} carries {}",
                    t.topic,
                    if t.type_name.is_empty() { "no schema" } else { &t.type_name }
                )
            })
            .collect();
        if odd.is_empty() {
            String::new()
        } else {
            format!("; topics of types zing3d does not read (unknown schema): {}", odd.join(", "))
        }
    }

    /// Picks a topic of `role`: the flag's (checked), or the one obvious candidate.
    fn choose(
        &self,
        role: Role,
        flag: Option<&str>,
        what: &str,
        flag_name: &str,
        prefer: impl Fn(&[String]) -> Vec<String>,
    ) -> Result<String> {
        let candidates = self.topics_with(role);
        if let Some(topic) = flag {
            if candidates.iter().any(|c| c == topic) {
                return Ok(topic.to_owned());
            }
            let exists = self.topic(topic);
            return Err(RosError::Content(match exists {
                Some(t) => format!(
                    "{flag_name} {topic} carries {}, not {what}; {what} topics: {}",
                    t.type_name,
                    self.describe(&candidates)
                ),
                None => format!(
                    "{flag_name} {topic} is not in the bag; {what} topics: {}",
                    self.describe(&candidates)
                ),
            }));
        }
        let preferred = if candidates.len() > 1 { prefer(&candidates) } else { candidates.clone() };
        // A preference that keeps none (two cameras, neither registered): all, for the error that asks.
        let preferred = if preferred.is_empty() { candidates.clone() } else { preferred };
        match preferred.as_slice() {
            [one] => Ok(one.clone()),
            [] => Err(RosError::Content(format!(
                "the bag has no {what} topic (sensor_msgs/msg/Image or CompressedImage){}",
                self.unreadable()
            ))),
            several => Err(RosError::Content(format!(
                "the bag has several {what} topics: {}; choose one with {flag_name}",
                self.describe(several)
            ))),
        }
    }

    fn images(&self, topic: &str) -> Vec<Stamped> {
        let mut out: Vec<Stamped> =
            self.of_topic(topic).into_iter().flat_map(|d| d.images.iter().cloned()).collect();
        out.sort_by_key(|s| s.stamp_ns);
        out
    }

    fn first<'a, T>(&'a self, topic: &str, f: impl Fn(&'a ChannelData) -> Option<T>) -> Option<T> {
        self.of_topic(topic).into_iter().find_map(f)
    }

    /// The camera-info topic for images on `image_topic`: the one in its namespace.
    fn info_beside(&self, image_topic: &str) -> Option<String> {
        let ns = namespace(image_topic);
        self.topics_with(Role::CameraInfo).into_iter().find(|t| namespace(t) == ns)
    }

    /// Chooses topics and frames, matches colour to depth, and poses every matched pair.
    ///
    /// # Errors
    /// [`RosError::Content`] naming the candidates when a choice is ambiguous or impossible, and when no
    /// frame has a pose.
    pub fn frames(&mut self, options: &BagOptions) -> Result<BagFrames> {
        let mut warnings = self.warnings.clone();
        let color_topic =
            self.choose(Role::Color, options.color_topic.as_deref(), "colour", "--color-topic", |c| {
                raw_of_one(c).unwrap_or_else(|| c.to_vec())
            })?;
        let color_frame = self.frame_of(&color_topic);
        let depth_topic =
            self.choose(Role::Depth, options.depth_topic.as_deref(), "depth", "--depth-topic", |c| {
                // Else depth registered to the colour camera (`aligned_depth_to_color`) over the sensor's.
                raw_of_one(c).unwrap_or_else(|| {
                    c.iter().filter(|t| self.frame_of(t) == color_frame).cloned().collect()
                })
            })?;
        let depth_kind = self.first(&depth_topic, |d| d.kind).unwrap_or(MessageKind::Image);
        let color_kind = self.first(&color_topic, |d| d.kind).unwrap_or(MessageKind::Image);
        for topic in [&color_topic, &depth_topic] {
            let zeros: u64 = self.of_topic(topic).iter().map(|d| d.zero_stamps).sum();
            if zeros > 0 {
                warnings.push(format!(
                    "{zeros} messages on {topic} have a zero header stamp; their recording times are used"
                ));
            }
        }

        // Calibration.
        let depth_info_topic = match &options.camera_info_topic {
            Some(t) => {
                self.choose(Role::CameraInfo, Some(t), "camera_info", "--camera-info-topic", |c| c.to_vec())?
            }
            None => {
                let infos = self.topics_with(Role::CameraInfo);
                self.info_beside(&depth_topic)
                    .or_else(|| self.info_beside(&color_topic))
                    .or_else(|| (infos.len() == 1).then(|| infos[0].clone()))
                    .ok_or_else(|| {
                        RosError::Content(format!(
                            "no camera_info for the depth images on {depth_topic}: zing3d needs their intrinsics (K); camera_info topics: {}; name one with --camera-info-topic",
                            self.describe(&infos)
                        ))
                    })?
            }
        };
        let depth_info = self.first(&depth_info_topic, |d| d.camera_info.clone()).ok_or_else(|| {
            RosError::Content(format!("camera_info topic {depth_info_topic} has no message that decodes"))
        })?;
        let color_info_topic = self.info_beside(&color_topic).filter(|t| *t != depth_info_topic);
        let color_info = color_info_topic.as_ref().and_then(|t| self.first(t, |d| d.camera_info.clone()));
        for (topic, info) in
            [(Some(&depth_info_topic), Some(&depth_info)), (color_info_topic.as_ref(), color_info.as_ref())]
        {
            let (Some(topic), Some(info)) = (topic, info) else { continue };
            if info.d.iter().any(|v| v.abs() > 1e-9) {
                warnings.push(format!(
                    "camera_info {topic} has {} distortion ({:?}); zing3d uses the pinhole K only, so record rectified images (image_rect) for exact geometry",
                    info.distortion_model, info.d
                ));
            }
            let changes: usize = self.of_topic(topic).iter().map(|d| d.camera_info_changes).sum();
            if changes > 0 {
                warnings.push(format!("camera_info {topic} changes {changes} times; the first is used"));
            }
        }
        let intrinsics = intrinsics_of(&depth_info, &depth_info_topic)?;
        let depth_size = self.first(&depth_topic, |d| d.size);
        if let Some((w, h)) = depth_size
            && (w, h) != (intrinsics.width, intrinsics.height)
        {
            return Err(RosError::Content(format!(
                "depth images on {depth_topic} are {w}x{h}, camera_info {depth_info_topic} is for {}x{}",
                intrinsics.width, intrinsics.height
            )));
        }
        let color_size = self.first(&color_topic, |d| d.size);
        let color_intrinsics = match (&color_info, color_size) {
            (Some(info), _) => {
                let k = intrinsics_of(info, color_info_topic.as_deref().unwrap_or(""))?;
                ((k.width, k.height) != (intrinsics.width, intrinsics.height) || k != intrinsics).then_some(k)
            }
            (None, Some((w, h))) if (w, h) != (intrinsics.width, intrinsics.height) => {
                return Err(RosError::Content(format!(
                    "colour images on {color_topic} are {w}x{h} and depth images {}x{}, and no camera_info gives the colour camera's intrinsics (camera_info topics: {})",
                    intrinsics.width,
                    intrinsics.height,
                    self.describe(&self.topics_with(Role::CameraInfo))
                )));
            }
            _ => None,
        };

        // Matching colour and depth.
        let tolerance_ns = (options.sync_tolerance_ms.max(0.0) * 1e6) as i64;
        let colors = self.images(&color_topic);
        let depths = self.images(&depth_topic);
        let pairs = match_stamps(&colors, &depths, tolerance_ns);
        let unmatched_color = colors.len() - pairs.len();
        let unmatched_depth = depths.len() - pairs.len();

        // Poses.
        let depth_frame = self.frame_of(&depth_topic);
        let camera_frame = options.camera_frame.clone().unwrap_or(depth_frame.clone());
        if options.camera_frame.is_none() && !color_frame.is_empty() && color_frame != depth_frame {
            warnings.push(format!(
                "colour is in frame {color_frame:?} and depth in {depth_frame:?}: zing3d takes them as registered; record depth aligned to colour for exact boxes"
            ));
        }
        if camera_frame.is_empty() {
            return Err(RosError::Content(format!(
                "depth images on {depth_topic} name no frame_id; pass --camera-frame"
            )));
        }
        if options.camera_axes == CameraAxes::Optical && !camera_frame.contains("optical") {
            warnings.push(format!(
                "camera frame {camera_frame:?} is not named as an optical frame; its axes are taken as optical (x right, y down, z forward); pass --camera-axes body if it is x forward, z up"
            ));
        }
        let pose_topic = self.pose_topic(
            options,
            &camera_frame,
            pairs.first().map(|p| depths[p.1].stamp_ns),
            tolerance_ns,
            &mut warnings,
        )?;
        let world_frame = match &options.world_frame {
            Some(w) if self.tf.has_frame(w) => w.clone(),
            Some(w) => {
                return Err(RosError::Content(format!(
                    "--world-frame {w} is not in the TF tree; its frames: {}",
                    self.frame_list()
                )));
            }
            // The first world-like frame the camera connects to at the first pair's stamp.
            None => {
                let at = pairs.first().map_or(0, |p| depths[p.1].stamp_ns);
                let connected = ["map", "odom", "world"].into_iter().find(|f| {
                    self.tf.has_frame(f) && self.tf.lookup(f, &camera_frame, at, tolerance_ns).is_ok()
                });
                connected.map_or_else(|| self.tf.root_of(&camera_frame), str::to_owned)
            }
        };
        // The camera frame's pose times this is the optical frame's.
        let frame_from_optical = match options.camera_axes {
            CameraAxes::Optical => Pose::identity(),
            CameraAxes::Body => body_from_optical(),
        };
        let mut frames = Vec::with_capacity(pairs.len());
        let (mut no_pose, mut first_no_pose) = (0, None);
        for (c, d) in pairs {
            let (color, depth) = (&colors[c], &depths[d]);
            match self.tf.lookup(&world_frame, &camera_frame, depth.stamp_ns, tolerance_ns) {
                Ok(world_from_frame) => frames.push(BagFrame {
                    stamp_ns: depth.stamp_ns,
                    color_stamp_ns: color.stamp_ns,
                    color: color.msg,
                    depth: depth.msg,
                    world_from_camera: world_from_frame * frame_from_optical,
                }),
                Err(e) => {
                    no_pose += 1;
                    first_no_pose
                        .get_or_insert_with(|| format!("at {:.3} s: {e}", depth.stamp_ns as f64 / 1e9));
                }
            }
        }
        let selection = Selection {
            color_topic: color_topic.clone(),
            depth_topic: depth_topic.clone(),
            depth_info_topic,
            color_info_topic,
            pose_topic,
            world_frame,
            camera_frame,
            unmatched_color,
            unmatched_depth,
            no_pose,
            first_no_pose,
        };
        if frames.is_empty() {
            let why = match (&selection.first_no_pose, colors.len(), depths.len()) {
                (Some(reason), _, _) => format!(
                    "no frame has a pose: {reason} (TF frames: {}; pose topics: {}); check --world-frame, --camera-frame or --pose-topic",
                    self.frame_list(),
                    self.describe(&self.pose_topics())
                ),
                (None, 0, _) | (None, _, 0) => format!("{color_topic} or {depth_topic} has no message"),
                (None, _, _) => format!(
                    "no colour image on {color_topic} lies within {} ms of a depth image on {depth_topic}; raise --sync-tolerance-ms",
                    options.sync_tolerance_ms
                ),
            };
            return Err(RosError::Content(why));
        }
        if selection.unmatched_color + selection.unmatched_depth + selection.no_pose > 0 {
            warnings.push(format!(
                "{} frames: {} colour and {} depth messages unmatched within {} ms, {} pairs without a pose{}",
                frames.len(),
                selection.unmatched_color,
                selection.unmatched_depth,
                options.sync_tolerance_ms,
                selection.no_pose,
                selection.first_no_pose.as_ref().map(|r| format!(" (the first {r})")).unwrap_or_default()
            ));
        }
        Ok(BagFrames {
            frames,
            intrinsics,
            color_intrinsics,
            selection,
            warnings,
            color_kind,
            depth_kind,
            color_topic,
            depth_topic,
        })
    }

    fn frame_list(&self) -> String {
        let frames: Vec<String> = self.tf.frames().into_iter().collect();
        if frames.is_empty() {
            "none: the bag has no /tf, /tf_static or pose messages".into()
        } else {
            frames.join(", ")
        }
    }

    fn pose_topics(&self) -> Vec<String> {
        let mut out = self.topics_with(Role::Odometry);
        out.extend(self.topics_with(Role::Pose));
        out
    }

    /// Joins a pose topic's messages to the TF tree when asked, or when TF alone does not reach the
    /// camera and the bag has exactly one pose topic.
    fn pose_topic(
        &mut self,
        options: &BagOptions,
        camera_frame: &str,
        first_stamp: Option<i64>,
        tolerance_ns: i64,
        warnings: &mut Vec<String>,
    ) -> Result<Option<String>> {
        let topic = match &options.pose_topic {
            Some(t) => {
                let candidates = self.pose_topics();
                if !candidates.contains(t) {
                    return Err(RosError::Content(format!(
                        "--pose-topic {t} is not an odometry or pose topic of the bag; pose topics: {}",
                        self.describe(&candidates)
                    )));
                }
                t.clone()
            }
            None => {
                // TF alone serves when it reaches the world frame asked for, or a world-like one.
                let world = options.world_frame.clone().or_else(|| {
                    ["map", "odom", "world"].into_iter().find(|f| self.tf.has_frame(f)).map(str::to_owned)
                });
                let reaches = match (first_stamp, world) {
                    (Some(t), Some(world)) => self.tf.lookup(&world, camera_frame, t, tolerance_ns).is_ok(),
                    _ => false,
                };
                match self.pose_topics().as_slice() {
                    [one] if !reaches => one.clone(),
                    _ => return Ok(None),
                }
            }
        };
        let poses: Vec<PoseMessage> =
            self.of_topic(&topic).into_iter().flat_map(|d| d.poses.iter().cloned()).collect();
        // A stamped pose names no child: it is the pose of the camera's tree (its root, a base frame
        // when static TF hangs the camera under one; the camera itself without TF).
        let root = self.tf.root_of(camera_frame);
        let refused_before = self.tf.rejected;
        for p in &poses {
            let child = p.child_frame_id.as_deref().unwrap_or(&root);
            self.tf.insert(&p.header.frame_id, child, p.header.stamp_ns, &p.transform, false);
        }
        let refused = self.tf.rejected - refused_before;
        if refused > 0 {
            warnings.push(format!(
                "{refused} of the {} poses on {topic} were refused by the TF tree (a frame with a second parent, or a bad value): {}",
                poses.len(),
                self.tf.last_rejection.as_deref().unwrap_or("")
            ));
        }
        self.tf.finish();
        Ok(Some(topic))
    }
}

/// `body_from_optical`: a body frame's (x forward, y left, z up) pose times this is the pose of an optical
/// frame at the same place.
fn body_from_optical() -> Pose {
    // Columns: the optical x (right) is body -y, optical y (down) is body -z, optical z is body x.
    let m = Matrix3::new(0.0, 0.0, 1.0, -1.0, 0.0, 0.0, 0.0, -1.0, 0.0);
    Pose::from_parts(
        nalgebra::Translation3::identity(),
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(m)),
    )
}

fn intrinsics_of(info: &CameraInfo, topic: &str) -> Result<PinholeIntrinsics> {
    // Binning: the images are the calibrated size divided by it, and so is K (0 and 1 mean none).
    let (bx, by) = (f64::from(info.binning_x.max(1)), f64::from(info.binning_y.max(1)));
    let k = info.k;
    PinholeIntrinsics::new(
        info.width / info.binning_x.max(1),
        info.height / info.binning_y.max(1),
        k[0] / bx,
        k[4] / by,
        k[2] / bx,
        k[5] / by,
    )
    .map_err(|e| RosError::Content(format!("camera_info {topic} is unusable: {e}")))
}

/// Pairs colour and depth within the tolerance, closest pairs first, each message used once; the pairs
/// in colour order.
fn match_stamps(colors: &[Stamped], depths: &[Stamped], tolerance_ns: i64) -> Vec<(usize, usize)> {
    let tolerance = tolerance_ns.unsigned_abs();
    let mut candidates: Vec<(u64, usize, usize)> = Vec::new();
    for (c, color) in colors.iter().enumerate() {
        let first = depths.partition_point(|d| d.stamp_ns < color.stamp_ns.saturating_sub(tolerance_ns));
        for (d, depth) in depths.iter().enumerate().skip(first) {
            let gap = depth.stamp_ns.abs_diff(color.stamp_ns);
            if depth.stamp_ns > color.stamp_ns && gap > tolerance {
                break;
            }
            if gap <= tolerance {
                candidates.push((gap, c, d));
            }
        }
    }
    candidates.sort_unstable();
    let (mut color_used, mut depth_used) = (vec![false; colors.len()], vec![false; depths.len()]);
    let mut pairs = Vec::new();
    for (_, c, d) in candidates {
        if !color_used[c] && !depth_used[d] {
            color_used[c] = true;
            depth_used[d] = true;
            pairs.push((c, d));
        }
    }
    pairs.sort_unstable();
    pairs
}

#[cfg(test)]
mod tests;
