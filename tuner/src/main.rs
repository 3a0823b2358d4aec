use clap::Parser;

fn main() {
    shared::logging::init();
    let cli = tuner::cli::Cli::parse();
    shared::logging::exit("tuner", tuner::cli::run(cli));
}
