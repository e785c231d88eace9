use clap::Parser;

fn main() {
    let cli = piezoflag::cli::Cli::parse();
    if let Err(message) = piezoflag::cli::main_with_args(cli) {
        eprintln!("error: {message}");
        std::process::exit(2);
    }
}
