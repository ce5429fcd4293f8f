//! Support shared by the fuzz targets.
//!
//! Every target installs [`LimitedAlloc`] as its global allocator (through
//! [`limited_alloc!`]): libFuzzer's `-malloc_limit_mb` only works when a sanitizer runtime
//! provides malloc hooks, which stable Rust cannot link, so this allocator enforces the limit
//! itself. A single allocation over the limit prints its size and a backtrace and aborts, which
//! libFuzzer reports as a crash and saves the input (look for `single allocation of` in the log).
//! The limit is read from `-malloc_limit_mb=` (or else `-rss_limit_mb=`) on the command line by
//! [`init`]; it is 512 MiB until then.

#![deny(unsafe_op_in_unsafe_fn)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::io::Write as _;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// Bytes one allocation may take (0: no limit).
static LIMIT_BYTES: AtomicUsize = AtomicUsize::new(512 << 20);
/// Set while a report is being written, so that its own allocations are not checked.
static REPORTING: AtomicBool = AtomicBool::new(false);

/// The system allocator with a cap on the size of one allocation.
#[derive(Debug)]
pub struct LimitedAlloc;

impl LimitedAlloc {
    #[inline]
    fn check(size: usize) {
        let limit = LIMIT_BYTES.load(Ordering::Relaxed);
        if limit != 0 && size > limit && !REPORTING.swap(true, Ordering::SeqCst) {
            over_limit(size, limit);
        }
    }
}

#[cold]
#[inline(never)]
fn over_limit(size: usize, limit: usize) -> ! {
    let mut err = std::io::stderr().lock();
    let _ = writeln!(
        err,
        "==zing3d-fuzz== out-of-memory: single allocation of {size} bytes ({} MiB) exceeds the \
         malloc limit of {} MiB",
        size >> 20,
        limit >> 20
    );
    let _ = writeln!(err, "{}", std::backtrace::Backtrace::force_capture());
    let _ = err.flush();
    std::process::abort();
}

// SAFETY: every method forwards to `System` with the caller's arguments unchanged; the check
// only reads an atomic and, past the limit, aborts the process.
#[allow(unsafe_code)]
unsafe impl GlobalAlloc for LimitedAlloc {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        Self::check(layout.size());
        // SAFETY: forwarded as is.
        unsafe { System.alloc(layout) }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        Self::check(layout.size());
        // SAFETY: forwarded as is.
        unsafe { System.alloc_zeroed(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: forwarded as is.
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        Self::check(new_size);
        // SAFETY: forwarded as is.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

/// Declares [`LimitedAlloc`] as the target's global allocator.
#[macro_export]
macro_rules! limited_alloc {
    () => {
        #[global_allocator]
        static GLOBAL: $crate::LimitedAlloc = $crate::LimitedAlloc;
    };
}

/// Reads the allocation limit from libFuzzer's command line (`-malloc_limit_mb=N`, else
/// `-rss_limit_mb=N`, as libFuzzer does), and `ZING3D_FUZZ_DEBUG` from the environment. Call from
/// the target's `init`.
pub fn init() {
    DEBUG.store(std::env::var_os("ZING3D_FUZZ_DEBUG").is_some(), Ordering::Relaxed);
    // libfuzzer-sys's hook aborts at every panic, before unwinding. zing3d catches panics of the
    // third-party image decoders (not panic-free on malformed data) and makes them the file's error,
    // so a panic inside a registry crate is let unwind: caught by zing3d it is an error, uncaught it
    // reaches libfuzzer-sys's own catch, which aborts and records the crash as before.
    let abort_hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let in_dependency = info.location().is_some_and(|l| l.file().contains("/.cargo/registry/"));
        if !in_dependency {
            abort_hook(info);
        }
    }));
    let mut malloc_mb = None;
    let mut rss_mb = None;
    for arg in std::env::args() {
        if let Some(v) = arg.strip_prefix("-malloc_limit_mb=") {
            malloc_mb = v.parse::<usize>().ok();
        } else if let Some(v) = arg.strip_prefix("-rss_limit_mb=") {
            rss_mb = v.parse::<usize>().ok();
        }
    }
    if let Some(mb) = malloc_mb.filter(|&m| m > 0).or(rss_mb) {
        LIMIT_BYTES.store(mb.saturating_mul(1 << 20), Ordering::Relaxed);
    }
}

/// The input as text, as a model answer or a file would be read: invalid UTF-8 is replaced.
#[must_use]
pub fn text(data: &[u8]) -> std::borrow::Cow<'_, str> {
    String::from_utf8_lossy(data)
}

/// Set by [`init`] when `ZING3D_FUZZ_DEBUG` is set: targets then print what each input gave.
static DEBUG: AtomicBool = AtomicBool::new(false);

/// Whether `ZING3D_FUZZ_DEBUG` was set at start-up.
#[must_use]
pub fn debug_enabled() -> bool {
    DEBUG.load(Ordering::Relaxed)
}

/// With `ZING3D_FUZZ_DEBUG` set, prints `what` and whether the result is `Ok` or its error, to check
/// what a seed reaches (`ZING3D_FUZZ_DEBUG=1 fuzz/target/<triple>/release/<target> <file>...`).
pub fn report<T, E: std::fmt::Debug>(what: impl std::fmt::Display, result: &Result<T, E>) {
    if debug_enabled() {
        match result {
            Ok(_) => eprintln!("{what}: ok"),
            Err(e) => eprintln!("{what}: error: {e:?}"),
        }
    }
}
