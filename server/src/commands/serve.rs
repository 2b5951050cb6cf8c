//! `relit serve`: the relighting service on a TCP and/or a Unix socket (proto/README.md).
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use relit_compute::Context;
use relit_server::service::{run, Config, Limits, Listener, Tokens};

use crate::exit::{CliError, CliResult};

#[derive(clap::Args)]
pub struct Args {
    /// TCP address to listen on; port 0 picks a free port (printed on stdout). Default
    /// 127.0.0.1:7878 unless --unix is given alone.
    #[arg(long)]
    pub listen: Option<SocketAddr>,
    /// Serve the browser client on this address (`http://ADDR/`) and the protocol over
    /// WebSockets at `/ws`, under the same limits and token rule as --listen: a non-loopback
    /// address needs --token (the page asks for it). Port 0 picks a free port (printed).
    #[arg(long, value_name = "ADDR")]
    pub http: Option<SocketAddr>,
    /// Unix socket to listen on (local clients; file permissions guard it). A stale socket
    /// file is replaced; any other file there is refused.
    #[arg(long)]
    pub unix: Option<PathBuf>,
    /// Directory that caches, scenes and images are resolved under; nothing outside is served.
    #[arg(long)]
    pub root: PathBuf,
    /// Token clients must give in Hello (identity `default`). Required for a non-loopback
    /// address, unless --token-file is given. Visible in `ps`: prefer RELIT_TOKEN or --token-file.
    #[arg(long, env = "RELIT_TOKEN", hide_env_values = true)]
    pub token: Option<String>,
    /// File of tokens, one identity a line: `NAME TOKEN [admin]` (docs/architecture.md,
    /// "Who may do what"). Jobs belong to the identity that submitted them.
    #[arg(long, conflicts_with = "token")]
    pub token_file: Option<PathBuf>,
    /// Connections past their handshake.
    #[arg(long, default_value_t = 64)]
    pub max_connections: usize,
    /// Connections that have not yet said Hello (counted apart from --max-connections).
    #[arg(long, default_value_t = 16)]
    pub max_pending: usize,
    /// Seconds a new connection has to say Hello.
    #[arg(long, default_value_t = 10)]
    pub handshake_timeout: u64,
    /// Seconds a connection may stay silent before it is closed.
    #[arg(long, default_value_t = 600)]
    pub idle_timeout: u64,
    /// Seconds a frame may take to arrive once its first byte has.
    #[arg(long, default_value_t = 30)]
    pub read_timeout: u64,
    /// Largest frame accepted, in MiB.
    #[arg(long, default_value_t = 64)]
    pub max_frame_mb: usize,
    /// Sessions open at once on the whole server.
    #[arg(long, default_value_t = 32)]
    pub max_sessions: usize,
    /// Sessions one connection may have open.
    #[arg(long, default_value_t = 8)]
    pub max_sessions_per_connection: usize,
    /// Lights in one session's rig (default: 500 per CPU core on a CPU Vulkan device, at most
    /// 4096; 4096 on a GPU).
    #[arg(long)]
    pub max_lights: Option<usize>,
    /// Memory all sessions together may reserve, in MiB (default: half of this machine's
    /// memory on a CPU Vulkan device; the device's local heap on a GPU).
    #[arg(long)]
    pub memory_budget_mb: Option<u64>,
    /// Where render-farm jobs are journaled (default ROOT/.relit-jobs). Jobs left unfinished by
    /// a stopped or killed server resume when it starts again.
    #[arg(long)]
    pub jobs_dir: Option<PathBuf>,
    /// While a light moves, a frame that would take longer than this many ms renders that light
    /// at reduced resolution, refined to full quality when it rests (0: off; a session may ask
    /// for its own). Default: 33 on a CPU Vulkan device, off on a GPU (RELIT_FRAME_BUDGET_MS
    /// overrides the default).
    #[arg(long, value_name = "MS")]
    pub frame_budget_ms: Option<f64>,
    /// Where submitted jobs run: `local` (this server renders them, one at a time) or `slurm`
    /// (each job becomes an sbatch array job, one task per --farm-chunk frames, as `relit farm
    /// submit` sends it; ListJobs and WatchJob follow its tasks; docs/farm.md).
    #[arg(long, value_enum, default_value_t = Farm::Local)]
    pub farm: Farm,
    /// --farm slurm: where job records, scripts and task logs are kept, on storage the farm's
    /// nodes share (default JOBS_DIR/slurm). `relit farm status JOBID --farm-dir DIR` reads it.
    #[arg(long, value_name = "DIR")]
    pub farm_dir: Option<PathBuf>,
    /// --farm slurm: the Slurm partition (default: the cluster's default).
    #[arg(long, value_name = "P")]
    pub farm_partition: Option<String>,
    /// --farm slurm: frames per array task.
    #[arg(long, value_name = "N")]
    pub farm_chunk: Option<usize>,
    /// --farm slurm: any other sbatch option, one argument each (--farm-arg=--time=1:00:00).
    #[arg(long, value_name = "OPTION", allow_hyphen_values = true)]
    pub farm_arg: Vec<String>,
    /// --farm slurm: the relit the tasks run, as the nodes see it (default: this one).
    #[arg(long, value_name = "PATH")]
    pub farm_relit: Option<PathBuf>,
}

