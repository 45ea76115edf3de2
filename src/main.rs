//! The `fcl-gpu` command-line tool; everything it does is in [`fcl_gpu::cli`].

use clap::Parser;

fn main() {
    quiet_mesa_runtime_dir();
    let cli = fcl_gpu::cli::Cli::parse();
    if let Err(e) = fcl_gpu::cli::run(cli) {
        // One line, no backtrace: the message names the file and what is wrong.
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}

/// Mesa's Vulkan drivers print "XDG_RUNTIME_DIR is invalid or not set" on every device
/// creation when the variable is missing (containers, CI). Point it at a private folder of our
/// own before any thread exists; a value the user set is left alone.
fn quiet_mesa_runtime_dir() {
    #[cfg(target_os = "linux")]
    if std::env::var_os("XDG_RUNTIME_DIR").is_none() {
        use std::os::unix::fs::PermissionsExt;
        // One folder per user, reused by every run (no litter in /tmp).
        let uid = std::fs::read_to_string("/proc/self/status")
            .ok()
            .and_then(|s| {
                s.lines()
                    .find(|l| l.starts_with("Uid:"))
                    .and_then(|l| l.split_whitespace().nth(1).map(str::to_owned))
            })
            .unwrap_or_else(|| "0".into());
        let dir = std::env::temp_dir().join(format!("fcl-gpu-runtime-{uid}"));
        if std::fs::create_dir_all(&dir).is_ok()
            && std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o700)).is_ok()
        {
            // SAFETY-relevant: set_var before any other thread is started (first call in main).
            std::env::set_var("XDG_RUNTIME_DIR", &dir);
        }
    }
}
