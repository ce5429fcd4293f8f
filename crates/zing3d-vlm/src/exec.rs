//! Waiting for one backend call from synchronous code.
//!
//! With the `http` feature the network backends need tokio's reactor, so a call is driven by a
//! current-thread tokio runtime. Without it no backend needs a reactor (replays, simulators, local
//! test doubles), and a call is driven on the calling thread with a waker that unparks it: no runtime
//! and no HTTP stack are compiled.

use std::future::Future;

#[cfg(feature = "http")]
use crate::error::Error;
use crate::error::Result;

/// Drives `fut` to completion on the calling thread.
///
/// # Errors
/// [`Error::Runtime`] when the async runtime cannot start (only with the `http` feature).
///
/// # Panics
/// With the `http` feature, when called from inside a tokio runtime (tokio refuses to block there).
#[cfg(feature = "http")]
pub(crate) fn block_on<F: Future>(fut: F) -> Result<F::Output> {
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .map_err(|e| Error::Runtime(e.to_string()))?;
    Ok(runtime.block_on(fut))
}

/// Drives `fut` to completion on the calling thread.
///
/// # Errors
/// None without the `http` feature (the signature matches the one with it).
#[cfg(not(feature = "http"))]
pub(crate) fn block_on<F: Future>(fut: F) -> Result<F::Output> {
    use std::sync::Arc;
    use std::task::{Context, Poll, Wake, Waker};
    use std::thread::Thread;

    /// Wakes the blocked thread.
    struct Unpark(Thread);
    impl Wake for Unpark {
        fn wake(self: Arc<Self>) {
            self.0.unpark();
        }
    }
    let waker = Waker::from(Arc::new(Unpark(std::thread::current())));
    let mut cx = Context::from_waker(&waker);
    let mut fut = std::pin::pin!(fut);
    loop {
        match fut.as_mut().poll(&mut cx) {
            Poll::Ready(out) => return Ok(out),
            Poll::Pending => std::thread::park(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_future_that_is_woken_later_completes() {
        // Ready on the second poll, after waking its own waker (as a channel would).
        let mut polled = false;
        let fut = std::future::poll_fn(move |cx| {
            if polled {
                std::task::Poll::Ready(7)
            } else {
                polled = true;
                cx.waker().wake_by_ref();
                std::task::Poll::Pending
            }
        });
        assert_eq!(block_on(fut).ok(), Some(7));
    }
}
