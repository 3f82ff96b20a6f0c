//! The channels a stress test impairs (`--channel`): one link of the chain — measurement
//! (plant → estimator), estimate (estimator → controller), command (controller → plant) —
//! or `all`, the impairment split over the three links.
//!
//! # The split of `all`
//!
//! A sample's way round the loop crosses the three links in the order measurement,
//! estimate, command, so `all` gives each link a share such that the chain as a whole sees
//! the impairment given:
//!
//! - the **delay** and the **jitter** scale in whole milliseconds when the total is whole,
//!   the remainder going to the earlier links (20 ms → 7, 7, 6; 5 ms → 2, 2, 1; 1 ms →
//!   1, 0, 0), in thirds otherwise (2.5 ms → 2.5/3 each). The delays add up to the total;
//!   the three jitters add up to one of the same largest value (uniform) or mean
//!   (exponential), though not of the same distribution;
//! - the **drop** probability per link is `1 − (1 − p)^(1/3)`, so that a sample's chain
//!   is lost (some link drops it) with probability `p`;
//! - the **decimation** `--every n` acts on the first link only: one measurement in `n`
//!   enters the chain (the same `n` on every link would decimate the commands once more).

use anyhow::{Result, bail};

/// The channels `--channel` takes: the three links in chain order, then `all`.
pub const CHANNELS: [&str; 4] = ["measurement", "estimate", "command", "all"];

/// A `--channel` value.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Channel {
    /// Plant → estimator.
    Measurement,
    /// Estimator → controller.
    Estimate,
    /// Controller → plant.
    Command,
    /// The three links, the impairment split over them (module docs).
    All,
}

/// The links, in chain order.
pub const LINKS: [Channel; 3] = [Channel::Measurement, Channel::Estimate, Channel::Command];

/// What one link's `[[impairment]]` entry holds at one point of a stress grid.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Share {
    /// Fixed delay, ms.
    pub delay_ms: f64,
    /// Jitter scale, ms.
    pub jitter_ms: f64,
    /// Drop probability.
    pub drop_prob: f64,
    /// Decimation.
    pub every: u32,
}

impl Share {
    /// No impairment: the entry of a link the point's channel does not touch.
    pub const NONE: Share = Share { delay_ms: 0.0, jitter_ms: 0.0, drop_prob: 0.0, every: 1 };
}

impl Channel {
    /// Its name on the command line and in the scenario (`channel = "…"`).
    pub fn name(self) -> &'static str {
        match self {
            Channel::Measurement => "measurement",
            Channel::Estimate => "estimate",
            Channel::Command => "command",
            Channel::All => "all",
        }
    }

    fn of(name: &str) -> Option<Channel> {
        [Channel::Measurement, Channel::Estimate, Channel::Command, Channel::All].into_iter().find(|c| c.name() == name)
    }

    /// Whether it impairs `link` (one of [`LINKS`]).
    pub fn touches(self, link: Channel) -> bool {
        self == Channel::All || self == link
    }

    /// The entry of `link` when this channel is impaired by `total` (the impairment as
    /// given: of the whole chain for `all`, module docs).
    pub fn share(self, link: Channel, total: Share) -> Share {
        if self != Channel::All {
            return if self == link { total } else { Share::NONE };
        }
        let i = LINKS.iter().position(|&l| l == link).unwrap_or(0);
        Share {
            delay_ms: split_ms(total.delay_ms)[i],
            jitter_ms: split_ms(total.jitter_ms)[i],
            drop_prob: split_drop(total.drop_prob),
            every: if i == 0 { total.every } else { 1 },
        }
    }
}

/// `total` ms over the three links in chain order: whole milliseconds when `total` is
/// whole, the remainder to the earlier links (20 → 7, 7, 6); thirds otherwise.
pub fn split_ms(total: f64) -> [f64; 3] {
    if total.fract() == 0.0 && (0.0..=MAX_WHOLE_MS).contains(&total) {
        let n = total as u64;
        let (base, rest) = (n / 3, n % 3);
        [base + u64::from(rest > 0), base + u64::from(rest > 1), base].map(|x| x as f64)
    } else {
        [total / 3.0; 3]
    }
}

/// Whole totals up to here are split in whole milliseconds (every one a stress test takes:
/// its lists reach 10 s).
const MAX_WHOLE_MS: f64 = 1e15;

