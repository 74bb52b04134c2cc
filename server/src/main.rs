//! `shopkeeper`: the command-line entry point; everything it runs lives in
//! the library half (`server::cli`).

use clap::Parser;

/// mimalloc instead of the system allocator: the workbench's requests and candle's training
/// steps allocate many short-lived buffers (measured in the README's benchmark section).
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// mimalloc's `purge_delay` option (`mi_option_purge_delay` in both of its major versions;
/// `libmimalloc-sys` names the options around it but not this one).
const MI_OPTION_PURGE_DELAY: libmimalloc_sys::mi_option_t = 15;

/// Training keeps freed memory instead of handing it back to the OS after 10 ms: a training
/// step frees and re-allocates the same large buffers, and every page handed back comes back
/// zeroed by the kernel — a quarter of the authors' COREQA's epoch in perf, and its epoch
/// 20–30 % shorter without (`MIMALLOC_PURGE_DELAY=-1`, README benchmarks). The workbench
/// server keeps the default, so its memory falls after a burst.
fn keep_freed_memory() {
    // SAFETY: sets a plain option value; mimalloc reads it on every purge decision.
    unsafe { libmimalloc_sys::mi_option_set(MI_OPTION_PURGE_DELAY, -1) };
}

fn main() -> std::process::ExitCode {
    let cli = server::cli::Cli::parse();
    if cli.command.trains() && std::env::var_os("MIMALLOC_PURGE_DELAY").is_none() {
        keep_freed_memory();
    }
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into()),
        )
        .with_writer(std::io::stderr)
        .init();
    match cli.run() {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("error: {}", one_line(&err));
            std::process::ExitCode::FAILURE
        }
    }
}

/// The error and its causes on one line, outermost first, skipping a cause
/// whose text the message already carries (typed errors often embed their
/// source).
fn one_line(err: &anyhow::Error) -> String {
    let mut message = err.to_string();
    for cause in err.chain().skip(1) {
        let cause = cause.to_string();
        if !message.contains(&cause) {
            message.push_str(": ");
            message.push_str(&cause);
        }
    }
    message.replace('\n', " ")
}
