use clap::Parser;

#[global_allocator]
static ALLOCATOR: shared::alloc_counter::CountingAllocator =
    shared::alloc_counter::CountingAllocator;

fn main() {
    shared::logging::init();
    let args = controller::process::ControllerArgs::parse();
    shared::logging::exit("controller", controller::process::run(&args));
}
