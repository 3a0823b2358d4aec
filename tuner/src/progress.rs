//! Progress bars on stderr for the long commands; hidden when stderr is not a terminal.

/// One tick per optimiser iteration, with the best fitness so far as its message.
pub fn iteration_bar(iterations: usize, prefix: String) -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::with_draw_target(
        Some(iterations as u64),
        indicatif::ProgressDrawTarget::stderr(),
    );
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{prefix} [{bar:30}] {pos}/{len} iterations, best {msg} ({elapsed})",
        )
        .expect("the template is valid")
        .progress_chars("=> "),
    );
    bar.set_prefix(prefix);
    bar
}

/// One tick per run of a sweep.
pub fn runs_bar(runs: u64) -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::new(runs);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{prefix} [{bar:40}] {pos}/{len} runs ({per_sec}, eta {eta})",
        )
        .expect("a valid template")
        .progress_chars("=> "),
    );
    bar.set_prefix("sweep");
    bar
}
