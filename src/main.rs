use clap::Parser;

fn main() {
    // Die quietly on a closed stdout (`piezoflag flutter | head`) instead of panicking in println!.
    #[cfg(unix)]
    // SAFETY: restoring the default disposition of SIGPIPE before any thread starts.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = piezoflag::cli::Cli::parse();
    if let Err(message) = piezoflag::cli::main_with_args(cli) {
        eprintln!("error: {message}");
        std::process::exit(2);
    }
}
