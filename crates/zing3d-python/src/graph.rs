//! `zing3d._native.Graph`: a 3D scene graph held in Rust; the Python `SceneGraph` wraps it.

use std::path::PathBuf;

use numpy::{PyArray2, PyArrayMethods};
use pyo3::prelude::*;
use zing3d_geometry::nalgebra::Point3;
use zing3d_graph::{
    ExportFormat, ExportOptions, ObjectId, PlyColorMode, PlyOptions, SaveOptions, SceneGraph,
};
use zing3d_query::{OccupancyMap, QueryOptions};

use crate::errors::{Kind, OrRaise, error};
use crate::vlm::VlmChoice;

/// A scene graph, with the traversability maps beside it (one per storey) when they are known.
#[pyclass(name = "Graph", module = "zing3d._native", frozen)]
#[derive(Debug)]
pub struct NativeGraph {
    pub(crate) graph: SceneGraph,
    pub(crate) maps: Vec<OccupancyMap>,
    /// Why there is no map, when there is none.
    pub(crate) no_map: Option<String>,
}

impl NativeGraph {
    /// A graph read from `graph.json` at `path`, with the maps its storeys name (or the one map it
    /// names, or `map.yaml` beside it).
    pub(crate) fn read(path: &std::path::Path) -> PyResult<Self> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| error(Kind::Graph, format!("cannot read {}: {e}", path.display())))?;
        let graph = SceneGraph::from_json_str(&text)
            .map_err(|e| error(Kind::Graph, format!("{} is not a zing3d graph: {e}", path.display())))?;
        let (maps, no_map) = match zing3d_pipeline::read_maps_beside(path, &graph) {
            Ok(maps) if !maps.is_empty() => (maps, None),
            Ok(_) => (Vec::new(), Some(format!("no map beside {}", path.display()))),
            Err(e) => (Vec::new(), Some(crate::errors::chain(&e))),
        };
        Ok(Self { graph, maps, no_map })
    }

    fn object(&self, id: u64) -> PyResult<&zing3d_graph::ObjectNode> {
        let key = u32::try_from(id).map(ObjectId).map_err(|_| no_object(id))?;
        self.graph.object(key).ok_or_else(|| no_object(id))
    }
}

fn no_object(id: u64) -> PyErr {
    pyo3::exceptions::PyKeyError::new_err(format!("the graph has no object {id}"))
}

/// An export format by name.
fn export_format(name: &str) -> PyResult<ExportFormat> {
    Ok(match name.to_ascii_lowercase().replace('_', "-").as_str() {
        "json" => ExportFormat::Json,
        "graphml" => ExportFormat::Graphml,
        "node-link" | "nodelink" => ExportFormat::NodeLink,
        "dot" => ExportFormat::Dot,
        "ply" => ExportFormat::Ply,
        other => {
            return Err(error(
                Kind::Argument,
                format!("unknown export format {other:?}: json, graphml, node-link, dot, ply or html"),
            ));
        }
    })
}

fn write(path: &str, bytes: &[u8]) -> PyResult<()> {
    zing3d_io::write_atomic(std::path::Path::new(path), bytes)
        .map_err(|e| error(Kind::Graph, format!("cannot write {path}: {}", crate::errors::chain(&e))))
}

#[pymethods]
impl NativeGraph {
    /// Reads a `graph.json` (and the map it names, when there is one).
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<Self> {
        Self::read(&path)
    }

    /// A graph from the text of a `graph.json` (no map).
    #[staticmethod]
    fn from_json(text: &str) -> PyResult<Self> {
        let graph = SceneGraph::from_json_str(text).or_raise(Kind::Graph)?;
        Ok(Self { graph, maps: Vec::new(), no_map: Some("the graph was read from text".into()) })
    }

    /// The graph's versioned JSON; without clouds unless `clouds`.
    #[pyo3(signature = (clouds = false, pretty = false))]
    fn to_json(&self, clouds: bool, pretty: bool) -> PyResult<String> {
        self.graph.to_json_string(&SaveOptions { include_clouds: clouds, pretty }).or_raise(Kind::Graph)
    }

    /// Writes the graph's JSON, clouds included (what `load` reads back).
    fn save(&self, path: &str) -> PyResult<()> {
        let text = self.to_json(true, false)?;
        write(path, text.as_bytes())
    }

    /// Writes an export: `json`, `graphml`, `node-link`, `dot`, `ply` or `html` (the viewer page).
    #[pyo3(signature = (format, path, include_contradicted = false, original_colors = false))]
    fn export(
        &self,
        format: &str,
        path: &str,
        include_contradicted: bool,
        original_colors: bool,
    ) -> PyResult<()> {
        if format.eq_ignore_ascii_case("html") {
            let page =
                zing3d_viewer::viewer_html_from_graph(&self.graph, &zing3d_viewer::ViewerOptions::default())
                    .or_raise(Kind::Graph)?;
            return write(path, page.as_bytes());
        }
        let format = export_format(format)?;
        let color_mode = if original_colors { PlyColorMode::Original } else { PlyColorMode::PerObject };
        let mut bytes = Vec::new();
        self.graph
            .export(
                format,
                &mut bytes,
                &ExportOptions { include_contradicted },
                &PlyOptions { color_mode, ..PlyOptions::default() },
            )
            .or_raise(Kind::Graph)?;
        write(path, &bytes)
    }

    /// The graph in networkx's node-link format, as JSON text (`networkx.node_link_graph(data,
    /// edges="links")`): the building, rooms and objects as nodes; containment and relations as links.
    #[pyo3(signature = (include_contradicted = false))]
    fn node_link(&self, include_contradicted: bool) -> PyResult<String> {
        serde_json::to_string(&self.graph.node_link_json(&ExportOptions { include_contradicted }))
            .or_raise(Kind::Graph)
    }

