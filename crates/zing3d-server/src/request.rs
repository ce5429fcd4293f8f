//! Checks of a session request that name other things: the frame budget against the chunk size, and
//! the session a new one continues (`POST /api/v1/sessions`, see `api.rs`).

use crate::Service;
use crate::api::{ApiResult, QUOTED_PATH_CHARS, clip};
use crate::body::SourceKind;
use crate::error::ApiError;
use crate::session::SessionState;

/// `frames_per_call`: `"all"` or a count from 1 to the chunk size.
pub(crate) fn frames_per_call(
    v: &serde_json::Value,
    chunk_size: usize,
) -> Result<zing3d_pipeline::FramesPerCall, String> {
    let parsed = match v {
        serde_json::Value::String(s) => zing3d_pipeline::FramesPerCall::parse(s),
        serde_json::Value::Number(n) => n
            .as_u64()
            .and_then(|k| usize::try_from(k).ok())
            .filter(|&k| k > 0)
            .map(zing3d_pipeline::FramesPerCall::Budget)
            .ok_or_else(|| format!("frames_per_call must be \"all\" or a positive count, not {n}")),
        other => Err(format!("frames_per_call must be \"all\" or a positive count, not {other}")),
    }?;
    match parsed {
        zing3d_pipeline::FramesPerCall::Budget(k) if k > chunk_size => {
            Err(format!("frames_per_call {k} exceeds chunk_size {chunk_size}"))
        }
        p => Ok(p),
    }
}

/// The session a new one continues: it exists, maps no more (done, or failed with the chunks before
/// the failure), and has the same up axis.
pub(crate) fn continued(
    service: &Service,
    id: Option<&str>,
    world_up: [f64; 3],
) -> ApiResult<Option<String>> {
    let Some(id) = id else { return Ok(None) };
    let other = service.session(id).ok_or_else(|| {
        ApiError::not_found(format!("no session {:?} to continue", clip(id, QUOTED_PATH_CHARS)))
    })?;
    if !matches!(other.spec.source.kind(), SourceKind::Frames | SourceKind::Dataset) {
        return Err(ApiError::conflict(format!(
            "session {id} maps no frames: a session continues a mapped one"
        )));
    }
    if !matches!(other.state(), SessionState::Done | SessionState::Failed) {
        return Err(ApiError::conflict(format!(
            "session {id} is {}: a session continues one that is done mapping",
            other.state().name()
        )));
    }
    let (a, b) = (other.spec.world_up, world_up);
    let norm = |v: [f64; 3]| {
        let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        v.map(|x| x / n)
    };
    let (a, b) = (norm(a), norm(b));
    if (0..3).any(|k| (a[k] - b[k]).abs() > 1e-6) {
        return Err(ApiError::unprocessable(format!(
            "world_up {b:?} differs from the continued session's {a:?}: both visits must share one world frame"
        )));
    }
    Ok(Some(id.to_owned()))
}
