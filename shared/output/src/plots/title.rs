//! Titles that stay on the canvas. plotters centres a title and lets a long one (a run folder's
//! path) run off both edges, so each line is set at the largest size that fits the canvas and,
//! at the smallest, shortened in the middle, where a path's least telling part is.

use super::style::{FONT, MARGIN, WIDTH};
use super::PlotError;
use plotters::prelude::*;

/// The size a title line is set at when it fits.
pub(super) const TITLE_SIZE: u32 = 26;
/// The smallest size a title line is shrunk to before it is shortened.
const SMALLEST_TITLE_SIZE: u32 = 16;
/// A subtitle (a sweep's uncertainty) is set this much smaller than the title.
pub(super) const SUBTITLE_SIZE: u32 = 18;

/// The width a title line may take: the canvas less a margin each side.
pub(super) const TITLE_ROOM: u32 = WIDTH - 2 * MARGIN;

/// A line of text as it is drawn.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Line {
    pub(super) text: String,
    pub(super) size: u32,
}

/// The font of a title (bold) or a subtitle (regular) line.
pub(super) fn title_font(size: u32, style: FontStyle) -> FontDesc<'static> {
    FontDesc::new(FontFamily::Name(FONT), f64::from(size), style)
}

/// `text` set at `size` or smaller (down to the smallest title size) so that it fits
/// [`TITLE_ROOM`]; shortened with an ellipsis if even the smallest is too wide.
pub(super) fn fit_title(text: &str, size: u32, style: FontStyle) -> Result<Line, PlotError> {
    let width = |t: &str, s: u32| {
        title_font(s, style)
            .box_size(t)
            .map(|(w, _)| w)
            .map_err(|e| PlotError::Font(format!("cannot measure a title: {e}")))
    };
    fit(text, size, TITLE_ROOM, width)
}

/// Draws `lines` (a title, then any subtitles) centred at the top of `area` and returns the
/// area under them.
pub(super) fn titled<'a>(
    area: &super::frame::Area<'a>,
    lines: &[(&str, u32, FontStyle)],
) -> Result<super::frame::Area<'a>, PlotError> {
    let mut below = area.clone();
    for &(text, size, style) in lines {
        let line = fit_title(text, size, style)?;
        let font = TextStyle::from(title_font(line.size, style)).color(&BLACK);
        below = below.titled(&line.text, font)?;
    }
    Ok(below)
}

/// The fitting of [`fit_title`], over any measure of width (px of `text` at `size`).
pub(super) fn fit<E>(
    text: &str,
    size: u32,
    room: u32,
    width: impl Fn(&str, u32) -> Result<u32, E>,
) -> Result<Line, E> {
    let smallest = SMALLEST_TITLE_SIZE.min(size);
    for s in (smallest..=size).rev() {
        if width(text, s)? <= room {
            return Ok(Line {
                text: text.to_string(),
                size: s,
            });
        }
    }
    let chars: Vec<char> = text.chars().collect();
    // Drop one character at a time from the middle: at most as many steps as characters.
    for dropped in 1..=chars.len() {
        let keep = chars.len() - dropped;
        let head = keep.div_ceil(2);
        let tail = keep - head;
        let shortened: String = chars[..head]
            .iter()
            .chain(std::iter::once(&'…'))
            .chain(&chars[chars.len() - tail..])
            .collect();
        if width(&shortened, smallest)? <= room {
            return Ok(Line {
                text: shortened,
                size: smallest,
            });
        }
    }
    Ok(Line {
        text: String::new(),
        size: smallest,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every character 10 px wide at size 20, in proportion at other sizes.
    fn monospace(text: &str, size: u32) -> Result<u32, ()> {
        Ok(text.chars().count() as u32 * size / 2)
    }

    #[test]
    fn a_title_that_fits_keeps_its_size_and_text() {
        let line = fit("velocity tracking", 26, 1176, monospace).unwrap();
        assert_eq!(
            line,
            Line {
                text: "velocity tracking".into(),
                size: 26
            }
        );
    }

    #[test]
    fn a_long_title_shrinks_then_loses_its_middle() {
        // 100 characters: 1300 px at 26, 1200 px at 24, 800 px at 16.
        let text = "a".repeat(50) + &"b".repeat(50);
        let line = fit(&text, 26, 1000, monospace).unwrap();
        assert_eq!(line.size, 20);
        assert_eq!(line.text, text);
        let line = fit(&text, 26, 400, monospace).unwrap();
        // 400 px at 16 is 50 characters: 25 + the ellipsis + 24.
        assert_eq!(line.size, 16);
        assert_eq!(line.text, "a".repeat(25) + "…" + &"b".repeat(24));
        assert_eq!(fit(&text, 26, 4, monospace).unwrap().text, "");
    }

    #[test]
    fn a_run_folders_path_fits_the_canvas_in_the_real_font() {
        super::super::fonts::ensure_font().unwrap();
        let title = format!(
            "replay of /work/a/rather/deep/folder/runs/run-slalom-disturbed-2026-12-22T12-53-12/{}run.mcap — recorded and replayed torques",
            "sub/".repeat(20)
        );
        let line = fit_title(&title, TITLE_SIZE, FontStyle::Bold).unwrap();
        let (w, _) = title_font(line.size, FontStyle::Bold)
            .box_size(&line.text)
            .unwrap();
        assert!(w <= TITLE_ROOM, "{w} px > {TITLE_ROOM} px");
        assert!(line.text.starts_with("replay of /work/"), "{}", line.text);
        assert!(
            line.text.ends_with("recorded and replayed torques"),
            "{}",
            line.text
        );
    }
}
