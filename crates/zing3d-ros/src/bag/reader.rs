//! Frames' images read again from the bag's files, by where the scan found them.

use std::io::{Read, Seek};
use std::sync::Mutex;

use super::types::{BagFrame, BagFrames, Msg};
use crate::container::MessageReader;
use crate::error::{Result, RosError};
use crate::image::{
    ColorPixels, DepthPixels, color_from_image, color_of_compressed, depth_from_compressed, depth_from_image,
};
use crate::msgs::{self, MessageKind};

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
        let payload = self.payload(frame.color)?;
        let err = |message: String| {
            RosError::Frame(format!(
                "colour on {} at {:.3} s: {message}",
                bag.color_topic,
                frame.color_stamp_ns as f64 / 1e9
            ))
        };
        match bag.color_kind {
            MessageKind::CompressedImage => {
                color_of_compressed(&msgs::decode_compressed_image(&payload).map_err(err)?).map_err(err)
            }
            _ => {
                let img = msgs::decode_image(&payload).map_err(err)?;
                within(img.width, img.height, max_side_px).map_err(err)?;
                Ok(ColorPixels::Rgb(color_from_image(&img).map_err(err)?))
            }
        }
    }

    /// A frame's depth: metres, or the PNG to decode; a raw image larger than `max_side_px` a side is
    /// refused before its values are converted.
    ///
    /// # Errors
    /// When the message cannot be read or does not decode.
    pub fn depth(&self, bag: &BagFrames, frame: &BagFrame, max_side_px: u32) -> Result<DepthPixels> {
        let payload = self.payload(frame.depth)?;
        let err = |message: String| {
            RosError::Frame(format!(
                "depth on {} at {:.3} s: {message}",
                bag.depth_topic,
                frame.stamp_ns as f64 / 1e9
            ))
        };
        match bag.depth_kind {
            MessageKind::CompressedImage => {
                depth_from_compressed(&msgs::decode_compressed_image(&payload).map_err(err)?).map_err(err)
            }
            _ => {
                let img = msgs::decode_image(&payload).map_err(err)?;
                within(img.width, img.height, max_side_px).map_err(err)?;
                Ok(DepthPixels::Metres(depth_from_image(&img).map_err(err)?))
            }
        }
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
