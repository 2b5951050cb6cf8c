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
    let env = Envelope::decode(&buf[4..4 + len]).map_err(|e| FrameError::Decode(e.to_string()))?;
    if env.body.is_none() {
        return Err(FrameError::Decode("the envelope has no message (unknown message type?)".into()));
    }
    Ok(Some((env, 4 + len)))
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
    let mut payload = vec![0u8; len];
    let mut got = 0;
    while got < len {
        let n = r.read(&mut payload[got..]).await?;
        if n == 0 {
            return Err(FrameError::Truncated { want: len, got });
        }
        got += n;
    }
    let env = Envelope::decode(payload.as_slice()).map_err(|e| FrameError::Decode(e.to_string()))?;
    if env.body.is_none() {
        return Err(FrameError::Decode("the envelope has no message (unknown message type?)".into()));
    }
    Ok(Some(env))
}

/// Writes one frame with a single write call.
pub async fn write_frame<W: AsyncWrite + Unpin>(w: &mut W, env: &Envelope) -> std::io::Result<()> {
    w.write_all(&encode(env)).await?;
    w.flush().await
}
