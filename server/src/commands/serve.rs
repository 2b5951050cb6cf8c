//! `relit serve`: the relighting service on a TCP socket (proto/README.md).
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use relit_compute::Context;
use relit_server::service::{run, Config};

use crate::exit::{CliError, CliResult};

#[derive(clap::Args)]
pub struct Args {
    /// Address to listen on; port 0 picks a free port (printed on stdout).
    #[arg(long, default_value = "127.0.0.1:7878")]
    pub listen: SocketAddr,
    /// Directory that caches, scenes and images are resolved under; nothing outside is served.
    #[arg(long)]
    pub root: PathBuf,
    /// Token clients must give in Hello. Required for a non-loopback address.
    #[arg(long)]
    pub token: Option<String>,
    #[arg(long, default_value_t = 64)]
    pub max_connections: usize,
    /// Seconds a connection may stay silent before it is closed.
    #[arg(long, default_value_t = 600)]
    pub idle_timeout: u64,
}

pub fn run_cmd(args: Args) -> CliResult {
    if !args.listen.ip().is_loopback() && args.token.is_none() {
        return Err(CliError::usage(format!("--listen {}: a non-loopback address needs --token", args.listen)));
    }
    let root = args
        .root
        .canonicalize()
        .map_err(|e| CliError::input(format!("--root {}: {e}", args.root.display())))?;
    if !root.is_dir() {
        return Err(CliError::input(format!("--root {}: not a directory", root.display())));
    }
    let ctx = Arc::new(Context::from_env()?);
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .map_err(|e| CliError::failure(format!("tokio runtime: {e}")))?;
    rt.block_on(async move {
        let listener = tokio::net::TcpListener::bind(args.listen)
            .await
            .map_err(|e| CliError::input(format!("--listen {}: {e}", args.listen)))?;
        let addr = listener.local_addr().map_err(|e| CliError::failure(e.to_string()))?;
        println!("relit: listening on {addr} (root {}, device {})", root.display(), ctx.device_name());
        use std::io::Write;
        let _ = std::io::stdout().flush();
        let config = Arc::new(Config {
            root,
            token: args.token,
            max_connections: args.max_connections.max(1),
            max_frame: relit_proto::DEFAULT_MAX_FRAME,
            idle: Duration::from_secs(args.idle_timeout.max(1)),
            ctx,
        });
        run(listener, config, async {
            let _ = tokio::signal::ctrl_c().await;
            eprintln!("relit: shutting down");
        })
        .await;
        Ok(())
    })
}
