//! The traversability map beside a graph: where it is (`map.yaml` or the one the building names),
//! reading it with its files confined to their folders, and writing it from the engine's structure.
//! A building of several storeys has a map per storey (`map_<floor>.yaml`, named by its floor node)
//! besides `map.yaml` (the lowest storey's, for readers of one map).

use std::path::{Path, PathBuf};

use zing3d_graph::SceneGraph;
use zing3d_mapping::Mapper;

use crate::error::{PipelineError, Result};
use crate::write_atomic;

/// The traversability map's YAML file, beside graph.json (its image is `map.pgm`).
pub const MAP_YAML: &str = "map.yaml";

/// Where the traversability map of a graph file is: the map its building names (relative to the
/// graph file, as `build` writes it), else [`MAP_YAML`] beside it.
pub fn map_path_beside(graph_path: &Path, graph: &SceneGraph) -> PathBuf {
    graph_path.with_file_name(graph.building().map.as_deref().unwrap_or(MAP_YAML))
}

/// Reads a traversability map: its YAML file (ROS `map_server`) and the image that file names,
/// beside it.
///
/// # Errors
/// [`PipelineError::Io`] when a file does not read; [`PipelineError::Map`] when the YAML names no
/// image or the map is malformed.
pub fn read_map(yaml_path: &Path) -> Result<zing3d_query::OccupancyMap> {
    read_map_files(yaml_path, false)
}

/// Reads the traversability map of a graph file ([`map_path_beside`]) with its files kept beside
/// the graph: the YAML must resolve (links followed, `..` removed) inside the graph file's folder,
/// and the image it names inside the YAML's folder. `Ok(None)` when there is no map file.
///
/// # Errors
/// As [`read_map`], and [`PipelineError::Map`] for a file outside its folder.
pub fn read_map_beside(graph_path: &Path, graph: &SceneGraph) -> Result<Option<zing3d_query::OccupancyMap>> {
    let yaml_path = map_path_beside(graph_path, graph);
    if !yaml_path.is_file() {
        return Ok(None);
    }
    let folder = folder_of(graph_path);
    let yaml_path = resolve_inside(&yaml_path, &folder, "the graph file's")?;
    read_map_files(&yaml_path, true).map(Some)
}

