//! Hello: the protocol version and, where the server has tokens, who the client is.
use relit_proto::pb::{self, envelope::Body, ErrorCode};
use relit_proto::PROTOCOL_VERSION;

use crate::service::auth::Identity;
use crate::service::error::{Result, ServiceError};
use crate::service::Config;

pub fn hello(config: &Config, h: pb::Hello) -> Result<(Identity, Body)> {
    if h.protocol_version != PROTOCOL_VERSION {
        return Err(ServiceError::new(
            ErrorCode::Version,
            format!("protocol version {} is not spoken here (this server speaks {PROTOCOL_VERSION})", h.protocol_version),
        ));
    }
    let identity = config.tokens.check(&h.token).ok_or_else(|| ServiceError::auth("missing or wrong token"))?;
    let reply = pb::HelloReply {
        protocol_version: PROTOCOL_VERSION,
        server: format!("relit {}", env!("CARGO_PKG_VERSION")),
        device: config.ctx.device_name().to_string(),
    };
    Ok((identity, Body::HelloReply(reply)))
}
