use clap::Parser;

fn main() {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_env("CLMR_LOG")
                .unwrap_or_else(|_| "warn".into()),
        )
        .with_writer(std::io::stderr)
        .init();
    let cli = tuner::cli::Cli::parse();
    let code = tuner::cli::run(cli).unwrap_or_else(|err| {
        eprintln!("error: {err:#}");
        tuner::cli::exit_code_for(&err)
    });
    std::process::exit(code);
}
