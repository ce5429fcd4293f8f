//! `GET .../events`: Server-Sent Events of a session's changes and progress. A subscriber first gets
//! the progress and one `change` per version after the one it has (from the log), then live ones; one
//! that falls behind catches up from the log; the stream of a session that is over (or deleted) ends
//! once its backlog is sent. Subscribers are counted and capped (`max_event_clients`).

use std::collections::{HashMap, VecDeque};
use std::convert::Infallible;
use std::sync::Arc;
use std::sync::atomic::Ordering;

use axum::extract::{Path as UrlPath, Query, State};
use axum::http::HeaderMap;
use axum::response::sse::{Event as SseEvent, KeepAlive, Sse};
use futures_util::Stream;
use serde::Serialize;

use crate::Service;
use crate::api::{blocking, session_of, since_of};
use crate::error::ApiError;
use crate::session::{Event, Session, SessionState};

/// Counts a subscriber while its stream lives.
struct Subscriber {
    service: Arc<Service>,
}

impl Drop for Subscriber {
    fn drop(&mut self) {
        self.service.metrics().event_clients.fetch_sub(1, Ordering::Relaxed);
    }
}

struct StreamState {
    session: Arc<Session>,
    rx: tokio::sync::broadcast::Receiver<Event>,
    backlog: VecDeque<SseEvent>,
    last: u64,
    _subscriber: Subscriber,
}

/// An event whose data is `payload`'s JSON.
fn sse_json(event: &str, payload: &impl Serialize) -> SseEvent {
    let e = SseEvent::default().event(event);
    match serde_json::to_string(payload) {
        Ok(data) => e.data(data),
        Err(err) => {
            tracing::error!("cannot encode a {event} event: {err}");
            e.comment("this event could not be encoded")
        }
    }
}

fn change_event(payload: &crate::body::ChangeEvent) -> SseEvent {
    sse_json("change", payload).id(payload.version.to_string())
}

pub(crate) async fn events(
    State(service): State<Arc<Service>>,
    UrlPath(id): UrlPath<String>,
    Query(q): Query<HashMap<String, String>>,
    headers: HeaderMap,
) -> Result<Sse<impl Stream<Item = Result<SseEvent, Infallible>>>, ApiError> {
    let session = session_of(&service, &id)?;
    let max_clients = service.config().limits.max_event_clients;
    if service.metrics().event_clients.load(Ordering::Relaxed) >= max_clients as i64 {
        service.metrics().overloaded.fetch_add(1, Ordering::Relaxed);
        return Err(ApiError::unavailable(format!(
            "the server has its most event subscribers ({max_clients}); poll .../changes?since=V instead"
        )));
    }
    // Subscribe first, then read the log: no version falls between the two.
    let rx = session.subscribe();
    let current = session.published().version;
    let since = since_of(&q, Some(&headers))?.unwrap_or(current).min(current);
    let s = Arc::clone(&session);
    let (summary, backlog_events) =
        blocking(move || Ok((s.summary(), s.change_events(since, current)))).await?;
    let mut backlog: VecDeque<SseEvent> = VecDeque::from([sse_json("progress", &summary)]);
    let mut last = since;
    for payload in &backlog_events {
        backlog.push_back(change_event(payload));
        last = payload.version;
    }
    service.metrics().event_clients.fetch_add(1, Ordering::Relaxed);
    let state =
        StreamState { session, rx, backlog, last, _subscriber: Subscriber { service: Arc::clone(&service) } };
    let stream = futures_util::stream::unfold(state, |mut st| async move {
        loop {
            if let Some(e) = st.backlog.pop_front() {
                return Some((Ok(e), st));
            }
            // A session that is over changes no more: its stream ends once its backlog is sent (its
            // last progress event says so), rather than staying open for ever.
            if st.session.is_deleted()
                || matches!(
                    st.session.state(),
                    SessionState::Done | SessionState::Failed | SessionState::ReadOnly
                )
            {
                return None;
            }
            match st.rx.recv().await {
                Ok(Event::Change(v, payload)) if v > st.last => {
                    st.last = v;
                    return Some((Ok(change_event(&payload)), st));
                }
                Ok(Event::Change(..)) => {}
                Ok(Event::Progress(p)) => return Some((Ok(sse_json("progress", &*p)), st)),
                Err(tokio::sync::broadcast::error::RecvError::Lagged(_)) => {
                    // Fell behind: catch up from the log, in order.
                    let current = st.session.published().version;
                    let s = Arc::clone(&st.session);
                    let since = st.last;
                    let caught = tokio::task::spawn_blocking(move || s.change_events(since, current)).await;
                    if let Ok(list) = caught {
                        for payload in list {
                            st.backlog.push_back(change_event(&payload));
                            st.last = payload.version;
                        }
                    }
                }
                Err(tokio::sync::broadcast::error::RecvError::Closed) => return None,
            }
        }
    });
    Ok(Sse::new(stream).keep_alive(KeepAlive::default()))
}
