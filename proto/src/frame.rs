//! Length-prefixed framing: `u32` big-endian payload length, then a protobuf `Envelope`.
//! Decoding checks the length against a maximum before reading (or allocating for) the
//! payload, so a hostile peer cannot make the reader buffer gigabytes.
use prost::Message;
use tokio::io::{AsyncRead, AsyncReadExt, AsyncWrite, AsyncWriteExt};

use crate::pb::Envelope;

/// The protocol version this build speaks (Hello.protocol_version).
pub const PROTOCOL_VERSION: u32 = 1;

/// Default maximum payload: a 4K RGBA16F frame is 64 MiB.
pub const DEFAULT_MAX_FRAME: usize = 64 << 20;

#[derive(Debug, thiserror::Error)]
pub enum FrameError {
    #[error("frame of {len} bytes is over the maximum of {max}")]
    TooLarge { len: usize, max: usize },
    #[error("connection closed in the middle of a frame ({got} of {want} bytes)")]
    Truncated { want: usize, got: usize },
    #[error("empty frame (a frame carries one Envelope)")]
    Empty,
    #[error("frame is not a relit Envelope: {0}")]
    Decode(String),
    /// A well-formed Envelope with no message this build knows (a newer peer's type): the
    /// framing is intact, so a reader can answer and go on.
    #[error("request {request_id}: unknown message type (the envelope carries no message this build knows)")]
    UnknownMessage { request_id: u64 },
    #[error("no frame began within {0:?} (idle connection)")]
    Idle(std::time::Duration),
    #[error("no complete frame within {0:?} of its first byte")]
    Stalled(std::time::Duration),
    #[error("connection: {0}")]
    Io(#[from] std::io::Error),
}

/// The frame for `env`: length prefix and payload in one buffer (one write, see README).
pub fn encode(env: &Envelope) -> Vec<u8> {
    let len = env.encoded_len();
    let mut out = Vec::with_capacity(4 + len);
    out.extend_from_slice(&(len as u32).to_be_bytes());
    env.encode(&mut out).expect("a Vec grows as needed");
    out
}

/// Decodes the first frame of `buf`: `Ok(None)` if `buf` holds only part of it, else the
/// envelope and how many bytes it took.
pub fn decode(buf: &[u8], max: usize) -> Result<Option<(Envelope, usize)>, FrameError> {
    if buf.len() < 4 {
        return Ok(None);
    }
    let len = u32::from_be_bytes([buf[0], buf[1], buf[2], buf[3]]) as usize;
    check_len(len, max)?;
    if buf.len() < 4 + len {
        return Ok(None);
    }
    Ok(Some((payload_envelope(&buf[4..4 + len])?, 4 + len)))
}

fn check_len(len: usize, max: usize) -> Result<(), FrameError> {
    if len == 0 {
        return Err(FrameError::Empty);
    }
    if len > max {
        return Err(FrameError::TooLarge { len, max });
    }
    Ok(())
}

/// What a frame's buffer starts at before its bytes arrive.
const INITIAL_BUFFER: usize = 64 << 10;

/// Reads one frame. `Ok(None)` on a clean end of stream between frames.
pub async fn read_frame<R: AsyncRead + Unpin>(r: &mut R, max: usize) -> Result<Option<Envelope>, FrameError> {
    let mut prefix = [0u8; 4];
    let mut got = 0;
    while got < 4 {
        let n = r.read(&mut prefix[got..]).await?;
        if n == 0 {
            return if got == 0 { Ok(None) } else { Err(FrameError::Truncated { want: 4, got }) };
        }
        got += n;
    }
    let len = u32::from_be_bytes(prefix) as usize;
    check_len(len, max)?;
    // The buffer grows as bytes arrive: a length prefix alone (64 MiB claimed, nothing sent)
    // costs the server nothing.
    let mut payload = Vec::with_capacity(len.min(INITIAL_BUFFER));
    let got = r.take(len as u64).read_to_end(&mut payload).await?;
    if got < len {
        return Err(FrameError::Truncated { want: len, got });
    }
    payload_envelope(&payload).map(Some)
}

fn payload_envelope(payload: &[u8]) -> Result<Envelope, FrameError> {
    let env = Envelope::decode(payload).map_err(|e| FrameError::Decode(e.to_string()))?;
    if env.body.is_none() {
        return Err(FrameError::UnknownMessage { request_id: env.request_id });
    }
    Ok(env)
}

/// [`read_frame`] for servers: waits up to `idle` for a frame to begin (`Ok(None)` when none
/// does: the caller closes an idle connection), then up to `read` for the rest of it, so a
/// peer that stops in the middle of a frame cannot hold the connection open.
pub async fn read_frame_timed<R: AsyncRead + Unpin>(
    r: &mut R,
    max: usize,
    idle: std::time::Duration,
    read: std::time::Duration,
) -> Result<Option<Envelope>, FrameError> {
    let mut first = [0u8; 1];
    let n = match tokio::time::timeout(idle, r.read(&mut first)).await {
        Err(_) => return Err(FrameError::Idle(idle)),
        Ok(n) => n?,
    };
    if n == 0 {
        return Ok(None);
    }
    let mut rest = (&first[..]).chain(r);
    match tokio::time::timeout(read, read_frame(&mut rest, max)).await {
        Err(_) => Err(FrameError::Stalled(read)),
        Ok(Ok(None)) => Err(FrameError::Truncated { want: 4, got: 1 }),
        Ok(other) => other,
    }
}

/// Writes one frame with a single write call.
pub async fn write_frame<W: AsyncWrite + Unpin>(w: &mut W, env: &Envelope) -> std::io::Result<()> {
    w.write_all(&encode(env)).await?;
    w.flush().await
}
