mod args;
mod cli;
mod processes;

use clap::Parser;

// The supervisor also runs as the plant and the controller (`run` starts itself with the hidden
// `plant`/`controller` subcommands), so their loops' allocations are counted here too.
#[global_allocator]
static ALLOCATOR: ipc::os::alloc_counter::CountingAllocator =
    ipc::os::alloc_counter::CountingAllocator;

fn main() {
    ipc::init_logging();
    flags::logging::init();
    let cli = cli::Cli::parse();
    flags::logging::exit("supervisor", cli::run(cli));
}
