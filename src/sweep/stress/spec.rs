//! What a stress test runs: its flags parsed and checked, the scenario it sweeps (the
//! given file with one `[[impairment]]` table appended per link its channels touch) and its
//! grid, each point's overrides computed here ([`StressSpec::point_sets`]).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};

use super::channel::{Channel, LINKS, Share};
use crate::sweep::plan::{Axis, AxisValue, SweepSpec, split_list};

/// The controller designs compared: the name and the `controller.delay_compensation` value.
pub const DESIGNS: [(&str, &str); 2] = [("paper", "none"), ("predict", "predict")];

/// The key the delay-tolerant design's command latency is set by.
const COMMAND_LATENCY: &str = "controller.delay.command_latency_ms";

/// The distributions of the extra (jitter) delay.
pub const JITTERS: [&str; 2] = ["uniform", "exponential"];

/// What to stress.
#[derive(Clone, Debug)]
pub struct StressSpec {
    /// The scenario file.
    pub scenario: PathBuf,
    /// `--set` overrides.
    pub sets: Vec<String>,
    /// The channels, each impaired in runs of its own (`--channel`).
    pub channels: Vec<Channel>,
    /// Fixed delays, ms.
    pub delay_ms: Vec<f64>,
    /// Jitter (extra delay) scales, ms.
    pub jitter_ms: Vec<f64>,
    /// Jitter distribution.
    pub jitter: String,
    /// Drop probabilities.
    pub drop_prob: Vec<f64>,
    /// Decimation (every n-th sample passes).
    pub every: u32,
    /// Designs by name.
    pub designs: Vec<String>,
    /// Seeds.
    pub seeds: Vec<u64>,
}

/// What [`StressSpec::sweep_spec`] makes: the sweep over the written scenario, and the
/// index of the first appended `[[impairment]]` entry.
#[derive(Clone, Debug)]
pub struct StressSweep {
    /// The sweep; its points' overrides are [`StressSpec::point_sets`].
    pub sweep: SweepSpec,
    /// `impairment[first]` is the first link's entry.
    pub first: usize,
}

/// A list of numbers (`0,5,10`), each finite, in `range`, distinct, ascending.
pub fn parse_numbers(flag: &str, spec: &str, range: (f64, f64)) -> Result<Vec<f64>> {
    let mut v = Vec::new();
    for part in split_list(spec) {
        let x: f64 = match part.trim().parse() {
            Ok(x) if f64::is_finite(x) && (range.0..=range.1).contains(&x) => x,
            _ => bail!("{flag} {spec:?}: {:?} is not a number from {} to {}", part.trim(), range.0, range.1),
        };
        if v.last().is_some_and(|&l| x <= l) {
            bail!("{flag} {spec:?}: give the values once each, in ascending order");
        }
        v.push(x);
    }
    Ok(v)
}

/// `--designs paper,predict`: known names, each once.
pub fn parse_designs(spec: &str) -> Result<Vec<String>> {
    let mut v: Vec<String> = Vec::new();
    for d in spec.split(',').map(str::trim) {
        if !DESIGNS.iter().any(|(n, _)| *n == d) {
            bail!("--designs {spec:?}: {d:?} is not a design (one of: paper, predict)");
        }
        if v.iter().any(|x| x == d) {
            bail!("--designs {spec:?}: {d} is given twice");
        }
        v.push(d.to_string());
    }
    Ok(v)
}

/// A number as TOML writes a float (`20.0`, `0.01`).
fn float(x: f64) -> String {
    let s = format!("{x}");
    if s.contains(['.', 'e', 'E']) || !x.is_finite() { s } else { format!("{s}.0") }
}