/// The folder a file is in (`.` for a bare file name).
fn folder_of(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// `path` resolved, which must lie inside `folder` resolved (`whose` names the folder in the error).
fn resolve_inside(path: &Path, folder: &Path, whose: &str) -> Result<PathBuf> {
    let outside = |message: String| PipelineError::Map { path: path.to_path_buf(), message };
    let folder = folder.canonicalize().map_err(|e| PipelineError::io("resolve", folder, e))?;
    let resolved = path.canonicalize().map_err(|e| PipelineError::io("resolve", path, e))?;
    if !resolved.starts_with(&folder) {
        return Err(outside(format!(
            "it resolves to {}, outside {whose} folder {} (a `..`, an absolute path or a link leads out of it)",
            resolved.display(),
            folder.display()
        )));
    }
    Ok(resolved)
}

/// Reads a map's YAML and its image; with `confined` the image must lie inside the YAML's folder.
fn read_map_files(yaml_path: &Path, confined: bool) -> Result<zing3d_query::OccupancyMap> {
    let yaml = std::fs::read_to_string(yaml_path).map_err(|e| PipelineError::io("read", yaml_path, e))?;
    let map_error = |message: String| PipelineError::Map { path: yaml_path.to_path_buf(), message };
    let image = yaml
        .lines()
        .find_map(|l| l.strip_prefix("image:").map(|v| v.trim().to_string()))
        .ok_or_else(|| map_error("it names no image".into()))?;
    let mut pgm_path = yaml_path.with_file_name(image);
    if confined {
        pgm_path = resolve_inside(&pgm_path, &folder_of(yaml_path), "the map file's")?;
    }
    let pgm = std::fs::File::open(&pgm_path).map_err(|e| PipelineError::io("open", &pgm_path, e))?;
    zing3d_query::OccupancyMap::read(&yaml, pgm).map_err(|e| map_error(e.to_string()))
}

/// The maps of every storey of a graph file: the map each floor names (relative to the graph file,
/// kept inside its folder), in floor order; with no floor naming one, the one map of
/// [`read_map_beside`] (or none).
///
/// # Errors
/// As [`read_map_beside`], for any storey's map.
pub fn read_maps_beside(graph_path: &Path, graph: &SceneGraph) -> Result<Vec<zing3d_query::OccupancyMap>> {
    let named: Vec<&str> = graph.floors().iter().filter_map(|f| f.map.as_deref()).collect();
    if named.len() < 2 {
        return Ok(read_map_beside(graph_path, graph)?.into_iter().collect());
    }
    let folder = folder_of(graph_path);
    named
        .into_iter()
        .map(|name| {
            let yaml_path = resolve_inside(&graph_path.with_file_name(name), &folder, "the graph file's")?;
            read_map_files(&yaml_path, true)
        })
        .collect()
}

/// A step the robot drives over (a threshold, a rug's edge), metres above the floor.
pub const MAP_STEP_M: f64 = 0.1;
/// What is at most this high above the floor blocks the robot, metres: a mobile base with a sensor
/// mast; a table top at 0.75 m blocks it, a lamp's shade at 1.6 m does not.
pub const MAP_ROBOT_HEIGHT_M: f64 = 1.2;

/// The traversability map of the engine's structure model, as `build` writes it (cells of
/// [`MAP_STEP_M`], obstacles up to [`MAP_ROBOT_HEIGHT_M`]); `Err(why)` when there is none (no floor was
/// seen, or the floor seen gives no map).
pub fn map_of(mapper: &Mapper) -> std::result::Result<zing3d_query::OccupancyMap, String> {
    map_on(mapper, 0)
}

/// The traversability map of every storey the engine's structure model knows, lowest first (one
/// for a building of one storey); `Err(why)` as [`map_of`] when the lowest has none. A storey above
/// it without a map ends the list.
pub fn maps_of(mapper: &Mapper) -> std::result::Result<Vec<zing3d_query::OccupancyMap>, String> {
    let mut maps = vec![map_of(mapper)?];
    for k in 1..mapper.structure().storeys().len() {
        match map_on(mapper, k) {
            Ok(map) => maps.push(map),
            Err(_) => break,
        }
    }
    Ok(maps)
}

/// The map of storey `k`.
fn map_on(mapper: &Mapper, k: usize) -> std::result::Result<zing3d_query::OccupancyMap, String> {
    let Some(t) = mapper.structure().traversability_on(k, MAP_STEP_M, MAP_ROBOT_HEIGHT_M) else {
        return Err(
            "no floor was seen (the structure model found no horizontal surface of 3 m^2 below every camera): \
             `zing3d query` chooses goals without navigation targets or paths"
                .into(),
        );
    };
    zing3d_query::OccupancyMap::from_traversability(&t, mapper.graph().config().world_up)
        .map_err(|e| format!("the floor seen gives no map: {e}"))
}

/// Writes `map.pgm` + `map.yaml` (ROS `map_server`) from the engine's structure model, and with
/// several storeys `map_<floor>.pgm` + `map_<floor>.yaml` for each; names each storey's map on its
/// floor node and the lowest's on the building. `Ok(Err(why))` when there is none to write (no floor
/// was seen).
pub(crate) fn write_map(mapper: &mut Mapper, out_dir: &Path) -> Result<std::result::Result<PathBuf, String>> {
    let maps = match maps_of(mapper) {
        Ok(maps) => maps,
        Err(why) => return Ok(Err(why)),
    };
    let write = |map: &zing3d_query::OccupancyMap, stem: &str| -> Result<String> {
        let (pgm_name, yaml_name) = (format!("{stem}.pgm"), format!("{stem}.yaml"));
        let mut pgm = Vec::new();
        map.write_pgm(&mut pgm).map_err(|e| PipelineError::Checkpoint {
            path: out_dir.join(&pgm_name),
            message: e.to_string(),
        })?;
        write_atomic(&out_dir.join(&pgm_name), &pgm)?;
        write_atomic(&out_dir.join(&yaml_name), map.yaml(&pgm_name).as_bytes())?;
        Ok(yaml_name)
    };
    let lowest = write(&maps[0], "map")?;
    let mut names = vec![lowest.clone()];
    if maps.len() > 1 {
        names = maps.iter().enumerate().map(|(k, m)| write(m, &format!("map_{k}"))).collect::<Result<_>>()?;
    }
    let graph = mapper.graph_mut();
    graph.building_mut().map = Some(lowest);
    let mut floors = graph.floors().to_vec();
    for (f, name) in floors.iter_mut().zip(names) {
        f.map = Some(name);
    }
    let stairs = graph.stairs().to_vec();
    graph.set_floor_layer(floors, stairs)?;
    Ok(Ok(out_dir.join(MAP_YAML)))
}
