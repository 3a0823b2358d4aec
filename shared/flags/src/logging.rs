//! What every binary of the stack does first and last: logging set-up and the exit code.

use std::io::IsTerminal;

/// Logs to stderr, filtered by `CLMR_LOG` (default `warn`), coloured only on a terminal so that
/// a log file holds plain text. Binaries that open iceoryx2 services also set its own level
/// (`ipc::init_logging`).
pub fn init() {
    tracing_subscriber::fmt()
        .with_ansi(std::io::stderr().is_terminal())
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_env("CLMR_LOG")
                .unwrap_or_else(|_| "warn".into()),
        )
        .with_writer(std::io::stderr)
        .init();
}

/// Exits with the command's code, or prints its error and exits with the code of docs/DESIGN.md §7
/// (2 for bad input, 1 otherwise).
pub fn exit(name: &str, result: anyhow::Result<i32>) -> ! {
    let code = result.unwrap_or_else(|err| {
        eprintln!("{name}: error: {err:#}");
        contract::exit_code_for(&err)
    });
    std::process::exit(code)
}
