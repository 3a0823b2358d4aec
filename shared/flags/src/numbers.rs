//! Numeric flag values as values, whatever their sign: clap reads `-1` after a flag as another
//! flag unless the flag allows it, so `--duration -1` would be "unexpected argument" instead of
//! our refusal naming the flag. Every numeric flag of `tuner` and `supervisor` sets
//! `allow_negative_numbers` (a list like `--gains -1,2,3,4`: `allow_hyphen_values`), and counts
//! parse with [`whole`], which words the refusal of a negative count.

use std::str::FromStr;

/// A count or a seed: a whole number ≥ 0.
pub fn whole<T: FromStr>(text: &str) -> Result<T, String> {
    text.trim()
        .parse()
        .map_err(|_| "it must be a whole number >= 0".to_string())
}

/// The long flags of `cmd` and its subcommands (hidden ones too) that take a value but read
/// `-1` as another flag; `not_numeric` are left out, and `lists` are tried with `-1,2`. For a
/// test of each binary's command line.
pub fn refusing_negative_values(
    cmd: &clap::Command,
    not_numeric: &[&str],
    lists: &[&str],
) -> Vec<String> {
    let mut refusing = Vec::new();
    // Built, an argument knows how many values it takes.
    let mut built = cmd.clone();
    built.build();
    visit(
        &built,
        &mut vec![cmd.get_name().to_string()],
        &mut |argv, arg| {
            let Some(long) = arg.get_long() else {
                return;
            };
            let takes_value = arg.get_num_args().is_some_and(|n| n.takes_values());
            if !takes_value || arg.is_positional() || not_numeric.contains(&long) {
                return;
            }
            let value = if lists.contains(&long) { "-1,2" } else { "-1" };
            let mut full = argv.to_vec();
            full.extend([format!("--{long}"), value.to_string()]);
            let parsed = cmd.clone().try_get_matches_from(&full);
            if parsed.is_err_and(|e| e.kind() == clap::error::ErrorKind::UnknownArgument) {
                refusing.push(full[1..].join(" "));
            }
        },
    );
    refusing
}

/// Calls `each(argv, arg)` for every argument of `cmd` and of its subcommands, `argv` the words
/// that reach the (sub)command.
fn visit(
    cmd: &clap::Command,
    argv: &mut Vec<String>,
    each: &mut impl FnMut(&[String], &clap::Arg),
) {
    for arg in cmd.get_arguments() {
        each(argv, arg);
    }
    for sub in cmd.get_subcommands() {
        argv.push(sub.get_name().to_string());
        visit(sub, argv, each);
        argv.pop();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::{Arg, Command};

    #[test]
    fn a_negative_count_is_refused_in_words() {
        assert_eq!(whole::<u64>("7"), Ok(7));
        assert_eq!(
            whole::<usize>("-1"),
            Err("it must be a whole number >= 0".to_string())
        );
        assert!(whole::<u32>("1.5").is_err());
    }

    #[test]
    fn flags_that_read_minus_one_as_a_flag_are_found() {
        let cmd = Command::new("bin").subcommand(
            Command::new("sub")
                .arg(Arg::new("plain").long("plain"))
                .arg(
                    Arg::new("signed")
                        .long("signed")
                        .allow_negative_numbers(true),
                )
                .arg(Arg::new("list").long("list").allow_hyphen_values(true))
                .arg(Arg::new("name").long("name")),
        );
        assert_eq!(
            refusing_negative_values(&cmd, &["name"], &["list"]),
            ["sub --plain -1"]
        );
    }
}
