//! What queue reports cost the planner when many senders speak (issue 13):
//! N plausible reports from distinct senders, 8 queues each, each claiming an
//! hour of validity, arriving 10 ms apart, with a control step (`update`)
//! after each, as the OBU agent runs them. Prints CPU seconds per case
//! (`cargo bench -p dsh --bench fusion`).

use std::time::Instant;

use dsh::{DshParams, Planner, Profile, QueueReport};

fn run(senders: u32) -> (f64, usize) {
    let mut p = Planner::new(Profile::SingleSigmoid, DshParams::default(), 25.0);
    let start = Instant::now();
    for k in 0..senders {
        let t = f64::from(k) * 0.01;
        for q in 0..8u32 {
            p.handle_report(QueueReport {
                source: 1_000 + k,
                principal: u64::from(1_000 + k),
                queue_id: q,
                generated_s: t,
                validity_s: 3600.0,
                back_m: 1_500.0 + f64::from(q) * 200.0 + f64::from(k % 7),
                front_m: 1_600.0 + f64::from(q) * 200.0,
                speed_mps: 5.0,
                growth_mps: Some(0.5),
            });
        }
        std::hint::black_box(p.update(t, 0.0, 25.0));
    }
    (start.elapsed().as_secs_f64(), p.replans() as usize)
}

fn main() {
    println!("| senders | reports | CPU s (wall, one thread) | per control step (µs) |");
    println!("|---:|---:|---:|---:|");
    for senders in [156u32, 1_250, 10_000] {
        let (secs, _) = run(senders);
        println!(
            "| {senders} | {} | {secs:.3} | {:.1} |",
            senders * 8,
            secs * 1e6 / f64::from(senders)
        );
    }
}
