//! The `drape` binary: parse arguments, run, turn the result into an exit code.

fn main() {
    let code = drape::cli::main(std::env::args_os());
    std::process::exit(code);
}
