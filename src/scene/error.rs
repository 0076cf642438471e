//! Errors with a location: every problem in a scene names the file, line and column.

use std::fmt;
use std::sync::Arc;

#[derive(Clone, Debug)]
pub struct Loc {
    pub file: Arc<str>,
    pub line: u32,
    pub col: u32,
}

impl fmt::Display for Loc {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}:{}", self.file, self.line, self.col)
    }
}

#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    #[error("{loc}: {msg}")]
    At { loc: Loc, msg: String },
    #[error("{0}")]
    Msg(String),
}

impl SceneError {
    pub fn at(loc: &Loc, msg: impl Into<String>) -> SceneError {
        SceneError::At { loc: loc.clone(), msg: msg.into() }
    }
}

pub type Result<T> = std::result::Result<T, SceneError>;