impl StressSpec {
    /// Refuse what cannot be run, by flag.
    pub fn check(&self) -> Result<()> {
        if self.channels.is_empty() {
            bail!("--channel: give at least one channel");
        }
        if !JITTERS.contains(&self.jitter.as_str()) {
            bail!("--jitter {:?}: expected one of {}", self.jitter, JITTERS.join(", "));
        }
        if self.every == 0 {
            bail!("--every 0: expected a decimation ≥ 1 (1 = every sample)");
        }
        for (flag, v) in [("--delay-ms", &self.delay_ms), ("--jitter-ms", &self.jitter_ms), ("--drop", &self.drop_prob)]
        {
            if v.is_empty() {
                bail!("{flag}: give at least one value");
            }
        }
        if self.designs.is_empty() || self.seeds.is_empty() {
            bail!("give at least one design and one seed");
        }
        Ok(())
    }

    /// The links the channels impair, in chain order: each has one appended entry.
    pub fn links(&self) -> Vec<Channel> {
        LINKS.into_iter().filter(|&l| self.channels.iter().any(|c| c.touches(l))).collect()
    }

    /// The `[[impairment]]` tables appended to the scenario (issue 19's schema), one per
    /// link, each impairing nothing: every run sets every value of each.
    pub fn impairment_toml(&self) -> String {
        let mut s = String::from(
            "\n# Appended by `rcdpr stress`: the impairments it sweeps, one entry per link its channels touch (the\n\
             # grid sets every value of each per run; a link the run's channel does not touch stays at zero).\n",
        );
        for l in self.links() {
            s.push_str(&format!(
                "\n[[impairment]]\nchannel = \"{}\"\ndelay_ms = 0.0\njitter_ms = 0.0\njitter = \"{}\"\ndrop_prob = 0.0\nevery = 1\n",
                l.name(),
                self.jitter
            ));
        }
        s
    }

    /// The scenario text the stress test sweeps and the index of its first appended entry:
    /// the file's text (with a relative `plant.fmu` made absolute against `base`, the file's
    /// directory) and the `[[impairment]]` tables. A link the file impairs already is
    /// refused: the scenario takes one entry per channel.
    pub fn scenario_text(&self, text: &str, base: &Path) -> Result<(String, usize)> {
        let mut doc: toml_edit::DocumentMut = text.parse().with_context(|| format!("{}", self.scenario.display()))?;
        let existing = match doc.get("impairment") {
            None => 0,
            Some(i) => match i.as_array_of_tables() {
                Some(a) => {
                    let links = self.links();
                    for (i, e) in a.iter().enumerate() {
                        let channel = e.get("channel").and_then(|c| c.as_str()).unwrap_or_default();
                        if links.iter().any(|l| l.name() == channel) {
                            bail!(
                                "{}: impairment[{i}] impairs the {channel} channel already; `rcdpr stress` adds the \
                                 entry of every channel it sweeps (--channel): remove that entry or stress another channel",
                                self.scenario.display()
                            );
                        }
                    }
                    a.len()
                }
                None => bail!("{}: `impairment` is not an array of [[impairment]] tables", self.scenario.display()),
            },
        };
        if let Some(fmu) = doc.get("plant").and_then(|p| p.get("fmu")).and_then(|f| f.as_str())
            && Path::new(fmu).is_relative()
            && !fmu.is_empty()
        {
            let joined = base.join(fmu);
            let abs = std::path::absolute(&joined).unwrap_or(joined).display().to_string();
            doc["plant"]["fmu"] = toml_edit::value(abs);
        }
        let mut out = doc.to_string();
        if !out.ends_with('\n') {
            out.push('\n');
        }
        out.push_str(&self.impairment_toml());
        Ok((out, existing))
    }

