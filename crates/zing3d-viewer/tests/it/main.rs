//! Integration tests of zing3d-viewer: pages built from fixture graphs, checked for size and in a real
//! headless Chromium (`browser.rs`; needs Debian's `chromium`, or `ZING3D_SKIP_BROWSER_TESTS=1`), and the
//! live page with the view models a server sends it (`live.rs`), and in Chromium against a fake of the
//! server's API (`live_page.rs`).

mod browser;
mod fixture;
mod live;
mod live_page;
mod size;