/// Where a server's jobs run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Farm {
    /// In this server, one job at a time.
    Local,
    /// On a Slurm cluster, as array jobs.
    Slurm,
}

/// Frames per array task when --farm-chunk is left out.
const DEFAULT_CHUNK: usize = 10;

/// The Slurm farm from the flags (None for --farm local), after checking that Slurm's clients
/// are here and its controller answers: a server that cannot send its jobs says so at start.
fn slurm_farm(args: &Args, jobs_dir: &std::path::Path) -> Result<Option<relit_server::jobs::SlurmFarm>, CliError> {
    if args.farm == Farm::Local {
        let given = [
            ("--farm-dir", args.farm_dir.is_some()),
            ("--farm-partition", args.farm_partition.is_some()),
            ("--farm-chunk", args.farm_chunk.is_some()),
            ("--farm-arg", !args.farm_arg.is_empty()),
            ("--farm-relit", args.farm_relit.is_some()),
        ];
        if let Some((flag, _)) = given.iter().find(|(_, on)| *on) {
            return Err(CliError::usage(format!("{flag} goes with --farm slurm")));
        }
        return Ok(None);
    }
    let chunk = args.farm_chunk.unwrap_or(DEFAULT_CHUNK);
    if chunk == 0 {
        return Err(CliError::usage("--farm-chunk 0: a task needs at least 1 frame"));
    }
    let mut sbatch_args = Vec::new();
    if let Some(p) = &args.farm_partition {
        if p.is_empty() || p.contains(char::is_whitespace) {
            return Err(CliError::usage(format!("--farm-partition {p:?}: expected a partition name")));
        }
        sbatch_args.push(format!("--partition={p}"));
    }
    if let Some(bad) = args.farm_arg.iter().find(|a| !a.starts_with('-') || a.contains(['\n', '\r'])) {
        return Err(CliError::usage(format!("--farm-arg {bad:?}: expected one sbatch option (--farm-arg=--time=1:00:00)")));
    }
    sbatch_args.extend(args.farm_arg.iter().cloned());
    let relit = match &args.farm_relit {
        Some(r) => std::path::absolute(r).map_err(|e| CliError::usage(format!("--farm-relit {}: {e}", r.display())))?,
        None => std::env::current_exe().map_err(|e| CliError::failure(format!("the path of this relit: {e}")))?,
    };
    let dir = args.farm_dir.clone().unwrap_or_else(|| jobs_dir.join("slurm"));
    let dir = std::path::absolute(&dir).map_err(|e| CliError::usage(format!("--farm-dir {}: {e}", dir.display())))?;
    std::fs::create_dir_all(dir.join("logs")).map_err(|e| CliError::input(format!("--farm-dir {}: {e}", dir.display())))?;
    let slurm = |e: relit_server::farm::FarmError| CliError::failure(format!("--farm slurm: {e}"));
    relit_server::farm::slurm::check().map_err(slurm)?;
    if let Some(p) = &args.farm_partition {
        if !relit_server::farm::slurm::partition_exists(p).map_err(slurm)? {
            return Err(CliError::usage(format!("--farm-partition {p}: Slurm has no such partition (sinfo lists them)")));
        }
    }
    Ok(Some(relit_server::jobs::SlurmFarm { dir, chunk, sbatch_args, relit }))
}

/// A count flag that must be at least 1.
fn at_least_one(flag: &str, v: usize) -> Result<usize, CliError> {
    if v == 0 {
        return Err(CliError::usage(format!("{flag} 0: expected at least 1")));
    }
    Ok(v)
}