    /// The grid: design slowest, then the channel, delay, jitter and drop (the values as
    /// given; for `all`, of the whole chain). The axes name the runs and the columns; what
    /// a point sets is [`StressSpec::point_sets`].
    pub fn axes(&self) -> Vec<Axis> {
        let design = Axis {
            column: "design".into(),
            key: "controller.delay_compensation".into(),
            values: self
                .designs
                .iter()
                .map(|d| {
                    let set = DESIGNS.iter().find(|(n, _)| n == d).map_or("none", |(_, v)| v);
                    AxisValue { label: d.clone(), set: format!("\"{set}\"") }
                })
                .collect(),
        };
        let channel = Axis {
            column: "channel".into(),
            key: "channel".into(),
            values: self
                .channels
                .iter()
                .map(|c| AxisValue { label: c.name().into(), set: format!("\"{}\"", c.name()) })
                .collect(),
        };
        let numeric = |column: &str, v: &[f64]| Axis {
            column: column.into(),
            key: column.into(),
            values: v.iter().map(|&x| AxisValue { label: format!("{x}"), set: float(x) }).collect(),
        };
        vec![
            design,
            channel,
            numeric("delay_ms", &self.delay_ms),
            numeric("jitter_ms", &self.jitter_ms),
            numeric("drop_prob", &self.drop_prob),
        ]
    }

    /// The overrides of grid point `point` (a value index per axis of [`StressSpec::axes`]),
    /// the appended entries from `impairment[first]` on: the design, then every value of
    /// each link's entry — its share of the point's impairment on its channel
    /// ([`Channel::share`]), or none; and for the `predict` design the command link's
    /// nominal latency, `controller.delay.command_latency_ms` (its delay plus the jitter's
    /// mean), unless the user sets it. Every channel at zero impairment is then one
    /// configuration, run once ([`crate::sweep::Plan::with_point_sets`]).
    pub fn point_sets(&self, first: usize, point: &[usize]) -> Vec<String> {
        let design = DESIGNS.iter().find(|(n, _)| *n == self.designs[point[0]]).map_or("none", |(_, v)| v);
        let channel = self.channels[point[1]];
        let total = Share {
            delay_ms: self.delay_ms[point[2]],
            jitter_ms: self.jitter_ms[point[3]],
            drop_prob: self.drop_prob[point[4]],
            every: self.every,
        };
        let mut sets = vec![format!("controller.delay_compensation=\"{design}\"")];
        for (i, link) in self.links().into_iter().enumerate() {
            let e = channel.share(link, total);
            let k = first + i;
            sets.push(format!("impairment[{k}].delay_ms={}", float(e.delay_ms)));
            sets.push(format!("impairment[{k}].jitter_ms={}", float(e.jitter_ms)));
            sets.push(format!("impairment[{k}].drop_prob={}", float(e.drop_prob)));
            sets.push(format!("impairment[{k}].every={}", e.every));
        }
        // The delay-tolerant design is told the command link's nominal latency (it cannot
        // measure it): the fixed delay plus the jitter's mean. A `--set` of the user's wins.
        let told = self.sets.iter().any(|s| s.trim_start().starts_with(COMMAND_LATENCY));
        if design == "predict" && !told {
            let c = channel.share(Channel::Command, total);
            let mean_jitter = if self.jitter == "exponential" { c.jitter_ms } else { 0.5 * c.jitter_ms };
            sets.push(format!("{COMMAND_LATENCY}={}", float(c.delay_ms + mean_jitter)));
        }
        sets
    }

