mod args;
mod cli;

use clap::Parser;

fn main() {
    flags::logging::init();
    let cli = cli::Cli::parse();
    flags::logging::exit("tuner", cli::run(cli));
}