    /// The viewer page of the graph, one self-contained HTML string.
    fn viewer_html(&self) -> PyResult<String> {
        zing3d_viewer::viewer_html_from_graph(&self.graph, &zing3d_viewer::ViewerOptions::default())
            .or_raise(Kind::Graph)
    }

    /// An object's points, world frame, metres: an `N x 3` float32 array filled straight from the
    /// graph's cloud (one copy, into numpy's memory).
    fn points<'py>(&self, py: Python<'py>, object_id: u64) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let cloud = self.object(object_id)?.cloud();
        let array = PyArray2::<f32>::zeros(py, [cloud.points.len(), 3], false);
        {
            let mut rw = array.readwrite();
            let out = rw.as_slice_mut().map_err(|e| error(Kind::Graph, e.to_string()))?;
            for (dst, p) in out.chunks_exact_mut(3).zip(&cloud.points) {
                dst.copy_from_slice(p.coords.as_slice());
            }
        }
        Ok(array)
    }

    /// An object's point colours, `N x 3` uint8 sRGB, or `None` when its cloud has none.
    fn colors<'py>(&self, py: Python<'py>, object_id: u64) -> PyResult<Option<Bound<'py, PyArray2<u8>>>> {
        let cloud = self.object(object_id)?.cloud();
        if !cloud.has_colors() {
            return Ok(None);
        }
        let array = PyArray2::<u8>::zeros(py, [cloud.colors.len(), 3], false);
        {
            let mut rw = array.readwrite();
            let out = rw.as_slice_mut().map_err(|e| error(Kind::Graph, e.to_string()))?;
            for (dst, c) in out.chunks_exact_mut(3).zip(&cloud.colors) {
                dst.copy_from_slice(c);
            }
        }
        Ok(Some(array))
    }

    /// Whether a traversability map is known (queries then give targets and paths).
    #[getter]
    fn has_map(&self) -> bool {
        !self.maps.is_empty()
    }

    /// Why there is no map, when there is none.
    #[getter]
    fn no_map(&self) -> Option<String> {
        self.no_map.clone()
    }

    /// A navigation query: the result as JSON (`zing3d query --json`).
    #[pyo3(signature = (text, pose = None, max = 8, robot_radius = None, vlm = None, sim_dataset = None, sim_noise = 1.0, sim_seed = 0))]
    fn query(
        &self,
        py: Python<'_>,
        text: &str,
        pose: Option<[f64; 3]>,
        max: usize,
        robot_radius: Option<f64>,
        vlm: Option<String>,
        sim_dataset: Option<PathBuf>,
        sim_noise: f64,
        sim_seed: u64,
    ) -> PyResult<String> {
        let pose = match pose {
            Some(p) if p.iter().all(|v| v.is_finite()) => {
                let p = Point3::new(p[0], p[1], p[2]);
                if p.coords.norm() > zing3d_geometry::MAX_TRANSLATION_M {
                    return Err(error(Kind::Argument, "pose: more than 1e5 m from the origin"));
                }
                Some(p)
            }
            Some(_) => return Err(error(Kind::Argument, "pose: three finite numbers x, y, z")),
            None => None,
        };
        let mut options = QueryOptions { max_kept: max, ..QueryOptions::default() };
        if let Some(r) = robot_radius {
            if !(r.is_finite() && r >= 0.0) {
                return Err(error(
                    Kind::Argument,
                    format!("robot_radius {r}: a distance in metres, 0 or more"),
                ));
            }
            options.robot_radius_m = r;
        }
        let maps = &self.maps[..];
        let choice = VlmChoice::for_query(vlm.as_deref(), sim_dataset, sim_noise, sim_seed)?;
        let result = py.detach(|| choice.answer(&self.graph, maps, text, pose.as_ref(), &options))?;
        serde_json::to_string(&result).or_raise(Kind::Query)
    }

    /// Scores the graph against a synthetic scene's exact truth (`truth.json` or its folder): the
    /// report as JSON (`zing3d eval --truth --json`).
    #[pyo3(signature = (truth, sim_chunk_precision = None))]
    fn evaluate_truth(
        &self,
        py: Python<'_>,
        truth: PathBuf,
        sim_chunk_precision: Option<f64>,
    ) -> PyResult<String> {
        let path = if truth.is_dir() { truth.join(zing3d_synth::TRUTH_FILE) } else { truth };
        let truth = zing3d_eval::SceneTruth::load(&path).or_raise(Kind::Eval)?;
        let mut report = py.detach(|| {
            zing3d_eval::evaluate_truth(&self.graph, &truth, &zing3d_eval::TruthEvalConfig::default())
        });
        report.sim_chunk_precision = sim_chunk_precision;
        serde_json::to_string(&report).or_raise(Kind::Eval)
    }

    /// Scores the graph against a reviewer inventory (`inventory.json`): the report as JSON.
    fn evaluate_inventory(&self, inventory: PathBuf) -> PyResult<String> {
        let inventory = zing3d_eval::Inventory::load(&inventory).or_raise(Kind::Eval)?;
        serde_json::to_string(&zing3d_eval::evaluate_inventory(&self.graph, &inventory)).or_raise(Kind::Eval)
    }

    fn __len__(&self) -> usize {
        self.graph.num_objects()
    }

    fn __repr__(&self) -> String {
        format!(
            "<zing3d._native.Graph: {} objects, {} rooms, {} relations>",
            self.graph.num_objects(),
            self.graph.num_rooms(),
            self.graph.num_live_relations()
        )
    }
}
