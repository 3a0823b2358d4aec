use clap::Parser;

fn main() {
    shared::logging::init();
    let cli = supervisor::cli::Cli::parse();
    shared::logging::exit("supervisor", supervisor::cli::run(cli));
}
