use clap::Parser;

fn main() {
    shared::ipc::init_logging();
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_env("CLMR_LOG")
                .unwrap_or_else(|_| "warn".into()),
        )
        .with_writer(std::io::stderr)
        .init();
    let cli = supervisor::cli::Cli::parse();
    let code = supervisor::cli::run(cli).unwrap_or_else(|err| {
        eprintln!("supervisor: error: {err:#}");
        shared::exit_code_for(&err)
    });
    std::process::exit(code);
}
