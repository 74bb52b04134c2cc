//! `shopkeeper serve`: the workbench on a local address.

use std::net::SocketAddr;
use std::path::{Path, PathBuf};

use anyhow::Context;
use app::state::AppState;
use clap::Args;

use crate::db;

#[derive(Debug, Args)]
pub struct ServeArgs {
    /// Address to listen on.
    #[arg(long, default_value = "127.0.0.1:3000")]
    pub addr: SocketAddr,
    /// Database URL (SQLite), created and migrated on first start.
    #[arg(long, env = "DATABASE_URL", default_value = db::DEFAULT_DATABASE_URL)]
    pub database: String,
    /// Folder with the built site (`pkg/shopkeeper.*.js`, `.wasm`, `.css` and `hash.txt`);
    /// defaults to `target/site` beside the binary's build folder.
    #[arg(long, env = "LEPTOS_SITE_ROOT")]
    pub site_root: Option<PathBuf>,
    /// Mark session cookies `Secure` (use when the workbench is reached over HTTPS,
    /// e.g. behind a TLS-terminating proxy).
    #[arg(long)]
    pub secure_cookies: bool,
    /// Sign-in attempts an account may make at once before it must wait (one more every 12 s).
    #[arg(long, default_value_t = app::throttle::ACCOUNT_BURST, value_parser = clap::value_parser!(u32).range(1..=10_000))]
    pub sign_in_attempts: u32,
    /// The live shop's trained systems (`/shop`): a fold folder of `shopkeeper reproduce`
    /// holding proposed/, baseline/ and coreqa/ run folders (e.g. `data/full/folds/fold-3`
    /// of a full reproduction), or one run folder. Default: the newest fold of
    /// `data/reproduce` (what `scripts/run.sh` trains), if there is one; without models the
    /// page says how to make them.
    #[arg(long, value_name = "DIR")]
    pub models: Option<PathBuf>,
}

/// Where `scripts/run.sh`'s `reproduce --quick` writes its runs.
pub const DEFAULT_MODELS_ROOT: &str = "data/reproduce";

/// The live shop's models: `--models`, else the newest fold of [`DEFAULT_MODELS_ROOT`]; an
/// unreadable `--models` folder is an error, a missing default only a notice.
pub fn load_models(
    models: Option<&Path>,
) -> anyhow::Result<Option<std::sync::Arc<learn::converse::Shopkeepers>>> {
    let device = learn::nets::default_device();
    let dir = match models {
        Some(dir) => dir.to_owned(),
        None => match learn::converse::Shopkeepers::newest(Path::new(DEFAULT_MODELS_ROOT)) {
            Some(dir) => dir,
            None => {
                println!(
                    "live shop: no trained models in {DEFAULT_MODELS_ROOT} (the page says how to make them; --models DIR)"
                );
                return Ok(None);
            }
        },
    };
    let shop = learn::converse::Shopkeepers::load(&dir, &device).with_context(|| {
        format!("--models {}: cannot load the live shop's models", dir.display())
    })?;
    println!(
        "live shop: {} of fold {} from {}",
        shop.systems().join(", "),
        shop.fold,
        dir.display()
    );
    Ok(Some(std::sync::Arc::new(shop)))
}

pub fn run(args: ServeArgs) -> anyhow::Result<()> {
    tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        // Pages render as deeply nested Leptos views; a debug build (the browser tests') needs
        // more than the default 2 MiB per worker for the largest of them.
        .thread_stack_size(8 * 1024 * 1024)
        .build()
        .context("cannot start the async runtime")?
        .block_on(serve(args))
}

