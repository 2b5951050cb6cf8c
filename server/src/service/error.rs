//! What a request that cannot be served answers: a typed error (the protocol's `ErrorCode`) with
//! a message that names what was wrong and where. The message is the client's to read, so it is
//! bounded (a rig with 100k problems does not become a 5 MB reply) and never carries the content
//! of a file the client named.
use relit_proto::pb::{self, envelope::Body, Envelope, ErrorCode};

/// The longest message sent back, in bytes; longer ones are cut at a character boundary and say
/// how much was left out. 8 KiB holds the 20 problems a rig error lists with their positions.
pub const MAX_MESSAGE: usize = 8 << 10;

#[derive(Debug, Clone, PartialEq)]
pub struct ServiceError {
    pub code: ErrorCode,
    pub message: String,
}

impl std::fmt::Display for ServiceError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}", self.code.as_str_name(), self.message)
    }
}

impl std::error::Error for ServiceError {}

impl ServiceError {
    pub fn new(code: ErrorCode, message: impl Into<String>) -> ServiceError {
        ServiceError { code, message: bounded(message.into()) }
    }
    pub fn internal(m: impl Into<String>) -> ServiceError {
        ServiceError::new(ErrorCode::Internal, m)
    }
    pub fn path(m: impl Into<String>) -> ServiceError {
        ServiceError::new(ErrorCode::Path, m)
    }
    pub fn bad_input(m: impl Into<String>) -> ServiceError {
        ServiceError::new(ErrorCode::BadInput, m)
    }
    pub fn bad_rig(m: impl Into<String>) -> ServiceError {
        ServiceError::new(ErrorCode::BadRig, m)
    }
    pub fn no_session(session: u64) -> ServiceError {
        ServiceError::new(ErrorCode::NoSession, format!("no session {session} on this connection"))
    }
    pub fn unexpected(m: impl Into<String>) -> ServiceError {
        ServiceError::new(ErrorCode::Unexpected, m)
    }
    pub fn busy(m: impl Into<String>) -> ServiceError {
        ServiceError::new(ErrorCode::Busy, m)
    }
    pub fn auth(m: impl Into<String>) -> ServiceError {
        ServiceError::new(ErrorCode::Auth, m)
    }
    /// The session's render thread is gone (it panicked or the session is closing).
    pub fn render_stopped() -> ServiceError {
        ServiceError::internal("the session's render thread has stopped")
    }

    /// The error as the reply to request `request_id`.
    pub fn envelope(&self, request_id: u64) -> Envelope {
        Envelope { request_id, body: Some(Body::Error(pb::Error { code: self.code as i32, message: self.message.clone() })) }
    }
}

/// `m` cut to [`MAX_MESSAGE`] bytes.
fn bounded(mut m: String) -> String {
    if m.len() <= MAX_MESSAGE {
        return m;
    }
    let total = m.len();
    let mut cut = MAX_MESSAGE - 64;
    while !m.is_char_boundary(cut) {
        cut -= 1;
    }
    m.truncate(cut);
    m.push_str(&format!(" ... ({} more bytes of this message left out)", total - cut));
    m
}

pub type Result<T> = std::result::Result<T, ServiceError>;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn long_messages_are_cut_and_say_so() {
        let e = ServiceError::bad_rig("é".repeat(20_000));
        assert!(e.message.len() <= MAX_MESSAGE, "{}", e.message.len());
        assert!(e.message.ends_with("more bytes of this message left out)"), "{}", &e.message[e.message.len() - 80..]);
        assert_eq!(ServiceError::bad_rig("short").message, "short");
    }
}
