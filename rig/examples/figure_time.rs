//! Time to build and render each figure of a scenario (for profiling the figures).
//!
//!     cargo run --release -p rig --example figure_time -- scenarios/integrated.toml
use std::time::Instant;

fn main() {
    let path = std::env::args()
        .nth(1)
        .unwrap_or("scenarios/integrated.toml".into());
    let text = std::fs::read_to_string(&path).expect("scenario");
    let s = rig::scenario::Scenario::parse(&text, &path).expect("parses");
    let out = rig::scenario::run_full(&s).expect("runs");
    let rig::scenario::Kind::Vehicle { params, road, .. } = &s.kind else {
        panic!("a car scenario")
    };
    let t = Instant::now();
    let figs = rig::report::figures(&out, params, road);
    println!("build {:.1} ms", t.elapsed().as_secs_f64() * 1e3);
    let (mut svg_total, mut png_total) = (0.0, 0.0);
    for (stem, f) in &figs {
        let t = Instant::now();
        let svg = rig::plot::render_svg(f);
        let a = t.elapsed().as_secs_f64() * 1e3;
        let t = Instant::now();
        let png = rig::plot::render_png(f).expect("png");
        let b = t.elapsed().as_secs_f64() * 1e3;
        svg_total += a;
        png_total += b;
        println!(
            "{stem:22} svg {a:5.1} ms {:7} B   png {b:5.1} ms {:7} B",
            svg.len(),
            png.len()
        );
    }
    println!("total svg {svg_total:.1} ms, png {png_total:.1} ms");
}