async fn serve(args: ServeArgs) -> anyhow::Result<()> {
    let mut options = leptos::config::get_configuration(None)
        .context("invalid LEPTOS_* settings")?
        .leptos_options;
    let site_root = args.site_root.unwrap_or_else(default_site_root);
    // A build names its assets after their content and lists the names in `hash.txt`;
    // Leptos joins `hash_file` to the binary's folder, so an absolute path points it here.
    let hash_file = site_root.join("hash.txt");
    let hashes = app::assets::Hashes::read(&hash_file).map_err(anyhow::Error::msg)?;
    let script = match &hashes {
        Some(h) => {
            options.hash_files = true;
            options.hash_file = std::path::absolute(&hash_file)
                .with_context(|| format!("cannot resolve {}", hash_file.display()))?
                .display()
                .to_string()
                .into();
            format!("shopkeeper.{}.js", h.js)
        }
        None => "shopkeeper.js".to_owned(),
    };
    let bundle = site_root.join(options.site_pkg_dir.as_ref()).join(script);
    if !bundle.exists() {
        tracing::warn!(
            "the browser bundle {} is missing: pages render but do not hydrate; run scripts/build.sh",
            bundle.display()
        );
    }
    options.site_root = site_root.display().to_string().into();
    options.site_addr = args.addr;

    let shop = load_models(args.models.as_deref())?;
    let pool = db::connect(&args.database).await?;
    let writer = db::connect_writer(&args.database, &pool).await?;
    let state = AppState {
        secure_cookies: args.secure_cookies,
        writer,
        throttle: app::throttle::SignInThrottle::new(
            args.sign_in_attempts,
            app::throttle::ACCOUNT_REFILL,
            app::throttle::ADDRESS_BURST,
            app::throttle::ADDRESS_REFILL,
        ),
        shop,
        notice_key: std::sync::Arc::new(app::notice::shared_key(&pool, "notice").await?),
        ..AppState::new(options, pool.clone())
    };
    let accounts = app::sql!(&state.pool, one, r#"SELECT COUNT(*) AS "count!: i64" FROM users"#)?;
    let listener = tokio::net::TcpListener::bind(args.addr)
        .await
        .with_context(|| format!("cannot listen on {}", args.addr))?;
    tracing::info!("workbench at http://{}", args.addr);
    println!("shopkeeper workbench listening on http://{}", args.addr);
    if accounts == 0 {
        println!(
            "no accounts yet: open http://{}/setup to create the first researcher \
             (or run `shopkeeper user add --role researcher --name NAME`)",
            args.addr
        );
    }
    // Client addresses reach the sign-in throttle through `ConnectInfo`.
    let service =
        crate::web::app(state).into_make_service_with_connect_info::<std::net::SocketAddr>();
    axum::serve(listener, service)
        .with_graceful_shutdown(shutdown_signal())
        .await
        .context("server stopped with an error")?;
    println!("shopkeeper workbench stopped");
    Ok(())
}

/// Ctrl-C or SIGTERM (systemd, containers): the server stops accepting connections and
/// finishes the requests in flight (a label write is one statement, so it lands or not).
pub async fn shutdown_signal() {
    let interrupt = async {
        let _ = tokio::signal::ctrl_c().await;
    };
    #[cfg(unix)]
    let terminate = async {
        match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            Ok(mut signal) => {
                signal.recv().await;
            }
            Err(e) => {
                tracing::warn!("cannot listen for SIGTERM: {e}");
                std::future::pending::<()>().await
            }
        }
    };
    #[cfg(not(unix))]
    let terminate = std::future::pending::<()>();
    tokio::select! {
        () = interrupt => tracing::info!("interrupted; finishing requests in flight"),
        () = terminate => tracing::info!("SIGTERM; finishing requests in flight"),
    }
}

/// `target/site` of the build that produced this binary (`target/<profile>/shopkeeper`),
/// falling back to `target/site` under the working directory.
fn default_site_root() -> PathBuf {
    std::env::current_exe()
        .ok()
        .and_then(|exe| exe.parent()?.parent().map(|target| target.join("site")))
        .filter(|site| site.is_dir())
        .unwrap_or_else(|| Path::new("target").join("site"))
}
