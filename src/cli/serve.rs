//! `hemibake serve [--addr 127.0.0.1:8080] [--workers N] [--max-upload-mb 256] [--queue 64]
//! [--store sqlite|memory|postgres://…] [--data-dir DIR] …`, and a bake farm's
//! `hemibake worker --store postgres://… [--workers N] …`.

use std::net::SocketAddr;

use clap::{Args, ValueEnum};
use std::path::PathBuf;

use hemibake::service::{serve, shutdown_signal, Config, Service, StoreConfig, Token};

use super::CliError;

/// What a process that solves jobs is given: `serve`'s and `worker`'s flags alike.
#[derive(Args, Debug)]
pub struct SolveArgs {
    /// Solver threads, and jobs solved at once [default: the number of cores]
    #[arg(long, value_parser = clap::value_parser!(u16).range(1..))]
    pub workers: Option<u16>,
    /// Largest upload in MiB (413 beyond)
    #[arg(long, default_value_t = 256, value_parser = clap::value_parser!(u32).range(1..=4096))]
    pub max_upload_mb: u32,
    /// MiB of finished results kept (in the store); beyond it the oldest results are dropped
    /// and their jobs report `expired`
    #[arg(long, default_value_t = 1024, value_parser = clap::value_parser!(u32).range(1..))]
    pub result_budget_mb: u32,
    /// Job records kept; beyond it the oldest finished jobs are forgotten
    #[arg(long, default_value_t = 10_000, value_parser = clap::value_parser!(u32).range(1..))]
    pub history: u32,
    /// MiB that uploads being read, scenes being prepared and accepted jobs may hold
    /// together, by their estimates (429 with Retry-After beyond; a job whose estimate alone
    /// is larger gets a 400) [default: half the machine's memory]
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
    pub memory_budget_mb: Option<u64>,
    /// Log lines as text or as JSON objects (levels from RUST_LOG, default info)
    #[arg(long, value_enum, default_value_t = LogFormat::Text)]
    pub log_format: LogFormat,
}

/// `hemibake worker`: solves a bake farm's jobs, without HTTP.
#[derive(Args, Debug)]
pub struct WorkerArgs {
    /// The farm's PostgreSQL database (`postgres://user@host/db`), shared with its
    /// `hemibake serve --store` processes
    #[arg(long, value_parser = parse_farm)]
    pub store: String,
    #[command(flatten)]
    pub solve: SolveArgs,
}

#[derive(Args, Debug)]
pub struct ServeArgs {
    /// Address to listen on
    #[arg(long, default_value = "127.0.0.1:8080")]
    pub addr: SocketAddr,
    #[command(flatten)]
    pub solve: SolveArgs,
    /// Jobs that may wait for a worker (429 with Retry-After beyond; in a farm, the jobs
    /// queued in its database)
    #[arg(long, default_value_t = 64, value_parser = clap::value_parser!(u32).range(1..))]
    pub queue: u32,
    /// Uploads imported, validated and meshed at once (429 when none is free for 10 s)
    #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u16).range(1..))]
    pub admissions: u16,
    /// Where jobs live: `sqlite` (in --data-dir: jobs, uploads and results outlive a
    /// restart), `memory` (a restart forgets them), or a bake farm's PostgreSQL database
    /// (`postgres://user@host/db`), which any number of `serve` and `worker` processes share
    #[arg(long, default_value = "sqlite", value_parser = parse_store)]
    pub store: String,
    /// The SQLite store's directory, created on first start [default: $HEMIBAKE_DATA_DIR,
    /// else $XDG_DATA_HOME/hemibake, else ~/.local/share/hemibake]
    #[arg(long)]
    pub data_dir: Option<std::path::PathBuf>,
    /// File holding the bearer token that every request but /healthz and the web page's
    /// files must carry (else HEMIBAKE_TOKEN); required when --addr is not a loopback address
    #[arg(long)]
    pub token_file: Option<PathBuf>,
    /// Require the token on a loopback address too
    #[arg(long)]
    pub require_token: bool,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum LogFormat {
    Text,
    Json,
}

fn is_postgres(s: &str) -> bool {
    s.starts_with("postgres://") || s.starts_with("postgresql://")
}

fn parse_store(s: &str) -> Result<String, String> {
    if s == "sqlite" || s == "memory" || is_postgres(s) {
        Ok(s.to_string())
    } else {
        Err("expected sqlite, memory or a postgres:// URL".into())
    }
}

fn parse_farm(s: &str) -> Result<String, String> {
    if is_postgres(s) {
        Ok(s.to_string())
    } else {
        Err(
            "expected a postgres:// URL: workers share a farm's PostgreSQL database (an \
             SQLite store belongs to the one server that opened it)"
                .into(),
        )
    }
}

/// The data directory when `--data-dir` is not given.
fn default_data_dir() -> Result<PathBuf, CliError> {
    let var = |name: &str| {
        std::env::var_os(name)
            .filter(|v| !v.is_empty())
            .map(PathBuf::from)
    };
    if let Some(dir) = var("HEMIBAKE_DATA_DIR") {
        return Ok(dir);
    }
    if let Some(dir) = var("XDG_DATA_HOME") {
        return Ok(dir.join("hemibake"));
    }
    var("HOME")
        .map(|home| home.join(".local/share/hemibake"))
        .ok_or_else(|| {
            CliError::Other(
                "no data directory: give --data-dir (or set HEMIBAKE_DATA_DIR or HOME)".into(),
            )
        })
}

impl ServeArgs {
    /// The token from --token-file or HEMIBAKE_TOKEN; an error where one is needed and
    /// there is none (a server reachable from other machines, or --require-token).
    fn token(&self) -> Result<Option<Token>, CliError> {
        let secret = match &self.token_file {
            Some(path) => Some(std::fs::read_to_string(path).map_err(|e| {
                CliError::Other(format!("cannot read --token-file {}: {e}", path.display()))
            })?),
            None => std::env::var("HEMIBAKE_TOKEN")
                .ok()
                .filter(|t| !t.is_empty()),
        };
        let needed = self.require_token || !self.addr.ip().is_loopback();
        match secret {
            Some(secret) => Token::new(&secret)
                .map(Some)
                .map_err(|e| CliError::Other(format!("bad token: {e}"))),
            None if needed => Err(CliError::BadArguments(format!(
                "refusing to serve on {} without a token: {}give one with --token-file FILE \
                 or HEMIBAKE_TOKEN (clients send Authorization: Bearer TOKEN)",
                self.addr,
                if self.require_token {
                    "--require-token is set; "
                } else {
                    "the address is reachable from other machines; "
                }
            ))),
            None => Ok(None),
        }
    }

