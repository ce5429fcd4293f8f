//! numpy arrays in: colour, depth and poses read where they lie (no copy until the frame owns its
//! pixels), every wrong dtype, shape or layout refused with a `zing3d.ArrayError` (a `ValueError`)
//! that says what was expected.

use numpy::{PyArrayDyn, PyArrayMethods, PyUntypedArray, PyUntypedArrayMethods};
use pyo3::prelude::*;
use zing3d_geometry::{DepthImage, Pose};

use crate::errors::{Kind, OrRaise, error};

/// What `obj` is, for messages: `an array of dtype float64 and shape (480, 640)`, or its type.
fn describe(obj: &Bound<'_, PyAny>) -> String {
    match obj.cast::<PyUntypedArray>() {
        Ok(a) => {
            let dtype = a.dtype().str().map(|s| s.to_string()).unwrap_or_else(|_| "?".into());
            format!("an array of dtype {} and shape {}", dtype_name(&dtype), python_shape(a.shape()))
        }
        Err(_) => {
            format!("a {}", obj.get_type().name().map(|n| n.to_string()).unwrap_or_else(|_| "?".into()))
        }
    }
}

/// A shape as Python writes it: `(480, 640)`, `(5,)`.
fn python_shape(shape: &[usize]) -> String {
    match shape {
        [n] => format!("({n},)"),
        _ => format!("({})", shape.iter().map(ToString::to_string).collect::<Vec<_>>().join(", ")),
    }
}

/// numpy's `<f4` as `float32`, and so on; other codes as they are.
fn dtype_name(code: &str) -> &str {
    match code.trim_start_matches(['<', '>', '=', '|']) {
        "u1" => "uint8",
        "u2" => "uint16",
        "u4" => "uint32",
        "i2" => "int16",
        "i4" => "int32",
        "i8" => "int64",
        "f2" => "float16",
        "f4" => "float32",
        "f8" => "float64",
        "b1" => "bool",
        other => other,
    }
}

fn array_error(message: String) -> PyErr {
    error(Kind::Array, message)
}

const NOT_CONTIGUOUS: &str =
    "is not C-contiguous (a slice, a transpose or a view with strides); pass np.ascontiguousarray(...) of it";

/// Buffers of frames the engine is done with, reused for the next frames' pixels: writing into
/// memory already touched saves the page faults of fresh allocations, most of the cost of a frame.
#[derive(Debug, Default)]
pub struct BufferPool {
    bytes: Vec<Vec<u8>>,
    floats: Vec<Vec<f32>>,
}

/// Buffers kept of each kind, at most.
const POOL_BUFFERS: usize = 64;

impl BufferPool {
    /// A frame's buffers back into the pool.
    pub fn recycle(&mut self, frame: zing3d_geometry::Frame) {
        if self.bytes.len() < POOL_BUFFERS {
            self.bytes.push(frame.color.into_raw());
        }
        if self.floats.len() < POOL_BUFFERS {
            self.floats.push(frame.depth.into_metres());
        }
    }

    fn bytes(&mut self) -> Vec<u8> {
        let mut v = self.bytes.pop().unwrap_or_default();
        v.clear();
        v
    }

    fn floats(&mut self) -> Vec<f32> {
        let mut v = self.floats.pop().unwrap_or_default();
        v.clear();
        v
    }
}

/// An `H x W x 3` (or `x 4`, alpha dropped) `uint8` array as an RGB image.
pub fn color_image(obj: &Bound<'_, PyAny>, pool: &mut BufferPool) -> PyResult<image::RgbImage> {
    let expected = "color: expected a numpy array of dtype uint8 and shape (H, W, 3) (or (H, W, 4), RGBA)";
    let array = obj
        .cast::<PyArrayDyn<u8>>()
        .map_err(|_| array_error(format!("{expected}, got {}", describe(obj))))?;
    let view = array.readonly();
    let shape = view.shape().to_vec();
    if shape.len() != 3 || !(shape[2] == 3 || shape[2] == 4) || shape[0] == 0 || shape[1] == 0 {
        return Err(array_error(format!("{expected}, got {}", describe(obj))));
    }
    let pixels = view.as_slice().map_err(|_| array_error(format!("color {NOT_CONTIGUOUS}")))?;
    let (width, height) = dims(shape[1], shape[0], "color")?;
    let mut rgb = pool.bytes();
    if shape[2] == 3 {
        rgb.extend_from_slice(pixels);
    } else {
        rgb.extend(pixels.chunks_exact(4).flat_map(|p| [p[0], p[1], p[2]]));
    }
    image::RgbImage::from_raw(width, height, rgb)
        .ok_or_else(|| array_error(format!("color: {width}x{height} pixels do not fill the array")))
}

