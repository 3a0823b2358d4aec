use clap::Parser;

#[global_allocator]
static ALLOCATOR: shared::alloc_counter::CountingAllocator =
    shared::alloc_counter::CountingAllocator;

fn main() {
    shared::logging::init();
    let args = plant::process::PlantArgs::parse();
    shared::logging::exit("plant", plant::process::run(&args));
}
