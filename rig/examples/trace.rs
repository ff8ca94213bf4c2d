//! Print a scenario's trace every 0.25 s (development aid).
fn main() {
    let path = std::env::args().nth(1).expect("scenario");
    let text = std::fs::read_to_string(&path).expect("read");
    let s = rig::scenario::Scenario::parse(&text, &path).expect("parse");
    let (_, trace) = rig::scenario::run(&s).expect("run");
    for x in trace.iter().step_by(25) {
        println!("t {:.2} v {:.1} z {:.2} a {:+.2} slip {:.2}/{:.2}/{:.2}/{:.2} p {:.2}/{:.2} T {:.0}/{:.0}", x.t_s, x.speed_mps * 3.6, x.z_demand, x.accel_mps2,
            x.slip[0], x.slip[1], x.slip[2], x.slip[3], x.wheel_pa[0] * 1e-6, x.wheel_pa[2] * 1e-6, x.motor_nm[0], x.motor_nm[1]);
    }
}
