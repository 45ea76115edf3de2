use clap::Parser;

fn main() {
    let cli = fcl_gpu::cli::Cli::parse();
    if let Err(e) = fcl_gpu::cli::run(cli) {
        // One line, no backtrace: the message names the file and what is wrong.
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}