    /// Write the swept scenario into `out` and return the sweep over it.
    pub fn sweep_spec(&self, out: &Path) -> Result<StressSweep> {
        self.check()?;
        let text = std::fs::read_to_string(&self.scenario)
            .with_context(|| format!("cannot read scenario {}", self.scenario.display()))?;
        let base = self.scenario.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
        let (text, k) = self.scenario_text(&text, base)?;
        std::fs::create_dir_all(out).with_context(|| format!("create {}", out.display()))?;
        let stem = self.scenario.file_stem().map_or("scenario".into(), |s| s.to_string_lossy().into_owned());
        let path = out.join(format!("{stem}.toml"));
        std::fs::write(&path, text).with_context(|| format!("write {}", path.display()))?;
        let sweep =
            SweepSpec { scenario: path, sets: self.sets.clone(), axes: self.axes(), seeds: Some(self.seeds.clone()) };
        Ok(StressSweep { sweep, first: k })
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    pub(crate) fn spec() -> StressSpec {
        StressSpec {
            scenario: concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/short.toml").into(),
            sets: vec![],
            channels: vec![Channel::Estimate],
            delay_ms: vec![0.0, 20.0],
            jitter_ms: vec![5.0],
            jitter: "uniform".into(),
            drop_prob: vec![0.01],
            every: 1,
            designs: vec!["paper".into(), "predict".into()],
            seeds: vec![1, 2],
        }
    }

    #[test]
    fn the_appended_impairments_follow_the_schema() {
        let s = spec();
        let text = std::fs::read_to_string(&s.scenario).unwrap();
        let (out, k) = s.scenario_text(&text, Path::new("scenarios")).unwrap();
        assert_eq!(k, 0);
        assert!(out.starts_with(&text), "the file's text is kept as written");
        let doc: toml::Table = toml::from_str(&out).expect("valid TOML");
        let imp = doc["impairment"].as_array().unwrap();
        assert_eq!(imp.len(), 1, "one channel, one entry");
        let e = imp[0].as_table().unwrap();
        assert_eq!(e["channel"].as_str(), Some("estimate"));
        assert_eq!(e["delay_ms"].as_float(), Some(0.0));
        assert_eq!(e["jitter_ms"].as_float(), Some(0.0));
        assert_eq!(e["jitter"].as_str(), Some("uniform"));
        assert_eq!(e["drop_prob"].as_float(), Some(0.0));
        assert_eq!(e["every"].as_integer(), Some(1));
        assert_eq!(e.len(), 6);
        // `all` (with another channel) touches every link: an entry each, in chain order.
        let all = StressSpec { channels: vec![Channel::Command, Channel::All], ..spec() };
        let (out, _) = all.scenario_text(&text, Path::new("scenarios")).unwrap();
        let doc: toml::Table = toml::from_str(&out).unwrap();
        let channels: Vec<&str> =
            doc["impairment"].as_array().unwrap().iter().map(|e| e["channel"].as_str().unwrap()).collect();
        assert_eq!(channels, ["measurement", "estimate", "command"]);
        // The entries go after an existing one of another channel; one of a channel swept
        // is refused.
        let with_command = format!("{text}\n[[impairment]]\nchannel = \"command\"\ndelay_ms = 4.0\n");
        let (out2, k2) = s.scenario_text(&with_command, Path::new(".")).unwrap();
        assert_eq!(k2, 1);
        let doc: toml::Table = toml::from_str(&out2).unwrap();
        assert_eq!(doc["impairment"].as_array().unwrap().len(), 2);
        let e = all.scenario_text(&with_command, Path::new(".")).unwrap_err().to_string();
        assert!(e.contains("impairment[0] impairs the command channel already") && e.contains("--channel"), "{e}");
        // A relative FMU path is made absolute (the copy lives in --out).
        let (out3, _) = s.scenario_text("[plant]\nkind = \"fmu\"\nfmu = \"x.fmu\"\n", Path::new("/data/sc")).unwrap();
        assert!(out3.contains("fmu = \"/data/sc/x.fmu\""), "{out3}");
    }

    #[test]
    fn each_point_sets_the_design_and_every_value_of_every_entry() {
        let s = StressSpec { channels: vec![Channel::Estimate, Channel::All], drop_prob: vec![0.0, 0.1], ..spec() };
        let axes = s.axes();
        let columns: Vec<&str> = axes.iter().map(|a| a.column.as_str()).collect();
        assert_eq!(columns, ["design", "channel", "delay_ms", "jitter_ms", "drop_prob"]);
        let labels = |a: &Axis| a.values.iter().map(|v| v.label.clone()).collect::<Vec<_>>();
        assert_eq!(labels(&axes[0]), ["paper", "predict"]);
        assert_eq!(labels(&axes[1]), ["estimate", "all"]);
        assert_eq!(labels(&axes[2]), ["0", "20"]);
        // predict, estimate, 20 ms, jitter 5, drop 0.1, the entries from impairment[2] on.
        let entry = |k: usize, d: &str, j: &str, p: &str, n: u32| {
            [
                format!("impairment[{k}].delay_ms={d}"),
                format!("impairment[{k}].jitter_ms={j}"),
                format!("impairment[{k}].drop_prob={p}"),
                format!("impairment[{k}].every={n}"),
            ]
        };
        let sets = s.point_sets(2, &[1, 0, 1, 0, 1]);
        let mut want = vec!["controller.delay_compensation=\"predict\"".to_string()];
        want.extend(entry(2, "0.0", "0.0", "0.0", 1));
        want.extend(entry(3, "20.0", "5.0", "0.1", 1));
        want.extend(entry(4, "0.0", "0.0", "0.0", 1));
        // predict is told the command link's latency: none on the estimate channel.
        want.push("controller.delay.command_latency_ms=0.0".into());
        assert_eq!(sets, want);
        // On all, the command link's 6 ms and half its 1 ms of uniform jitter; exponential:
        // its mean, the whole scale; a latency the user sets is left to them.
        let latency = |s: &StressSpec| s.point_sets(0, &[1, 1, 1, 0, 1]).last().cloned().unwrap();
        assert_eq!(latency(&s), "controller.delay.command_latency_ms=6.5");
        assert_eq!(
            latency(&StressSpec { jitter: "exponential".into(), ..s.clone() }),
            "controller.delay.command_latency_ms=7.0"
        );
        let user = StressSpec { sets: vec!["controller.delay.command_latency_ms=3".into()], ..s.clone() };
        assert!(user.point_sets(0, &[1, 1, 1, 0, 1]).iter().all(|x| !x.starts_with("controller.delay.")));
        // paper, all: 20 ms → 7, 7, 6; 5 ms of jitter → 2, 2, 1; the drop per link.
        let q = super::super::channel::split_drop(0.1);
        let sets = s.point_sets(0, &[0, 1, 1, 0, 1]);
        let mut want = vec!["controller.delay_compensation=\"none\"".to_string()];
        want.extend(entry(0, "7.0", "2.0", &float(q), 1));
        want.extend(entry(1, "7.0", "2.0", &float(q), 1));
        want.extend(entry(2, "6.0", "1.0", &float(q), 1));
        assert_eq!(sets, want);
        // At zero impairment both channels set the same: one configuration.
        let zero = StressSpec { jitter_ms: vec![0.0], ..s.clone() };
        assert_eq!(zero.point_sets(0, &[0, 0, 0, 0, 0]), zero.point_sets(0, &[0, 1, 0, 0, 0]));
        assert_ne!(zero.point_sets(0, &[0, 0, 1, 0, 0]), zero.point_sets(0, &[0, 1, 1, 0, 0]));
    }

    #[test]
    fn flags_are_checked_by_name() {
        assert_eq!(parse_numbers("--delay-ms", "0,5,10", (0.0, 1e4)).unwrap(), [0.0, 5.0, 10.0]);
        assert!(parse_numbers("--delay-ms", "0,x", (0.0, 1e4)).unwrap_err().to_string().contains("--delay-ms"));
        assert!(parse_numbers("--drop", "0.5,2", (0.0, 1.0)).is_err());
        assert!(parse_numbers("--delay-ms", "5,0", (0.0, 1e4)).unwrap_err().to_string().contains("ascending"));
        assert!(parse_designs("paper,predict").is_ok());
        assert!(parse_designs("paper,lqr").unwrap_err().to_string().contains("\"lqr\""));
        let mut s = spec();
        s.channels.clear();
        assert!(s.check().unwrap_err().to_string().contains("--channel"));
        let mut s = spec();
        s.jitter = "normal".into();
        assert!(s.check().unwrap_err().to_string().contains("--jitter"));
    }
}
