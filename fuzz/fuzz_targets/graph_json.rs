//! Scene-graph files: `SceneGraph::from_json_str` on arbitrary text; a graph that loads is saved
//! again (`to_json_string`, with and without clouds) and exported as GraphML, node-link JSON, DOT
//! and PLY, none of which may fail or panic. A saved graph must load again.
#![no_main]

use libfuzzer_sys::fuzz_target;
use zing3d_graph::{ExportOptions, PlyColorMode, PlyEncoding, PlyOptions, SaveOptions, SceneGraph};

zing3d_fuzz::limited_alloc!();

fuzz_target!(init: zing3d_fuzz::init(), |data: &[u8]| {
    let text = zing3d_fuzz::text(data);
    let loaded = SceneGraph::from_json_str(&text);
    zing3d_fuzz::report("from_json_str", &loaded);
    let Ok(graph) = loaded else {
        return;
    };
    let saved = graph
        .to_json_string(&SaveOptions { include_clouds: true, pretty: false })
        .expect("a loaded graph saves");
    SceneGraph::from_json_str(&saved).expect("a saved graph loads again");
    let _ = graph.to_json_string(&SaveOptions { include_clouds: false, pretty: true }).expect("saves");

    for options in [ExportOptions { include_contradicted: false }, ExportOptions { include_contradicted: true }] {
        let mut out = Vec::new();
        graph.write_graphml(&mut out, &options).expect("GraphML export");
        let _ = graph.node_link_json(&options);
        out.clear();
        graph.write_node_link_json(&mut out, &options).expect("node-link export");
        out.clear();
        graph.write_dot(&mut out, &options).expect("DOT export");
    }
    for (color_mode, encoding, include_boxes) in [
        (PlyColorMode::PerObject, PlyEncoding::BinaryLittleEndian, true),
        (PlyColorMode::Original, PlyEncoding::Ascii, false),
    ] {
        let mut out = Vec::new();
        graph
            .write_ply(&mut out, &PlyOptions { color_mode, include_boxes, encoding })
            .expect("PLY export");
    }
});
