//! The committed JSON Schema of the 2D scene graph format matches the Rust types.
#![allow(clippy::unwrap_used)] // a test fails loudly on a broken fixture
//!
//! Regenerate with `ZING3D_UPDATE_SCHEMA=1 cargo test -p zing3d-scene2d --test it`.

use std::path::PathBuf;

#[test]
fn committed_schema_matches_the_types() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../docs/schema/scene_graph_2d.schema.json");
    let generated =
        format!("{}\n", serde_json::to_string_pretty(&zing3d_scene2d::scene_graph_2d_schema()).unwrap());
    if std::env::var_os("ZING3D_UPDATE_SCHEMA").is_some() {
        std::fs::write(&path, &generated).unwrap();
    }
    let committed = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("{}: {e}; run with ZING3D_UPDATE_SCHEMA=1 to write it", path.display()));
    assert!(
        committed == generated,
        "{} is out of date; run `ZING3D_UPDATE_SCHEMA=1 cargo test -p zing3d-scene2d --test it`",
        path.display()
    );
}
