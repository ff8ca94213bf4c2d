//! Split μ (0.8 left, 0.2 right) hands-off stops around `scenarios/split-mu.toml`: 70, 80
//! and 90 km/h, full braking reached 0.1-0.4 s after the pedal's first touch at 0.5 s;
//! the distance, the heading at rest and the largest lateral offset of each, and the
//! mean heading. `EHB_STUDY_PARAMS` is appended to every scenario (e.g. a `[params.hcu]`
//! table).
//!
//!     cargo run --release -p rig --example split_mu_sweep
use rig::scenario::{run_full, Scenario};

fn main() {
    let extra = std::env::var("EHB_STUDY_PARAMS").unwrap_or_default();
    let mut headings = Vec::new();
    for v0 in [70.0, 80.0, 90.0] {
        for full_at in [0.6, 0.7, 0.8, 0.9] {
            let text = format!(
                "name = \"split-mu\"\ndescription = \"sweep\"\n[initial]\nspeed_kmh = {v0}\nsoc = 0.7\ncvt_ratio = 1.55\n\
                 [road]\nmu = [0.8, 0.2]\n[driver]\nstrength = [[0.0, 0.0], [0.5, 0.0], [{full_at}, 1.0]]\n\
                 [run]\nmax_time_s = 30.0\n{extra}"
            );
            let o =
                run_full(&Scenario::parse(&text, "split-mu.toml").expect("parses")).expect("runs");
            let s = &o.summary;
            println!(
                "{v0:.0} km/h, full at {full_at:.1} s: {:.1} m, heading {:.1}°, lateral {:.2} m at most",
                s.braking_distance_m, s.final_heading_deg, s.max_lateral_offset_m
            );
            headings.push(s.final_heading_deg.abs());
        }
    }
    let mean = headings.iter().sum::<f64>() / headings.len() as f64;
    println!(
        "mean heading at rest {mean:.2}° over {} stops",
        headings.len()
    );
}