fn seconds(flag: &str, v: u64) -> Result<Duration, CliError> {
    if v == 0 || v > 86_400 {
        return Err(CliError::usage(format!("{flag} {v}: expected 1 to 86400 seconds")));
    }
    Ok(Duration::from_secs(v))
}

/// The limits from the flags, with this machine's defaults where a flag is left out.
fn limits(args: &Args, ctx: &Context) -> Result<Limits, CliError> {
    if args.max_frame_mb == 0 || args.max_frame_mb > 1024 {
        return Err(CliError::usage(format!("--max-frame-mb {}: expected 1 to 1024", args.max_frame_mb)));
    }
    let cpu = ctx.device_kind() == relit_compute::DeviceKind::Cpu;
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    // Loading a rig on lavapipe costs about 15 ms a light on one of these 2-core machines (the
    // kernels run on the same cores as everything else), so 500 a core keeps a full rig's load
    // near 10 s; a GPU's limit is Vulkan's guaranteed 4096 allocations, one per light buffer.
    let max_lights = match args.max_lights {
        Some(n) => at_least_one("--max-lights", n)?,
        None if cpu => (500 * cores).min(4096),
        None => 4096,
    };
    let memory = match args.memory_budget_mb {
        Some(0) => return Err(CliError::usage("--memory-budget-mb 0: expected at least 1")),
        Some(mb) => mb << 20,
        None if cpu => physical_memory().map_or(8 << 30, |m| m / 2),
        None => ctx.device_local_bytes(),
    };
    let frame_budget_ms = match args.frame_budget_ms {
        None => relit_compute::scheduler::default_frame_budget(ctx),
        Some(ms) => relit_compute::preview::requested_budget(ms).ok_or_else(|| {
            CliError::usage(format!(
                "--frame-budget-ms {ms}: expected 0 (off) or a number of ms in (0, {}]",
                relit_compute::preview::MAX_BUDGET_MS
            ))
        })?,
    };
    let preview_factor = match std::env::var("RELIT_PREVIEW_FACTOR") {
        Err(_) => None,
        Ok(v) => match v.trim().parse::<u32>() {
            Ok(f) if f == 1 || relit_compute::preview::FACTORS.contains(&f) => Some(f),
            _ => {
                return Err(CliError::usage(format!(
                    "RELIT_PREVIEW_FACTOR={v}: expected 1 or one of {:?}",
                    relit_compute::preview::FACTORS
                )))
            }
        },
    };
    Ok(Limits {
        frame_budget_ms,
        preview_factor,
        max_connections: at_least_one("--max-connections", args.max_connections)?,
        max_pending: at_least_one("--max-pending", args.max_pending)?,
        handshake: seconds("--handshake-timeout", args.handshake_timeout)?,
        max_frame: args.max_frame_mb << 20,
        idle: seconds("--idle-timeout", args.idle_timeout)?,
        read_timeout: seconds("--read-timeout", args.read_timeout)?,
        grace: Duration::from_secs(10),
        max_sessions: at_least_one("--max-sessions", args.max_sessions)?,
        max_sessions_per_connection: at_least_one("--max-sessions-per-connection", args.max_sessions_per_connection)?,
        max_lights,
        // A light object with every field is under 2 KiB of JSON: 4 KiB each leaves room. At
        // least 16 MiB, so that a rig of too many lights is read far enough to say how many.
        max_rig_bytes: (max_lights * 4096).max(16 << 20),
        max_delta_fields: 128,
        memory,
    })
}

/// MemTotal from /proc/meminfo.
fn physical_memory() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemTotal:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb << 10)
}

fn tokens(args: &Args) -> Result<Tokens, CliError> {
    match (&args.token, &args.token_file) {
        (Some(t), _) => Tokens::single(t, "--token (or RELIT_TOKEN)").map_err(CliError::usage),
        (None, Some(f)) => Tokens::from_file(f).map_err(CliError::input),
        (None, None) => Ok(Tokens::none()),
    }
}

