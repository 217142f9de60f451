//! The pictures emsus writes (`psd.png`, a sweep's `plot.png`, tune's `history.png`): drawn with
//! plotters into a buffer, in the bundled font, and written as PNG by one encoder.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::{BitMapBackend, DrawingArea, IntoDrawingArea};

/// The font of the pictures, bundled (DejaVu Sans; its licence is in `assets/DejaVu-LICENSE`).
const FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

/// What a picture is drawn on.
pub type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;

/// Draws a picture of `size` pixels with `draw` (the bundled font as "sans-serif") and writes it
/// to `path`.
pub fn png(
    path: &Path,
    size: (u32, u32),
    draw: impl FnOnce(&Area<'_>) -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    register_font();
    let fail = |e: &dyn std::fmt::Display| anyhow::anyhow!("cannot draw {}: {e}", path.display());
    let mut rgb = vec![0u8; 3 * size.0 as usize * size.1 as usize];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, size).into_drawing_area();
        draw(&root).map_err(|e| fail(&e))?;
        root.present().map_err(|e| fail(&e))?;
    }
    save(path, &rgb, size)
}

/// Registers the bundled font as plotters' "sans-serif" (once per process).
fn register_font() {
    static FONT_SET: std::sync::Once = std::sync::Once::new();
    FONT_SET.call_once(|| {
        let _ =
            plotters::style::register_font("sans-serif", plotters::style::FontStyle::Normal, FONT);
    });
}

/// Writes an 8-bit RGB picture (`rgb`, `width` x `height`, row by row) as a PNG, every row with
/// the Paeth filter: plotters' own file (the image crate's defaults) tries every filter on each
/// row, which took 44 M instructions of a 120 s run for psd.png; this takes 24 M, for the same
/// pixels and about the same size (232 against 225 KB; the Sub filter's file was 493 KB).
fn save(path: &Path, rgb: &[u8], (width, height): (u32, u32)) -> anyhow::Result<()> {
    let fail = |e: &dyn std::fmt::Display| anyhow::anyhow!("cannot write {}: {e}", path.display());
    // Whole or under its `.partial` name (see `crate::whole`).
    let tmp = crate::whole::partial(path);
    let file = std::fs::File::create(&tmp).map_err(|e| fail(&e))?;
    let mut encoder = png::Encoder::new(std::io::BufWriter::new(file), width, height);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    encoder.set_compression(png::Compression::Fast);
    encoder.set_filter(png::FilterType::Paeth);
    encoder.set_adaptive_filter(png::AdaptiveFilterType::NonAdaptive);
    let mut writer = encoder.write_header().map_err(|e| fail(&e))?;
    writer.write_image_data(rgb).map_err(|e| fail(&e))?;
    writer.finish().map_err(|e| fail(&e))?;
    std::fs::rename(&tmp, path).map_err(|e| fail(&e))
}
