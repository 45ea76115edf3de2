//! `fcl-gpu render`: a PNG of a mesh, optionally as a heat map of its error.

use super::common::*;
use super::RenderArgs;
use crate::gpu::GpuContext;
use crate::render::{self, Shading};
use crate::{io, Error, Result};

/// Runs `fcl-gpu render`.
pub fn run(a: RenderArgs, quiet: bool) -> Result<()> {
    let mut reads = vec![a.input.as_path()];
    reads.extend(a.clean.as_deref());
    check_output(&a.output, &reads, a.force)?;
    let mesh = load(&a.input, quiet)?.mesh;
    let colors = match &a.clean {
        Some(c) => {
            let clean = load(c, quiet)?.mesh;
            let err = render::face_errors_deg(&mesh, &clean)?;
            Some(
                err.iter()
                    .map(|&e| render::heat(e, a.max_deg))
                    .collect::<Vec<_>>(),
            )
        }
        None => None,
    };
    let ctx = GpuContext::new()?;
    let shading = if a.smooth {
        Shading::Smooth
    } else {
        Shading::Flat
    };
    let mut img = render::render(
        &ctx.device,
        &ctx.queue,
        &mesh,
        a.size,
        a.view,
        shading,
        colors.as_deref(),
    )?;
    if colors.is_some() {
        render::color_bar(&mut img, a.max_deg);
    }
    if let Some(e) = ctx.take_error() {
        return Err(Error::Gpu(e));
    }
    io::write_atomic(&a.output, &png_bytes(&img)?)?;
    say(
        quiet,
        &format!(
            "wrote {} ({}×{})",
            a.output.display(),
            img.width,
            img.height
        ),
    );
    Ok(())
}

/// A PNG of `img`.
pub(super) fn png_bytes(img: &render::Image) -> Result<Vec<u8>> {
    let mut out = Vec::new();
    let mut enc = png::Encoder::new(&mut out, img.width, img.height);
    enc.set_color(png::ColorType::Rgba);
    enc.set_depth(png::BitDepth::Eight);
    enc.write_header()
        .and_then(|mut w| w.write_image_data(&img.rgba))
        .map_err(|e| Error::Format(format!("png: {e}")))?;
    Ok(out)
}
