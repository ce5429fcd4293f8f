//! Frames' images read again from the bag's files, by where the scan found them.

use std::io::{Read, Seek};
use std::sync::Mutex;

use super::types::{BagFrame, BagFrames, Msg};
use crate::container::MessageReader;
use crate::error::{Result, RosError};
use crate::image::{
    ColorPixels, DepthPixels, color_from_image, color_of_compressed, depth_from_compressed, depth_from_image,
};
use crate::msgs::{self, CompressedImage, Image, MessageKind};

/// Reads frames' images from the bag's files.
#[derive(Debug)]
pub struct BagReader<R> {
    files: Vec<Mutex<MessageReader<R>>>,
}

impl<R: Read + Seek> BagReader<R> {
    /// Reads from the files [`scan_bag`] was given, in the same order.
    ///
    /// # Errors
    /// When a file's length cannot be found.
    pub fn new(files: Vec<R>) -> Result<Self> {
        Ok(Self {
            files: files.into_iter().map(|f| MessageReader::new(f).map(Mutex::new)).collect::<Result<_>>()?,
        })
    }

    fn payload(&self, msg: Msg) -> Result<Vec<u8>> {
        let file =
            self.files.get(msg.file).ok_or_else(|| RosError::Frame(format!("no file {}", msg.file)))?;
        let mut reader =
            file.lock().map_err(|_| RosError::Frame("a reader of the bag failed earlier".into()))?;
        reader.payload(msg.at.location)
    }

    /// A frame's colour: pixels, or the encoded file to decode; a raw image larger than `max_side_px`
    /// a side is refused before its pixels are converted.
    ///
    /// # Errors
    /// When the message cannot be read or does not decode.
    pub fn color(&self, bag: &BagFrames, frame: &BagFrame, max_side_px: u32) -> Result<ColorPixels> {
        let what = ("colour", bag.color_topic.as_str(), frame.color_stamp_ns);
        self.image(frame.color, bag.color_kind, what, max_side_px, color_of_compressed, |img| {
            color_from_image(img).map(ColorPixels::Rgb)
        })
    }

    /// A frame's depth: metres, or the PNG to decode; a raw image larger than `max_side_px` a side is
    /// refused before its values are converted.
    ///
    /// # Errors
    /// When the message cannot be read or does not decode.
    pub fn depth(&self, bag: &BagFrames, frame: &BagFrame, max_side_px: u32) -> Result<DepthPixels> {
        let what = ("depth", bag.depth_topic.as_str(), frame.stamp_ns);
        self.image(frame.depth, bag.depth_kind, what, max_side_px, depth_from_compressed, |img| {
            depth_from_image(img).map(DepthPixels::Metres)
        })
    }

    /// An image message decoded by `compressed` or (raw, once its size is checked) by `raw`; errors
    /// name `what`: (the image's kind, its topic, its stamp).
    fn image<T>(
        &self,
        msg: Msg,
        kind: MessageKind,
        what: (&str, &str, i64),
        max_side_px: u32,
        compressed: impl Fn(&CompressedImage<'_>) -> std::result::Result<T, String>,
        raw: impl Fn(&Image<'_>) -> std::result::Result<T, String>,
    ) -> Result<T> {
        let payload = self.payload(msg)?;
        let decoded = match kind {
            MessageKind::CompressedImage => {
                msgs::decode_compressed_image(&payload).and_then(|img| compressed(&img))
            }
            _ => msgs::decode_image(&payload).and_then(|img| {
                within(img.width, img.height, max_side_px)?;
                raw(&img)
            }),
        };
        let (image, topic, stamp_ns) = what;
        decoded.map_err(|m| {
            RosError::Frame(format!("{image} on {topic} at {:.3} s: {m}", stamp_ns as f64 / 1e9))
        })
    }
}

/// Whether a raw image's sides are within the limit.
fn within(width: u32, height: u32, max_side_px: u32) -> std::result::Result<(), String> {
    if width > max_side_px || height > max_side_px {
        return Err(format!(
            "image is {width}x{height}, larger than the limit of {max_side_px} px a side (--max-image-dimension)"
        ));
    }
    Ok(())
}
