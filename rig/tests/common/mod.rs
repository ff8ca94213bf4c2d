//! Helpers shared by the rig's tests.

/// `a` (from `was`, e.g. "docs/gallery") and `b` (this run) are the same JSON: numbers
/// within 1e-9 relative (libm's last bits may differ between CPUs), strings, flags and
/// absent values exactly, no key in one that is not in the other.
#[allow(dead_code)]
pub fn same_json(
    a: &serde_json::Value,
    b: &serde_json::Value,
    at: &str,
    was: &str,
) -> Result<(), String> {
    use serde_json::Value::{Array, Number, Object};
    match (a, b) {
        (Number(x), Number(y)) => {
            let (x, y) = (
                x.as_f64().unwrap_or(f64::NAN),
                y.as_f64().unwrap_or(f64::NAN),
            );
            if (x - y).abs() <= 1e-9 * x.abs().max(y.abs()).max(1e-12) {
                Ok(())
            } else {
                Err(format!("{at}: {x} in {was}, {y} now"))
            }
        }
        (Object(x), Object(y)) => {
            if let Some(k) = y.keys().find(|k| !x.contains_key(*k)) {
                return Err(format!("{at}.{k}: not in {was}"));
            }
            x.iter().try_for_each(|(k, v)| {
                y.get(k)
                    .ok_or(format!("{at}.{k}: not in this run"))
                    .and_then(|w| same_json(v, w, &format!("{at}.{k}"), was))
            })
        }
        (Array(x), Array(y)) if x.len() == y.len() => x
            .iter()
            .zip(y)
            .enumerate()
            .try_for_each(|(i, (v, w))| same_json(v, w, &format!("{at}[{i}]"), was)),
        _ if a == b => Ok(()),
        _ => Err(format!("{at}: {a} in {was}, {b} now")),
    }
}

/// The figures a car run writes, by file stem: what a user finds in the output folder.
#[allow(dead_code)]
pub const CAR_FIGURES: [&str; 11] = [
    "strength_speed_decel",
    "forces",
    "cvt_distance",
    "pressures",
    "energy_soc",
    "wheels_slip",
    "powertrain",
    "modes",
    "valves",
    "yaw",
    "trajectory",
];
