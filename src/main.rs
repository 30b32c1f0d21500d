//! The `gyrofuse` command line: parses arguments and calls the library (see `src/cli/`).

mod cli;

fn main() -> std::process::ExitCode {
    gyrofuse::allocator::tune();
    cli::main()
}
