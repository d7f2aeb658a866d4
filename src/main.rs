//! The `peregrine` command-line program: one subcommand per kernel (`gray`, `equalize`, `blur`, `sobel`,
//! `scharr`, `harris`, `min-eig`, `corners`), the `bench` harness and a `demo`.
//!
//! Errors print one `error: …` line on stderr; the exit code is 2 for a bad command line and 1 for a failure at
//! run time (unreadable file, parameter refused by the library). See `peregrine --help`.

mod cli;

fn main() -> std::process::ExitCode {
    cli::run()
}
