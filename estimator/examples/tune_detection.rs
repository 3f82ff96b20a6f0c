//! Tuning sweep behind the defaults of `EstimatorConfig` (not a test): for each Markov
//! diagonal and probability floor, the steps a wrong mode is most probable in 10 s healthy
//! runs and the detection delay of every failure case per seed (`X<n>`: mode n held at
//! the end instead).
//!
//! `TUNE_STAY=0.999,0.99999 TUNE_FLOOR=1e-8 TUNE_SEEDS=8 cargo run --profile test -p rcdpr-estimator --example tune_detection`

#[path = "../tests/common/mod.rs"]
mod common;

use common::{mode_of, over_seeds, run};
use rcdpr_estimator::EstimatorConfig;
use rcdpr_plant::{Cable, Mode};

fn list(name: &str, default: &str) -> Vec<f64> {
    std::env::var(name).unwrap_or(default.into()).split(',').map(|s| s.parse().expect("number")).collect()
}

fn main() {
    let seeds = list("TUNE_SEEDS", "4")[0] as u64;
    for stay in list("TUNE_STAY", "0.999") {
        for floor in list("TUNE_FLOOR", "1e-4") {
            let mut cfg = EstimatorConfig {
                markov: EstimatorConfig::uniform_markov(stay),
                prob_floor: floor,
                ..Default::default()
            };
            cfg.initial_weights = [floor; 7];
            cfg.initial_weights[0] = 1.0 - 6.0 * floor;
            let healthy = over_seeds(seeds, |s| run(s, &[], 10.0, &cfg).wrong_steps(Mode::ALL[0], 1.0, 10.0));
            let mut line = format!("stay {stay} floor {floor}: healthy wrong {healthy:?}");
            let cases: [&[(Cable, f64)]; 6] = [
                &[(Cable::A, 2.0)],
                &[(Cable::B, 2.0)],
                &[(Cable::C, 2.0)],
                &[(Cable::D, 2.0)],
                &[(Cable::A, 2.0), (Cable::C, 5.0)],
                &[(Cable::B, 2.0), (Cable::D, 5.0)],
            ];
            for seq in cases {
                let t_end = seq.last().expect("non-empty").1 + 2.0;
                let d = over_seeds(seeds, |s| {
                    let r = run(s, seq, t_end, &cfg);
                    let pre = r.wrong_steps(Mode::ALL[0], 1.0, 2.0);
                    let ds: Vec<String> = (0..seq.len())
                        .map(|n| {
                            let failed: Vec<Cable> = seq[..=n].iter().map(|x| x.0).collect();
                            let until = seq.get(n + 1).map_or(t_end, |x| x.1);
                            match r.detection_delay(mode_of(&failed), seq[n].1, until) {
                                Some(d) => format!("{d:.3}"),
                                None => format!("X{}", r.mode[((until / common::DT) as usize) - 1].number()),
                            }
                        })
                        .collect();
                    format!("{}{}", if pre > 0 { format!("pre{pre}:") } else { String::new() }, ds.join("/"))
                });
                line += &format!(" | {}", d.join(" "));
            }
            println!("{line}");
        }
    }
}
