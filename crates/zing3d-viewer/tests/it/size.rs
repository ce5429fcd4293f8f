//! Page size for a graph of typical size, with and without clouds.

use zing3d_graph::SaveOptions;
use zing3d_viewer::{ViewerOptions, viewer_html};

use crate::fixture::many;

#[test]
fn page_size_for_fifty_objects_stays_small() {
    let mb = |n: usize| n as f64 / 1e6;
    let bare = many(50, 0).to_json_string(&SaveOptions::default()).expect("serializes");
    let page = viewer_html(&bare, &ViewerOptions::default()).expect("page");
    println!("50 objects, no clouds: graph.json {:.2} MB, page {:.2} MB", mb(bare.len()), mb(page.len()));
    assert!(page.len() < 1_000_000, "the page is three.js (~770 kB) plus a little: {} bytes", page.len());

    // 50 objects of 4096 points = 204,800 points, capped at the default 200,000.
    let graph = many(50, 4096);
    let points: usize = graph.objects().map(|(_, n)| n.cloud().len()).sum();
    assert_eq!(points, 50 * 4096, "no point lost to the graph's voxel grid");
    let clouds = graph.to_json_string(&SaveOptions::default()).expect("serializes");
    let page = viewer_html(&clouds, &ViewerOptions::default()).expect("page");
    println!(
        "50 objects x 4096 points (200,000 shown): graph.json {:.2} MB, page {:.2} MB",
        mb(clouds.len()),
        mb(page.len())
    );
    assert!(page.len() < 6_000_000, "{} bytes", page.len());
    if let Some(dir) = std::env::var_os("ZING3D_VIEWER_SHOT_DIR") {
        std::fs::create_dir_all(&dir).expect("shot dir");
        std::fs::write(std::path::Path::new(&dir).join("viewer-50-objects.html"), &page)
            .expect("page written");
    }
    let small = ViewerOptions { max_cloud_points: 20_000, ..ViewerOptions::default() };
    let page = viewer_html(&clouds, &small).expect("page");
    println!("50 objects, clouds capped at 20,000 points: page {:.2} MB", mb(page.len()));
    assert!(page.len() < 1_500_000, "{} bytes", page.len());
}
