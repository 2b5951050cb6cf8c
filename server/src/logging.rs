//! Where the tool's logs go: structured events from the libraries (`tracing`) as logfmt lines
//! on stderr by default, or JSON lines (`--log-format json`). `RELIT_LOG` sets the levels with
//! tracing's filter syntax (`info`, `relit_server=debug`, ...; default `info`).
//!
//! A logfmt line carries the spans it happened in, so a connection's, a request's and a
//! session's ids appear without being formatted by hand:
//! `ts=2026-12-16T10:01:02.345Z level=info target=relit_server::service::request::session span_path=connection:request conn=3 req=7 msg="session opened" session=2 cache=demo.exr`
use tracing_subscriber::layer::SubscriberExt;
use tracing_subscriber::util::SubscriberInitExt;
use tracing_subscriber::EnvFilter;

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum LogFormat {
    #[default]
    Logfmt,
    Json,
}

/// Installs the global subscriber; a bad `RELIT_LOG` is a usage error naming it.
pub fn init(format: LogFormat) -> Result<(), String> {
    let filter = match std::env::var("RELIT_LOG") {
        Ok(v) if !v.is_empty() => EnvFilter::try_new(&v).map_err(|e| format!("RELIT_LOG={v:?}: {e}"))?,
        _ => EnvFilter::new("info"),
    };
    let registry = tracing_subscriber::registry().with(filter);
    match format {
        LogFormat::Logfmt => registry.with(tracing_logfmt::builder().with_span_path(true).layer().with_writer(std::io::stderr)).try_init(),
        LogFormat::Json => registry
            .with(tracing_subscriber::fmt::layer().json().with_current_span(true).with_span_list(true).with_writer(std::io::stderr))
            .try_init(),
    }
    .map_err(|e| format!("logging: {e}"))
}