/// The drop probability of each of three links such that the chain loses a sample with
/// probability `p`: `1 − (1 − p)^(1/3)`.
pub fn split_drop(p: f64) -> f64 {
    1.0 - (1.0 - p).cbrt()
}

/// `--channel estimate,command,all`: known channels, each once, in the order given.
pub fn parse_channels(spec: &str) -> Result<Vec<Channel>> {
    let mut v: Vec<Channel> = Vec::new();
    for c in spec.split(',').map(str::trim) {
        let Some(ch) = Channel::of(c) else {
            bail!("--channel {spec:?}: {c:?} is not a channel (one of: {})", CHANNELS.join(", "));
        };
        if v.contains(&ch) {
            bail!("--channel {spec:?}: {c} is given twice");
        }
        v.push(ch);
    }
    Ok(v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_whole_total_splits_in_whole_ms_the_remainder_to_the_earlier_links() {
        assert_eq!(split_ms(20.0), [7.0, 7.0, 6.0]);
        assert_eq!(split_ms(5.0), [2.0, 2.0, 1.0]);
        assert_eq!(split_ms(1.0), [1.0, 0.0, 0.0]);
        assert_eq!(split_ms(9.0), [3.0, 3.0, 3.0]);
        assert_eq!(split_ms(0.0), [0.0, 0.0, 0.0]);
        assert_eq!(split_ms(10_000.0).iter().sum::<f64>(), 10_000.0);
    }

    #[test]
    fn a_fractional_total_splits_in_thirds() {
        let third = 2.5 / 3.0;
        assert_eq!(split_ms(2.5), [third, third, third]);
        assert!((split_ms(2.5).iter().sum::<f64>() - 2.5).abs() < 1e-12);
        assert_eq!(split_ms(0.5), [0.5 / 3.0; 3]);
    }

    #[test]
    fn the_chain_of_three_links_loses_a_sample_with_the_given_probability() {
        assert_eq!(split_drop(0.0), 0.0, "no drop stays exactly none");
        for p in [0.01, 0.1, 0.3, 0.5, 0.9] {
            let q = split_drop(p);
            assert!(q > 0.0 && q < p, "{p}: {q}");
            let lost = 1.0 - (1.0 - q).powi(3);
            assert!((lost - p).abs() < 1e-14, "{p}: the chain loses {lost}");
        }
        assert!((split_drop(0.01) - 0.003344507).abs() < 1e-9);
    }

    #[test]
    fn all_shares_the_impairment_a_single_channel_keeps_it_to_its_link() {
        let total = Share { delay_ms: 20.0, jitter_ms: 5.0, drop_prob: 0.1, every: 4 };
        let shares = LINKS.map(|l| Channel::All.share(l, total));
        assert_eq!(shares.map(|s| s.delay_ms), [7.0, 7.0, 6.0]);
        assert_eq!(shares.map(|s| s.jitter_ms), [2.0, 2.0, 1.0]);
        assert_eq!(shares.map(|s| s.drop_prob), [split_drop(0.1); 3]);
        assert_eq!(shares.map(|s| s.every), [4, 1, 1], "decimated once, as the chain enters");
        assert_eq!(LINKS.map(|l| Channel::Estimate.share(l, total)), [Share::NONE, total, Share::NONE]);
        assert!(LINKS.iter().all(|&l| Channel::All.touches(l)));
        assert!(Channel::Command.touches(Channel::Command) && !Channel::Command.touches(Channel::Estimate));
    }

    #[test]
    fn channels_parse_in_order_or_are_refused_naming_the_flag() {
        assert_eq!(parse_channels("estimate").unwrap(), [Channel::Estimate]);
        assert_eq!(parse_channels("all, command").unwrap(), [Channel::All, Channel::Command]);
        let e = parse_channels("estimate,truth").unwrap_err().to_string();
        assert!(e.contains("--channel") && e.contains("\"truth\"") && e.contains("all"), "{e}");
        let e = parse_channels("all,estimate,all").unwrap_err().to_string();
        assert!(e.contains("--channel") && e.contains("all is given twice"), "{e}");
        assert!(parse_channels("").unwrap_err().to_string().contains("--channel"));
    }
}
