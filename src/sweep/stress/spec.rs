//! What a stress test runs: its flags parsed and checked, the scenario it sweeps (the
//! given file with the `[[impairment]]` table appended) and its grid.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};

use crate::sweep::plan::{Axis, AxisValue, SweepSpec, split_list};

/// The controller designs compared: the name and the `controller.delay_compensation` value.
pub const DESIGNS: [(&str, &str); 2] = [("paper", "none"), ("predict", "predict")];

/// The channels an impairment acts on.
pub const CHANNELS: [&str; 3] = ["measurement", "estimate", "command"];

/// The distributions of the extra (jitter) delay.
pub const JITTERS: [&str; 2] = ["uniform", "exponential"];

/// What to stress.
#[derive(Clone, Debug)]
pub struct StressSpec {
    /// The scenario file.
    pub scenario: PathBuf,
    /// `--set` overrides.
    pub sets: Vec<String>,
    /// The channel.
    pub channel: String,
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
        if !CHANNELS.contains(&self.channel.as_str()) {
            bail!("--channel {:?}: expected one of {}", self.channel, CHANNELS.join(", "));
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

    /// The `[[impairment]]` table appended to the scenario (issue 19's schema).
    pub fn impairment_toml(&self) -> String {
        format!(
            "\n# Appended by `rcdpr stress`: the impairment it sweeps (the grid sets its values per run).\n\
             [[impairment]]\nchannel = \"{}\"\ndelay_ms = {}\njitter_ms = {}\njitter = \"{}\"\ndrop_prob = {}\nevery = {}\n",
            self.channel,
            float(self.delay_ms[0]),
            float(self.jitter_ms[0]),
            self.jitter,
            float(self.drop_prob[0]),
            self.every
        )
    }

    /// The scenario text the stress test sweeps and the index of its appended entry: the
    /// file's text (with a relative `plant.fmu` made absolute against `base`, the file's
    /// directory) and the `[[impairment]]` table.
    pub fn scenario_text(&self, text: &str, base: &Path) -> Result<(String, usize)> {
        let mut doc: toml_edit::DocumentMut = text.parse().with_context(|| format!("{}", self.scenario.display()))?;
        let existing = match doc.get("impairment") {
            None => 0,
            Some(i) => match i.as_array_of_tables() {
                Some(a) => a.len(),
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

    /// The grid over the impairment `k` and the designs: design slowest, then delay,
    /// jitter and drop.
    pub fn axes(&self, k: usize) -> Vec<Axis> {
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
        let numeric = |column: &str, field: &str, v: &[f64]| Axis {
            column: column.into(),
            key: format!("impairment[{k}].{field}"),
            values: v.iter().map(|&x| AxisValue { label: format!("{x}"), set: float(x) }).collect(),
        };
        vec![
            design,
            numeric("delay_ms", "delay_ms", &self.delay_ms),
            numeric("jitter_ms", "jitter_ms", &self.jitter_ms),
            numeric("drop_prob", "drop_prob", &self.drop_prob),
        ]
    }

    /// Write the swept scenario into `out` and return the sweep over it.
    pub fn sweep_spec(&self, out: &Path) -> Result<SweepSpec> {
        self.check()?;
        let text = std::fs::read_to_string(&self.scenario)
            .with_context(|| format!("cannot read scenario {}", self.scenario.display()))?;
        let base = self.scenario.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
        let (text, k) = self.scenario_text(&text, base)?;
        std::fs::create_dir_all(out).with_context(|| format!("create {}", out.display()))?;
        let stem = self.scenario.file_stem().map_or("scenario".into(), |s| s.to_string_lossy().into_owned());
        let path = out.join(format!("{stem}.toml"));
        std::fs::write(&path, text).with_context(|| format!("write {}", path.display()))?;
        Ok(SweepSpec { scenario: path, sets: self.sets.clone(), axes: self.axes(k), seeds: Some(self.seeds.clone()) })
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    pub(crate) fn spec() -> StressSpec {
        StressSpec {
            scenario: concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/short.toml").into(),
            sets: vec![],
            channel: "estimate".into(),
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
    fn the_appended_impairment_follows_the_schema() {
        let s = spec();
        let text = std::fs::read_to_string(&s.scenario).unwrap();
        let (out, k) = s.scenario_text(&text, Path::new("scenarios")).unwrap();
        assert_eq!(k, 0);
        assert!(out.starts_with(&text), "the file's text is kept as written");
        let doc: toml::Table = toml::from_str(&out).expect("valid TOML");
        let imp = doc["impairment"].as_array().unwrap();
        assert_eq!(imp.len(), 1);
        let e = imp[0].as_table().unwrap();
        assert_eq!(e["channel"].as_str(), Some("estimate"));
        assert_eq!(e["delay_ms"].as_float(), Some(0.0));
        assert_eq!(e["jitter_ms"].as_float(), Some(5.0));
        assert_eq!(e["jitter"].as_str(), Some("uniform"));
        assert_eq!(e["drop_prob"].as_float(), Some(0.01));
        assert_eq!(e["every"].as_integer(), Some(1));
        assert_eq!(e.len(), 6);
        // A second entry goes after an existing one, and the grid addresses it.
        let (out2, k2) = s.scenario_text(&out, Path::new(".")).unwrap();
        assert_eq!(k2, 1);
        let doc: toml::Table = toml::from_str(&out2).unwrap();
        assert_eq!(doc["impairment"].as_array().unwrap().len(), 2);
        assert_eq!(s.axes(k2)[1].key, "impairment[1].delay_ms");
        // A relative FMU path is made absolute (the copy lives in --out).
        let (out3, _) = s.scenario_text("[plant]\nkind = \"fmu\"\nfmu = \"x.fmu\"\n", Path::new("/data/sc")).unwrap();
        assert!(out3.contains("fmu = \"/data/sc/x.fmu\""), "{out3}");
    }

    #[test]
    fn the_grid_sets_the_impairment_and_the_design() {
        let axes = spec().axes(0);
        let keys: Vec<&str> = axes.iter().map(|a| a.key.as_str()).collect();
        assert_eq!(
            keys,
            [
                "controller.delay_compensation",
                "impairment[0].delay_ms",
                "impairment[0].jitter_ms",
                "impairment[0].drop_prob"
            ]
        );
        let design: Vec<(&str, &str)> = axes[0].values.iter().map(|v| (v.label.as_str(), v.set.as_str())).collect();
        assert_eq!(design, [("paper", "\"none\""), ("predict", "\"predict\"")]);
        assert_eq!(axes[1].values[1].set, "20.0");
        assert_eq!(axes[1].values[1].label, "20");
        let name = crate::sweep::run_name(&[("design".into(), "paper".into()), ("delay_ms".into(), "20".into())]);
        assert_eq!(name, "design=paper,delay_ms=20");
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
        s.channel = "truth".into();
        assert!(s.check().unwrap_err().to_string().contains("--channel"));
        let mut s = spec();
        s.jitter = "normal".into();
        assert!(s.check().unwrap_err().to_string().contains("--jitter"));
    }
}
