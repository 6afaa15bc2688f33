//! The `topocert` command line: `main → run → ExitCode`.

mod cli;

/// mimalloc keeps freed pages for reuse: the trainer's grid pass allocates
/// and frees 21 MB tensors every policy update, and with the system
/// allocator each one came back from the kernel as fresh pages (page faults
/// and zeroing were ~14% of the update time, `benches/README.md`).
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() -> std::process::ExitCode {
    cli::run()
}