pub fn run_cmd(args: Args) -> CliResult {
    let listen = match (args.listen, &args.unix, args.http) {
        (Some(a), _, _) => Some(a),
        (None, None, None) => Some(SocketAddr::from(([127, 0, 0, 1], 7878))),
        _ => None,
    };
    let tokens = tokens(&args)?;
    for (flag, a) in [("--listen", listen), ("--http", args.http)] {
        if let Some(a) = a.filter(|a| !a.ip().is_loopback() && !tokens.required()) {
            return Err(CliError::usage(format!("{flag} {a}: a non-loopback address needs --token, RELIT_TOKEN or --token-file")));
        }
    }
    let root = args.root.canonicalize().map_err(|e| CliError::input(format!("--root {}: {e}", args.root.display())))?;
    if !root.is_dir() {
        return Err(CliError::input(format!("--root {}: not a directory", root.display())));
    }
    let jobs_dir = args.jobs_dir.clone().unwrap_or_else(|| root.join(".relit-jobs"));
    let farm = slurm_farm(&args, &jobs_dir)?;
    relit_server::heap::for_a_server();
    let ctx = Arc::new(Context::from_env()?);
    let limits = limits(&args, &ctx)?;
    let activity = Arc::new(relit_server::jobs::Activity::default());
    let farm_note = farm.as_ref().map(|f| format!("Slurm (farm folder {}, {} frames a task)", f.dir.display(), f.chunk));
    let jobs = relit_server::jobs::Jobs::start(ctx.clone(), root.clone(), &jobs_dir, activity.clone(), farm)
        .map_err(|e| CliError::input(format!("--jobs-dir {}: {e}", jobs_dir.display())))?;
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .on_thread_stop(relit_server::heap::give_back)
        .build()
        .map_err(|e| CliError::failure(format!("tokio runtime: {e}")))?;
    rt.block_on(async move {
        let mut listeners = Vec::new();
        if let Some(a) = listen {
            let l = tokio::net::TcpListener::bind(a).await.map_err(|e| CliError::input(format!("--listen {a}: {e}")))?;
            let addr = l.local_addr().map_err(|e| CliError::failure(e.to_string()))?;
            println!("relit: listening on {addr} (root {}, device {})", root.display(), ctx.device_name());
            listeners.push(Listener::Tcp(l));
        }
        if let Some(a) = args.http {
            let l = tokio::net::TcpListener::bind(a).await.map_err(|e| CliError::input(format!("--http {a}: {e}")))?;
            let addr = l.local_addr().map_err(|e| CliError::failure(e.to_string()))?;
            println!("relit: web client at http://{addr}/ (root {}, device {})", root.display(), ctx.device_name());
            listeners.push(Listener::Http(l));
        }
        if let Some(path) = &args.unix {
            let l = bind_unix(path).await?;
            println!("relit: listening on unix:{} (root {}, device {})", path.display(), root.display(), ctx.device_name());
            listeners.push(Listener::Unix(l, path.clone()));
        }
        use std::io::Write;
        let _ = std::io::stdout().flush();
        tracing::info!(
            root = %root.display(),
            device = %ctx.device_name(),
            identities = ?tokens.names(),
            max_lights = limits.max_lights,
            memory_budget = %relit_server::service::budget::bytes(limits.memory),
            max_sessions = limits.max_sessions,
            frame_budget_ms = ?limits.frame_budget_ms,
            jobs_run_on = farm_note.as_deref().unwrap_or("this server"),
            "serving"
        );
        let config = Arc::new(Config::new(root, tokens, limits, ctx, Some(Arc::new(jobs)), activity));
        run(listeners, config, shutdown_signal()).await;
        Ok(())
    })
}

/// Binds a Unix socket at `path`, replacing a stale socket (one nobody answers on).
async fn bind_unix(path: &std::path::Path) -> Result<tokio::net::UnixListener, CliError> {
    use std::os::unix::fs::FileTypeExt;
    let what = |e: String| CliError::input(format!("--unix {}: {e}", path.display()));
    if let Ok(meta) = std::fs::symlink_metadata(path) {
        if !meta.file_type().is_socket() {
            return Err(what("exists and is not a socket; not replacing it".into()));
        }
        if tokio::net::UnixStream::connect(path).await.is_ok() {
            return Err(what("another server is listening there".into()));
        }
        std::fs::remove_file(path).map_err(|e| what(format!("removing the stale socket: {e}")))?;
    }
    tokio::net::UnixListener::bind(path).map_err(|e| what(e.to_string()))
}

/// Ctrl-C or SIGTERM (what a process manager sends).
async fn shutdown_signal() {
    let term = async {
        match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            Ok(mut s) => {
                s.recv().await;
            }
            Err(_) => std::future::pending::<()>().await,
        }
    };
    tokio::select! {
        _ = tokio::signal::ctrl_c() => {}
        _ = term => {}
    }
    tracing::info!("shutting down: no new connections; open requests finish");
}
