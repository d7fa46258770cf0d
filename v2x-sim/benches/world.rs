//! How fast the in-process world runs: scenario seconds per wall second and
//! steps per second, on the shipped scenarios and with background traffic.
//! A bench binary that prints figures (`cargo bench -p v2x-sim --bench
//! world`; `-- --json` prints one JSON object per case).

use std::path::Path;
use std::time::Instant as WallInstant;

use v2x_scenario::Scenario;
use v2x_sim::World;

struct Case {
    name: &'static str,
    file: &'static str,
    sets: &'static [&'static str],
}

const CASES: &[Case] = &[
    Case {
        name: "mil.toml, Step-Sigmoid",
        file: "mil.toml",
        sets: &[],
    },
    Case {
        name: "quick.toml, RSU + UAV",
        file: "quick.toml",
        sets: &[],
    },
    Case {
        name: "scale.toml, 100 cars, 5 s",
        file: "scale.toml",
        sets: &["traffic.vehicles=100", "run.duration_s=5"],
    },
];

fn main() {
    let json = std::env::args().any(|a| a == "--json");
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios");
    if !json {
        println!("| case | scenario s | wall s | x real time | steps | steps/s | deliveries |");
        println!("|---|---:|---:|---:|---:|---:|---:|");
    }
    for case in CASES {
        let sets: Vec<String> = case.sets.iter().map(|s| s.to_string()).collect();
        let scenario = Scenario::load(&root.join(case.file), &sets).expect("scenario");
        let mut world = World::new(&scenario, dsh::Profile::StepSigmoid, false).expect("world");
        let start = WallInstant::now();
        let mut steps = 0u64;
        while world.step().expect("step").is_some() {
            steps += 1;
        }
        let wall = start.elapsed().as_secs_f64();
        let sim_s = world
            .now()
            .saturating_since(v2x_node::Instant::from_millis(scenario.run.start_unix_ms))
            .as_secs_f64();
        let delivered = world.medium().stats().delivered;
        if json {
            println!(
                "{}",
                serde_json::json!({
                    "case": case.name, "scenario_s": sim_s, "wall_s": wall,
                    "real_time_factor": sim_s / wall, "steps": steps,
                    "steps_per_s": steps as f64 / wall, "deliveries": delivered,
                })
            );
        } else {
            println!(
                "| {} | {:.1} | {:.3} | {:.0} | {} | {:.0} | {} |",
                case.name,
                sim_s,
                wall,
                sim_s / wall,
                steps,
                steps as f64 / wall,
                delivered
            );
        }
    }
}
