//! The plots' font, read from disk the first time a figure is drawn.
//!
//! plotters renders text with ab_glyph from font bytes registered at run time. Its other text
//! backend (`ttf`) links fontconfig and freetype, and with them five more shared libraries, into
//! every binary that can draw. The dynamic loader then maps and relocates them at every start,
//! `--no-plots` or `--version` included. Loading a font file here costs that only to the runs
//! that draw.

use super::style::FONT;
use super::PlotError;
use plotters::style::{register_font, FontStyle};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// A font file to use instead of the search below (regular face; bold falls back to it).
pub const FONT_ENV: &str = "CLMR_PLOT_FONT";

/// (regular, bold) in the places the common distributions install them. DejaVu first: it is
/// what `.ci/run` installs and it has every glyph the labels use (ψ, σ, τ, subscripts, ½).
const KNOWN: &[(&str, &str)] = &[
    (
        "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
        "/usr/share/fonts/truetype/dejavu/DejaVuSans-Bold.ttf",
    ),
    (
        "/usr/share/fonts/dejavu-sans-fonts/DejaVuSans.ttf",
        "/usr/share/fonts/dejavu-sans-fonts/DejaVuSans-Bold.ttf",
    ),
    (
        "/usr/share/fonts/dejavu/DejaVuSans.ttf",
        "/usr/share/fonts/dejavu/DejaVuSans-Bold.ttf",
    ),
    (
        "/usr/share/fonts/TTF/DejaVuSans.ttf",
        "/usr/share/fonts/TTF/DejaVuSans-Bold.ttf",
    ),
    (
        "/usr/local/share/fonts/dejavu/DejaVuSans.ttf",
        "/usr/local/share/fonts/dejavu/DejaVuSans-Bold.ttf",
    ),
    (
        "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
        "/usr/share/fonts/truetype/liberation/LiberationSans-Bold.ttf",
    ),
    (
        "/usr/share/fonts/liberation-sans/LiberationSans-Regular.ttf",
        "/usr/share/fonts/liberation-sans/LiberationSans-Bold.ttf",
    ),
    (
        "/System/Library/Fonts/Supplemental/Arial.ttf",
        "/System/Library/Fonts/Supplemental/Arial Bold.ttf",
    ),
    ("/Library/Fonts/Arial.ttf", "/Library/Fonts/Arial Bold.ttf"),
];

/// Searched, a few levels deep, when no known path exists.
const FONT_DIRS: &[&str] = &["/usr/share/fonts", "/usr/local/share/fonts"];

/// Registers the plots' font once per process; later calls return the first call's result.
pub(super) fn ensure_font() -> Result<(), PlotError> {
    static LOADED: OnceLock<Result<(), String>> = OnceLock::new();
    LOADED.get_or_init(load).clone().map_err(PlotError::Font)
}

fn load() -> Result<(), String> {
    let (regular, bold) = match std::env::var_os(FONT_ENV) {
        Some(path) => (PathBuf::from(path), None),
        None => find().ok_or_else(|| {
            format!(
                "no TrueType font for the plots' text: none of the usual files ({}) exists and \
                 none was found under {}; install DejaVu (fonts-dejavu-core) or set {FONT_ENV} \
                 to a .ttf file, or pass --no-plots",
                KNOWN[0].0,
                FONT_DIRS.join(", ")
            )
        })?,
    };
    register(&regular, FontStyle::Normal)?;
    if let Some(bold) = bold.filter(|p| p.is_file()) {
        // A missing or unreadable bold face only costs the titles their weight.
        let _ = register(&bold, FontStyle::Bold);
    }
    Ok(())
}

fn register(path: &Path, style: FontStyle) -> Result<(), String> {
    let bytes = std::fs::read(path).map_err(|e| format!("font {}: {e}", path.display()))?;
    // plotters keeps fonts for the whole process; one leaked copy per face is that lifetime.
    let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
    register_font(FONT, style, bytes)
        .map_err(|_| format!("font {}: not a TrueType/OpenType font", path.display()))
}

/// (regular, bold): a known pair first, else the best-named sans face under [`FONT_DIRS`].
fn find() -> Option<(PathBuf, Option<PathBuf>)> {
    if let Some((regular, bold)) = KNOWN.iter().find(|(r, _)| Path::new(r).is_file()) {
        return Some((regular.into(), Some(bold.into())));
    }
    let mut files = Vec::new();
    for dir in FONT_DIRS {
        collect_fonts(Path::new(dir), 4, &mut files);
    }
    files
        .into_iter()
        .filter_map(|p| rank(&p).map(|r| (r, p)))
        .min_by(|a, b| a.0.cmp(&b.0).then_with(|| a.1.cmp(&b.1)))
        .map(|(_, p)| (p, None))
}

fn collect_fonts(dir: &Path, depth: usize, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let path = entry.path();
        if path.is_dir() {
            if depth > 0 {
                collect_fonts(&path, depth - 1, out);
            }
        } else if path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("ttf") || e.eq_ignore_ascii_case("otf"))
        {
            out.push(path);
        }
    }
}

/// Lower is better; `None` for faces the labels should not be set in (slanted, bold, symbols).
fn rank(path: &Path) -> Option<u8> {
    let name = path.file_stem()?.to_string_lossy().to_ascii_lowercase();
    let styled = [
        "bold",
        "italic",
        "oblique",
        "light",
        "thin",
        "condensed",
        "math",
    ];
    if styled.iter().any(|s| name.contains(s)) {
        return None;
    }
    Some(if name == "dejavusans" {
        0
    } else if name.contains("sans") && !name.contains("mono") {
        1
    } else if !name.contains("mono") && !name.contains("symbol") && !name.contains("emoji") {
        2
    } else {
        3
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn upright_sans_faces_rank_first() {
        let r = |name: &str| rank(Path::new(name));
        assert_eq!(r("/x/DejaVuSans.ttf"), Some(0));
        assert_eq!(r("/x/LiberationSans-Regular.ttf"), Some(1));
        assert_eq!(r("/x/DejaVuSerif.ttf"), Some(2));
        assert_eq!(r("/x/DejaVuSansMono.ttf"), Some(3));
        assert_eq!(r("/x/DejaVuSans-Bold.ttf"), None);
        assert_eq!(r("/x/DejaVuSans-Oblique.ttf"), None);
    }

    #[test]
    fn a_font_is_found_and_registers() {
        // The plots tests need one anyway; this names the cause when it is missing.
        ensure_font().unwrap();
        ensure_font().unwrap();
    }
}