    fn store(&self) -> Result<StoreConfig, CliError> {
        Ok(match self.store.as_str() {
            "memory" => StoreConfig::Memory,
            url if url.contains("://") => StoreConfig::Postgres(url.to_string()),
            _ => StoreConfig::Sqlite(match &self.data_dir {
                Some(dir) => dir.clone(),
                None => default_data_dir()?,
            }),
        })
    }

    fn config(&self) -> Result<Config, CliError> {
        Ok(Config {
            queue: self.queue as usize,
            admissions: self.admissions as usize,
            store: self.store()?,
            token: self.token()?,
            ..self.solve.config()
        })
    }
}

impl SolveArgs {
    /// The service's configuration from these flags (the rest at its defaults).
    fn config(&self) -> Config {
        let defaults = Config::default();
        Config {
            workers: self.workers.map_or(defaults.workers, usize::from),
            max_upload_bytes: (self.max_upload_mb as usize) << 20,
            result_budget_bytes: (self.result_budget_mb as usize) << 20,
            history: self.history as usize,
            memory_budget_bytes: self
                .memory_budget_mb
                .map_or(defaults.memory_budget_bytes, |mb| {
                    mb.saturating_mul(1 << 20)
                }),
            ..defaults
        }
    }
}

/// `hemibake worker`: the service's workers on a farm's database, until SIGINT or SIGTERM
/// (which hands the jobs running here back to the queue).
pub fn run_worker(args: &WorkerArgs) -> Result<(), CliError> {
    let config = Config {
        store: StoreConfig::Postgres(args.store.clone()),
        ..args.solve.config()
    };
    let store = config.store.describe();
    let workers = config.workers;
    let service =
        Service::start(config).map_err(|e| CliError::Other(format!("cannot start: {e}")))?;
    tracing::info!(workers, "hemibake worker ready");
    eprintln!("hemibake: worker ready ({workers} workers, jobs {store})");
    service
        .work_until_signalled()
        .map_err(|e| CliError::Other(format!("worker error: {e}")))
}

pub fn run(args: &ServeArgs) -> Result<(), CliError> {
    let config = args.config()?;
    let store = config.store.describe();
    let workers = config.workers;
    let budget_mib = config.memory_budget_bytes >> 20;
    // Opened (and its jobs read back) before the async runtime starts: the store's clients
    // block.
    let service =
        Service::start(config).map_err(|e| CliError::Other(format!("cannot start: {e}")))?;
    // The runtime only moves bytes: two threads are plenty; solving runs on the service's
    // own rayon pool.
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .map_err(|e| CliError::Other(format!("cannot start the async runtime: {e}")))?;
    // A reference kept outside the runtime, so that the service (and a farm's database
    // clients, which run a runtime of their own and must not be dropped inside another) is
    // dropped last, here, after the runtime and every task that held it are gone.
    let held = service.clone();
    let served = runtime.block_on(async {
        let listener = tokio::net::TcpListener::bind(args.addr)
            .await
            .map_err(|e| CliError::Other(format!("cannot listen on {}: {e}", args.addr)))?;
        let local = listener
            .local_addr()
            .map_err(|e| CliError::Other(e.to_string()))?;
        tracing::info!(addr = %local, workers, budget_mib, "hemibake listening");
        eprintln!(
            "hemibake: listening on http://{local} ({workers} workers, memory budget \
             {budget_mib} MiB, jobs {store})"
        );
        serve(listener, service, shutdown_signal())
            .await
            .map_err(|e| CliError::Other(format!("server error: {e}")))
    });
    drop(runtime);
    drop(held);
    served
}
