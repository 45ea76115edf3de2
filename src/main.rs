//! The `fcl-gpu` command-line tool; everything it does is in [`fcl_gpu::cli`].

use clap::Parser;

/// The exit-code rule of every command (docs/cli.md, "Errors"): 0 done, 1 the work failed, 2 the
/// command line was refused before any work; each error is one `error:` line.
fn main() {
    quiet_mesa_runtime_dir();
    let cli = match fcl_gpu::cli::Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            use clap::error::ErrorKind;
            if matches!(
                e.kind(),
                ErrorKind::DisplayHelp
                    | ErrorKind::DisplayVersion
                    | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand
            ) {
                e.exit();
            }
            // clap's message without its usage block: the first line, and the command's
            // --help for the rest.
            let text = e.render().to_string();
            let first = text
                .lines()
                .find(|l| !l.trim().is_empty())
                .unwrap_or("error");
            let first = first.strip_prefix("error: ").unwrap_or(first);
            eprintln!("error: {} (see --help)", fcl_gpu::cli::one_line(first));
            std::process::exit(2);
        }
    };
    if let Err(e) = fcl_gpu::cli::run(cli) {
        // One line, no backtrace: the message names the file and what is wrong.
        eprintln!("error: {}", fcl_gpu::cli::one_line(&e.to_string()));
        let code = if matches!(e, fcl_gpu::Error::Usage(_)) {
            2
        } else {
            1
        };
        std::process::exit(code);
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
