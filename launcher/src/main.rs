//! `hpr`: run, solve and generate HPR-TCGRE scenarios (the command line is `launcher::cli`).

fn main() -> std::process::ExitCode {
    launcher::cli::main_with(Vec::new())
}
