//! SUMO steps per second over TraCI with every vehicle subscribed
//! (position, speed, acceleration, lane), on a freeway generated as for a
//! run: `cargo run --release -p v2x-traci --example throughput -- [VEH_PER_H] [SECONDS]`.

use std::time::Instant;

use v2x_traci::network::Freeway;
use v2x_traci::SumoTraffic;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let demand: f64 = args.next().map_or(Ok(6000.0), |a| a.parse())?;
    let seconds: f64 = args.next().map_or(Ok(300.0), |a| a.parse())?;
    let freeway = Freeway {
        from_m: 0.0,
        to_m: 5000.0,
        lanes: 3,
        speed_mps: 25.0,
        demand_veh_per_h: demand,
        bottleneck: None,
        loops_m: Vec::new(),
        dt_s: 0.1,
        divisor: 1,
        end_s: seconds + 1.0,
        seed: 1,
        warmup_s: 0.0,
        ego: None,
    };
    let dir = tempfile::tempdir()?;
    let mut sumo = SumoTraffic::start_freeway(freeway, dir.path())?;
    let steps = (seconds / 0.1).round() as u64;
    let mut window = (Instant::now(), 0u64, 0usize);
    for k in 1..=steps {
        sumo.step()?;
        window.1 += 1;
        window.2 += sumo.vehicle_count();
        if k % 500 == 0 {
            let wall = window.0.elapsed().as_secs_f64();
            println!(
                "t = {:>5.0} s: {:>4.0} vehicles on average, {:>6.0} steps/s",
                sumo.time_s(),
                window.2 as f64 / window.1 as f64,
                window.1 as f64 / wall
            );
            window = (Instant::now(), 0, 0);
        }
    }
    sumo.close()?;
    Ok(())
}
