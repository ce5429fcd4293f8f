//! `zing3d serve` with its clients: the Python example client and the live viewer page in headless
//! Chromium.
