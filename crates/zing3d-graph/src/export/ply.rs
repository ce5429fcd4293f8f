//! PLY: the objects' clouds and boxes, through the geometry crate's PLY writer.

use std::io::Write;

use nalgebra::Point3;
use zing3d_geometry::{GeometryError, PlyContent, write_ply_content};

use super::{PlyColorMode, PlyOptions, object_color};
use crate::error::{GraphError, Result};
use crate::graph::SceneGraph;

impl SceneGraph {
    /// Writes the objects' clouds (and optionally their boxes) as PLY: `element vertex` with float
    /// `x y z`, uchar `red green blue` and int `object_id`, then, with boxes, `element edge` with int
    /// `vertex1 vertex2`. Cloud vertices come first (objects in id order), then 8 corners per object.
    ///
    /// Fails with [`GraphError::InvalidArgument`], writing nothing, when an object id or a vertex index
    /// does not fit PLY's `int` (above 2,147,483,647), rather than writing it wrapped.
    pub fn write_ply<W: Write>(&self, writer: W, options: &PlyOptions) -> Result<()> {
        let ply_int = |v: usize, what: &str| {
            i32::try_from(v).map_err(|_| {
                GraphError::InvalidArgument(format!("{what} {v} does not fit the PLY int property"))
            })
        };
        // The vertex columns, filled once: positions, colours, object ids.
        let (mut points, mut colors, mut object_ids): (Vec<Point3<f32>>, Vec<[u8; 3]>, Vec<i32>) =
            (Vec::new(), Vec::new(), Vec::new());
        for (id, n) in self.objects() {
            let object_id = ply_int(id.0 as usize, "object id")?;
            let own = object_color(id);
            let c = n.cloud();
            for (i, p) in c.points.iter().enumerate() {
                let rgb = match options.color_mode {
                    PlyColorMode::Original if c.has_colors() => c.colors[i],
                    _ => own,
                };
                points.push(*p);
                colors.push(rgb);
                object_ids.push(object_id);
            }
        }
        let mut edges: Vec<[i32; 2]> = Vec::new();
        if options.include_boxes {
            for (id, n) in self.objects() {
                let corners = match n.gravity_box() {
                    Some(b) => b.corners(),
                    None => n.bbox().corners(),
                };
                if !corners.iter().all(|p| p.iter().all(|v| v.is_finite())) {
                    continue;
                }
                let base = ply_int(points.len() + 7, "vertex index")? - 7;
                let object_id = ply_int(id.0 as usize, "object id")?;
                for p in corners {
                    points.push(p.cast::<f32>());
                    colors.push(object_color(id));
                    object_ids.push(object_id);
                }
                for i in 0..4 {
                    let j = (i + 1) % 4;
                    edges.push([base + i, base + j]);
                    edges.push([base + i + 4, base + j + 4]);
                    edges.push([base + i, base + i + 4]);
                }
            }
        }
        let content = PlyContent {
            points: &points,
            colors: Some(&colors),
            int_properties: &[("object_id", &object_ids)],
            edges: options.include_boxes.then_some(&edges[..]),
        };
        write_ply_content(writer, &content, options.encoding, &["zing3d-scene-graph PLY export, version 1"])
            .map_err(|e| match e {
                GeometryError::Io(source) => GraphError::Io { context: "writing PLY", source },
                other => GraphError::InvalidArgument(other.to_string()),
            })
    }
}
