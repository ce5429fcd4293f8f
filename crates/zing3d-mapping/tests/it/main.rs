//! The engine on real frames: the 7-Scenes red kitchen (grounding and lifting of hand-written
//! boxes). The living room, run on replayed VLM answers, is tested in zing3d-pipeline (`engine.rs`):
//! replaying answers needs the VLM layer, which the engine does not depend on.
#![allow(clippy::unwrap_used)] // a test or bench fails loudly on a broken fixture

mod redkitchen;

pub(crate) use zing3d_testdata::data_dir;
