//! The viewer crate's error type.

use zing3d_graph::GraphError;

/// Errors raised while turning a scene graph into a viewer page.
#[derive(Debug, thiserror::Error)]
pub enum ViewerError {
    /// The input is not a zing3d scene graph: not JSON at all, or its `format` field is missing or wrong.
    #[error(
        "not a zing3d scene graph (expected the graph.json written by zing3d, with \"format\": \
         \"zing3d-scene-graph\"): {reason}"
    )]
    NotASceneGraph {
        /// What was found instead.
        reason: String,
    },
    /// A zing3d scene graph that cannot be read: a version this build does not know, or inconsistent
    /// content (duplicate ids, edges to missing objects, fields of the wrong type, ...).
    #[error("cannot show the scene graph: {0}")]
    Graph(GraphError),
    /// Bad [`crate::ViewerOptions`].
    #[error("invalid viewer options: {0}")]
    Options(String),
    /// The page's data could not be encoded (not expected: the view model is plain data).
    #[error("cannot encode the viewer data: {0}")]
    Encode(#[from] serde_json::Error),
}

impl From<GraphError> for ViewerError {
    fn from(e: GraphError) -> Self {
        match e {
            GraphError::WrongFormat { found } => ViewerError::NotASceneGraph {
                reason: match found {
                    Some(f) => format!("its format is {f:?}"),
                    None => "it has no \"format\" field".to_owned(),
                },
            },
            GraphError::Json(j) if j.is_syntax() || j.is_eof() => {
                ViewerError::NotASceneGraph { reason: format!("it is not valid JSON ({j})") }
            }
            other => ViewerError::Graph(other),
        }
    }
}

/// Result alias for this crate.
pub type Result<T, E = ViewerError> = std::result::Result<T, E>;
