use clap::Parser;

fn main() {
    // `piezoflag modes | head` closes stdout early: exit quietly instead of printing a panic.
    let default_hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let text = info
            .payload()
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| info.payload().downcast_ref::<&str>().copied())
            .unwrap_or("");
        if text.contains("Broken pipe") {
            std::process::exit(141);
        }
        default_hook(info);
    }));
    let cli = piezoflag::cli::Cli::parse();
    if let Err(message) = piezoflag::cli::main_with_args(cli) {
        eprintln!("error: {message}");
        std::process::exit(2);
    }
}
