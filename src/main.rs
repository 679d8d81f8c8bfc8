//! The `refshade` binary: parse the arguments, run, print the error chain, exit 0/1/2.

// mimalloc reuses freed memory (and, for the commands that compare, keeps it: see
// `refshade::alloc`): on this kind of VM a fresh page costs ~14 µs to fault in, and glibc
// returned the large frame buffers to the OS after every use (a 1080p blur spent 90% of its
// time in the kernel). Blocks of 16 MiB and more are mapped directly, so that a growing
// vector moves its pages instead of copying them (`refshade::alloc::Allocator`).
#[global_allocator]
static GLOBAL: refshade::alloc::Allocator = refshade::alloc::Allocator;

fn main() -> std::process::ExitCode {
    refshade::cli::main()
}
