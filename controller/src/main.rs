use clap::Parser;

#[global_allocator]
static ALLOCATOR: shared::alloc_counter::CountingAllocator =
    shared::alloc_counter::CountingAllocator;

fn main() {
    shared::ipc::init_logging();
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_env("CLMR_LOG")
                .unwrap_or_else(|_| "warn".into()),
        )
        .with_writer(std::io::stderr)
        .init();
    let args = controller::process::ControllerArgs::parse();
    let code = controller::process::run(&args).unwrap_or_else(|err| {
        eprintln!("controller: error: {err:#}");
        shared::exit_code_for(&err)
    });
    std::process::exit(code);
}
