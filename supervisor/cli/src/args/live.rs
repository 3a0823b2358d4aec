//! `--live [ADDR]` and `--live-rate HZ`, the flags `supervisor run` and `supervisor soak` share
//! (the soak serves each of its runs), resolved into [`LiveOptions`].

use clap::Args;
use contract::{ConfigError, COMMAND_LINE};
use std::net::{SocketAddr, ToSocketAddrs};
use supervisor_core::live::LiveOptions;

/// Where `--live` alone listens.
pub const DEFAULT_ADDR: &str = "127.0.0.1:8765";

/// The live flags of `supervisor run` (and `supervisor soak`, which passes them to every run).
#[derive(Debug, Clone, Default, Args)]
pub struct LiveArgs {
    /// Serve the run live to Foxglove (Open connection → ws://localhost:8765). ADDR is the
    /// address to listen on, 127.0.0.1:8765 unless given; 0.0.0.0:8765 accepts other machines.
    #[arg(
        long,
        value_name = "ADDR",
        num_args = 0..=1,
        default_missing_value = DEFAULT_ADDR
    )]
    pub live: Option<String>,
    /// Thin /state and /torque to at most HZ messages per second each for the live view (the
    /// recording keeps every sample). Default: all of them, 1 kHz.
    #[arg(
        long,
        value_name = "HZ",
        requires = "live",
        allow_negative_numbers = true
    )]
    pub live_rate: Option<f64>,
}

impl LiveArgs {
    /// The options, or `None` without `--live`; a bad address or rate is refused by flag.
    pub fn resolve(&self) -> Result<Option<LiveOptions>, ConfigError> {
        let Some(addr) = &self.live else {
            return Ok(None);
        };
        let addr = parse_addr(addr)?;
        let rate_hz = match self.live_rate {
            None => None,
            Some(hz) if hz.is_finite() && hz > 0.0 => Some(hz),
            Some(hz) => {
                return Err(ConfigError::new(
                    COMMAND_LINE,
                    "--live-rate",
                    format!("is {hz}; it must be a finite number of messages per second > 0"),
                ))
            }
        };
        Ok(Some(LiveOptions { addr, rate_hz }))
    }
}

/// `HOST:PORT`, the host a name or an IP address.
fn parse_addr(text: &str) -> Result<SocketAddr, ConfigError> {
    let refuse = |reason: String| ConfigError::new(COMMAND_LINE, "--live", reason);
    if let Ok(addr) = text.parse::<SocketAddr>() {
        return Ok(addr);
    }
    let (host, port) = text.rsplit_once(':').ok_or_else(|| {
        refuse(format!(
            "`{text}` is not an address to listen on: expected HOST:PORT, e.g. {DEFAULT_ADDR} or 0.0.0.0:8765"
        ))
    })?;
    let port = port
        .parse::<u16>()
        .map_err(|_| refuse(format!("`{port}` in `{text}` is not a port (0-65535)")))?;
    (host, port)
        .to_socket_addrs()
        .ok()
        .and_then(|mut found| found.next())
        .ok_or_else(|| refuse(format!("`{host}` in `{text}` is not a known host")))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args(live: Option<&str>, rate: Option<f64>) -> LiveArgs {
        LiveArgs {
            live: live.map(str::to_string),
            live_rate: rate,
        }
    }

    #[test]
    fn addresses_and_rates_are_resolved_or_refused_by_flag() {
        assert_eq!(args(None, None).resolve().unwrap(), None);
        let default = args(Some(DEFAULT_ADDR), None).resolve().unwrap().unwrap();
        assert_eq!(default.addr, "127.0.0.1:8765".parse().unwrap());
        assert_eq!(default.rate_hz, None);
        let any = args(Some("0.0.0.0:9001"), Some(50.0))
            .resolve()
            .unwrap()
            .unwrap();
        assert_eq!((any.addr.port(), any.rate_hz), (9001, Some(50.0)));
        let named = args(Some("localhost:8766"), None)
            .resolve()
            .unwrap()
            .unwrap();
        assert!(named.addr.ip().is_loopback() && named.addr.port() == 8766);
        for (bad, says) in [
            ("8765", "expected HOST:PORT"),
            ("127.0.0.1:99999", "is not a port"),
            ("127.0.0.1:", "is not a port"),
            ("no-such-host.invalid:8765", "is not a known host"),
        ] {
            let err = args(Some(bad), None).resolve().unwrap_err();
            assert_eq!(err.field, "--live", "{bad}");
            assert!(err.reason.contains(says), "{bad}: {err}");
        }
        for bad in [0.0, -5.0, f64::NAN, f64::INFINITY] {
            let err = args(Some(DEFAULT_ADDR), Some(bad)).resolve().unwrap_err();
            assert_eq!(err.field, "--live-rate", "{bad}");
        }
    }
}
