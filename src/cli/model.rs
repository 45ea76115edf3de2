//! `fcl-gpu model` (init, convert, graft, info), `fcl-gpu plot` and `fcl-gpu info`.

use super::common::*;
use super::{ModelCommand, PlotArgs};
use crate::net::{Config, Model};
use crate::{gpu, io, Result};
use std::path::Path;

/// Runs `fcl-gpu model ...`.
pub fn run(cmd: ModelCommand, quiet: bool) -> Result<()> {
    match cmd {
        ModelCommand::Init { config, seed, out } => {
            check_output(&out.output, &[Path::new(&config)], out.force)?;
            let m = Model::init(Config::from_name_or_file(&config)?, seed)?;
            m.save(&out.output, out.precision())?;
            say(
                quiet,
                &format!(
                    "wrote {} ({} config, {} parameters, seed {seed})",
                    out.output.display(),
                    m.config.name,
                    m.config.parameter_count()
                ),
            );
            Ok(())
        }
        ModelCommand::Convert { input, out } => {
            check_output(&out.output, &[&input], out.force)?;
            let m = Model::load(&input)?;
            m.save(&out.output, out.precision())?;
            say(
                quiet,
                &format!(
                    "wrote {} ({})",
                    out.output.display(),
                    if out.f16 { "f16" } else { "f32" }
                ),
            );
            Ok(())
        }
        ModelCommand::Graft {
            input,
            from,
            module,
            out,
        } => {
            let base_file = model_file(&from);
            let mut reads = vec![input.as_path()];
            reads.extend(base_file);
            check_output(&out.output, &reads, out.force)?;
            let base = load_model(base_file)?;
            let m = Model::load(&input)?.graft(&base, module.module())?;
            m.save(&out.output, out.precision())?;
            say(
                quiet,
                &format!(
                    "wrote {} ({} from {from}, the rest from {})",
                    out.output.display(),
                    module.label(),
                    input.display()
                ),
            );
            Ok(())
        }
        ModelCommand::Info { file } => {
            let m = Model::load(&file)?;
            let c = &m.config;
            println!(
                "{}: config '{}' (format version {})",
                file.display(),
                c.name,
                c.version
            );
            println!(
                "  N = {}, r = {}, I = {}, slope = {}",
                c.n, c.r, c.mean_iters, c.slope
            );
            println!("  M_n: GraphConv {:?}, MLP {:?} → 1", c.mn_gc, c.mn_mlp);
            println!(
                "  classifier: GraphConv {:?}, FC {:?} → 4",
                c.cls_gc, c.cls_fc
            );
            println!(
                "  M_g: GraphConv {:?}, MLP {:?}, similarity FC {:?} → N",
                c.mg_gc, c.mg_mlp, c.sim_fc
            );
            println!("  parameters: {}", c.parameter_count());
            println!(
                "  FLOPs per patch (nominal): {:.1} M at 70 valid faces, {:.1} M at N = {}",
                c.flops_per_patch(70) / 1e6,
                c.flops_per_patch(c.n) / 1e6,
                c.n
            );
            Ok(())
        }
    }
}

/// Runs `fcl-gpu plot`.
pub fn plot(a: PlotArgs, quiet: bool) -> Result<()> {
    let PlotArgs { csv, output, force } = a;
    check_output(&output, &[&csv], force)?;
    let text = io::read_text_file(&csv)?;
    io::write_atomic(&output, &crate::train::plot::loss_png(&text)?)?;
    say(quiet, &format!("wrote {}", output.display()));
    Ok(())
}

/// Runs `fcl-gpu info`.
/// `fcl-gpu gpu-report`: the table on stdout, progress on stderr.
pub fn gpu_report(a: super::GpuReportArgs, quiet: bool) -> Result<()> {
    let opts = gpu::report::ReportOptions {
        quick: a.quick,
        peak_gflops: a.peak_gflops,
    };
    let pb = spinner(quiet, "GPU report");
    // Each row as it is measured, flushed: a report stopped part-way keeps what it measured.
    let emit = |text: &str| {
        use std::io::Write;
        pb.suspend(|| {
            let mut out = std::io::stdout().lock();
            let _ = out.write_all(text.as_bytes()).and_then(|_| out.flush());
        })
    };
    gpu::report::run(&opts, &|what| pb.set_message(what.to_string()), &emit)?;
    pb.finish_and_clear();
    Ok(())
}

/// `fcl-gpu info`: the adapters.
pub fn info() {
    let adapters = gpu::list_adapters();
    if adapters.is_empty() {
        println!(
            "no GPU adapter found (on Linux without a GPU: apt-get install mesa-vulkan-drivers, then WGPU_BACKEND=vulkan)"
        );
    }
    for a in adapters {
        println!("{}", a.describe());
    }
}