/// An `H x W` depth array: `float32` metres, or `uint16` divided by `depth_scale` (units per metre,
/// e.g. 1000 for millimetres). Non-finite and non-positive values are holes.
pub fn depth_image(
    obj: &Bound<'_, PyAny>,
    depth_scale: Option<f32>,
    pool: &mut BufferPool,
) -> PyResult<DepthImage> {
    let expected = "depth: expected a numpy array of shape (H, W), dtype float32 (metres) or uint16 (with \
                    depth_scale, units per metre)";
    if let Ok(array) = obj.cast::<PyArrayDyn<f32>>() {
        let view = array.readonly();
        let (width, height) = depth_dims(view.shape(), expected, obj)?;
        let metres = view.as_slice().map_err(|_| array_error(format!("depth {NOT_CONTIGUOUS}")))?;
        let mut buffer = pool.floats();
        buffer.extend_from_slice(metres);
        return DepthImage::from_metres(width, height, buffer).or_raise(Kind::Array);
    }
    if let Ok(array) = obj.cast::<PyArrayDyn<u16>>() {
        let view = array.readonly();
        let (width, height) = depth_dims(view.shape(), expected, obj)?;
        let raw = view.as_slice().map_err(|_| array_error(format!("depth {NOT_CONTIGUOUS}")))?;
        let Some(scale) = depth_scale else {
            return Err(error(
                Kind::Argument,
                "depth is uint16: give depth_scale, its units per metre (1000 for millimetres, 5000 for TUM)",
            ));
        };
        if !(scale.is_finite() && scale > 0.0) {
            return Err(error(
                Kind::Argument,
                format!("depth scale {scale} units per metre must be positive"),
            ));
        }
        // Raw 0 is no depth; `from_metres` makes it (and nothing else) a hole.
        let mut buffer = pool.floats();
        buffer.extend(raw.iter().map(|&r| f32::from(r) / scale));
        return DepthImage::from_metres(width, height, buffer).or_raise(Kind::Argument);
    }
    Err(array_error(format!("{expected}, got {}", describe(obj))))
}

fn depth_dims(shape: &[usize], expected: &str, obj: &Bound<'_, PyAny>) -> PyResult<(u32, u32)> {
    if shape.len() != 2 || shape[0] == 0 || shape[1] == 0 {
        return Err(array_error(format!("{expected}, got {}", describe(obj))));
    }
    dims(shape[1], shape[0], "depth")
}

fn dims(width: usize, height: usize, what: &str) -> PyResult<(u32, u32)> {
    match (u32::try_from(width), u32::try_from(height)) {
        (Ok(w), Ok(h)) => Ok((w, h)),
        _ => Err(array_error(format!("{what}: {width}x{height} pixels is too large"))),
    }
}

/// A 4x4 `world_from_camera` (float64 or float32, any layout), OpenCV camera axes, metres, checked
/// as every pose is (finite, rigid, within the translation bound).
pub fn pose(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<Pose> {
    let expected = format!("{what}: expected a numpy array of shape (4, 4), dtype float64 or float32");
    let values: Vec<f64> = if let Ok(a) = obj.cast::<PyArrayDyn<f64>>() {
        let view = a.readonly();
        check_4x4(view.shape(), &expected, obj)?;
        view.as_array().iter().copied().collect()
    } else if let Ok(a) = obj.cast::<PyArrayDyn<f32>>() {
        let view = a.readonly();
        check_4x4(view.shape(), &expected, obj)?;
        view.as_array().iter().map(|&v| f64::from(v)).collect()
    } else {
        return Err(array_error(format!("{expected}, got {}", describe(obj))));
    };
    zing3d_geometry::pose_from_row_major(&values).map_err(|e| array_error(format!("{what}: {e}")))
}

fn check_4x4(shape: &[usize], expected: &str, obj: &Bound<'_, PyAny>) -> PyResult<()> {
    if shape == [4, 4] { Ok(()) } else { Err(array_error(format!("{expected}, got {}", describe(obj)))) }
}
