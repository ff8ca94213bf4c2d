//! `timeseries.csv` and a bench run's CSV.

use super::EcuSample;
use crate::bench::BenchConfig;
use plant::world::PlantParams;

/// Sample period of `timeseries.csv`, s (the plant records every 10 ms, and once more at the end).
pub const TIMESERIES_PERIOD_S: f64 = 0.01;

/// The columns of `timeseries.csv`, SI units in the names.
pub const TIMESERIES_COLUMNS: &[&str] = &[
    "time_s",
    "speed_mps",
    "distance_m",
    "accel_mps2",
    "z_demand",
    "decel_target_mps2",
    "p_fl_pa",
    "p_fr_pa",
    "p_rl_pa",
    "p_rr_pa",
    "omega_fl_radps",
    "omega_fr_radps",
    "omega_rl_radps",
    "omega_rr_radps",
    "slip_fl",
    "slip_fr",
    "slip_rl",
    "slip_rr",
    "front_motor_torque_nm",
    "rear_motor_torque_nm",
    "front_motor_force_n",
    "rear_motor_force_n",
    "front_hydraulic_force_n",
    "rear_hydraulic_force_n",
    "total_braking_force_n",
    "required_braking_force_n",
    "cvt_ratio",
    "soc",
    "energy_recovered_j",
    "tyre_force_fl_n",
    "tyre_force_fr_n",
    "tyre_force_rl_n",
    "tyre_force_rr_n",
    "road_braking_force_n",
    "front_motor_speed_radps",
    "rear_motor_speed_radps",
    "front_motor_power_w",
    "rear_motor_power_w",
    "battery_voltage_v",
    "battery_current_a",
    "battery_power_w",
    "inlet_duty_fl",
    "inlet_duty_fr",
    "inlet_duty_rl",
    "inlet_duty_rr",
    "outlet_duty_fl",
    "outlet_duty_fr",
    "outlet_duty_rl",
    "outlet_duty_rr",
    "pump_rpm",
    "steer_rad",
    "yaw_rate_radps",
    "heading_rad",
    "x_m",
    "y_m",
    "lateral_mps",
    "lateral_accel_mps2",
    "tyre_lateral_force_fl_n",
    "tyre_lateral_force_fr_n",
    "tyre_lateral_force_rl_n",
    "tyre_lateral_force_rr_n",
    "wheel_load_fl_n",
    "wheel_load_fr_n",
    "wheel_load_rl_n",
    "wheel_load_rr_n",
    "mode_valve1",
    "mode_valve2",
    "mode_valve3",
    "hcu_mode",
    "vcu_mode",
    "abs_fl",
    "abs_fr",
    "abs_rl",
    "abs_rr",
    "p_target_fl_pa",
    "p_target_fr_pa",
    "p_target_rl_pa",
    "p_target_rr_pa",
    "p_setpoint_fl_pa",
    "p_setpoint_fr_pa",
    "p_setpoint_rl_pa",
    "p_setpoint_rr_pa",
];

/// A bench run's samples as CSV: time, the target and each wheel's pressure, and the
/// master cylinder's, SI units in the header.
pub fn bench_csv(cfg: &BenchConfig, trace: &[plant::hydraulic_node::Sample]) -> String {
    use std::fmt::Write as _;
    let mut out = String::from("time_s,p_target_pa,p_fl_pa,p_fr_pa,p_rl_pa,p_rr_pa,p_master_pa\n");
    for s in trace {
        let t = s.t_us as f64 * 1e-6;
        let _ = writeln!(
            out,
            "{t:.4},{:.1},{:.1},{:.1},{:.1},{:.1},{:.1}",
            cfg.target_at(t) * 1e6,
            s.wheel_pa[0],
            s.wheel_pa[1],
            s.wheel_pa[2],
            s.wheel_pa[3],
            s.master_pa
        );
    }
    out
}

/// The trace as CSV: a header of [`TIMESERIES_COLUMNS`], one row per sample. Powers are
/// positive when driving (motor) or discharging (battery); valve duties are energised
/// fractions (inlet 1 = closed, outlet 1 = open); mode valves are 0/1. The braking mode
/// (`hcu_mode`: Conventional, Coordinated or Fault; empty before the first `HCU_Status`)
/// and the ABS flags per wheel (0/1) are the last `HCU_Status` seen on the bus at the
/// row's time, the VCU's (`vcu_mode`: Regenerative or why it is conventional, paper §2.2)
/// its last `VCU_BrakeCmd` before that; the HCU's pressure targets (the driver's) and set-points (ABS included)
/// are its last control step's, empty when the HCU ran in another process.
pub fn timeseries_csv(
    trace: &[plant::world::WorldSample],
    ecu: &[EcuSample],
    params: &PlantParams,
) -> String {
    let mut v = Vec::new();
    // Writing to memory cannot fail.
    let _ = write_timeseries(&mut v, trace, ecu, params);
    String::from_utf8(v).unwrap_or_default()
}

/// [`timeseries_csv`], written to `out` row by row.
pub fn write_timeseries(
    out: &mut dyn std::io::Write,
    trace: &[plant::world::WorldSample],
    ecu: &[EcuSample],
    params: &PlantParams,
) -> std::io::Result<()> {
    use std::fmt::Write as _;
    let g = params.car.body.gravity_mps2;
    let weight = params.car.body.mass_kg * g;
    let mut line = TIMESERIES_COLUMNS.join(",");
    line.push('\n');
    out.write_all(line.as_bytes())?;
    for x in trace {
        line.clear();
        let total = x.motor_force_n[0]
            + x.motor_force_n[1]
            + x.hydraulic_force_n[0]
            + x.hydraulic_force_n[1];
        let v = [
            x.t_s,
            x.speed_mps,
            x.distance_m,
            x.accel_mps2,
            x.z_demand,
            g * x.z_demand,
            x.wheel_pa[0],
            x.wheel_pa[1],
            x.wheel_pa[2],
            x.wheel_pa[3],
            x.omega_radps[0],
            x.omega_radps[1],
            x.omega_radps[2],
            x.omega_radps[3],
            x.slip[0],
            x.slip[1],
            x.slip[2],
            x.slip[3],
            x.motor_nm[0],
            x.motor_nm[1],
            x.motor_force_n[0],
            x.motor_force_n[1],
            x.hydraulic_force_n[0],
            x.hydraulic_force_n[1],
            total,
            weight * x.z_demand,
            x.cvt_ratio,
            x.soc,
            x.energy_recovered_j,
            x.tyre_force_n[0],
            x.tyre_force_n[1],
            x.tyre_force_n[2],
            x.tyre_force_n[3],
            x.tyre_force_n.iter().sum(),
            x.motor_speed_radps[0],
            x.motor_speed_radps[1],
            x.motor_nm[0] * x.motor_speed_radps[0],
            x.motor_nm[1] * x.motor_speed_radps[1],
            x.battery_voltage_v,
            x.battery_current_a,
            x.battery_voltage_v * x.battery_current_a,
            x.inlet_duty[0],
            x.inlet_duty[1],
            x.inlet_duty[2],
            x.inlet_duty[3],
            x.outlet_duty[0],
            x.outlet_duty[1],
            x.outlet_duty[2],
            x.outlet_duty[3],
            x.pump_rpm,
            x.steer_rad,
            x.yaw_rate_radps,
            x.heading_rad,
            x.x_m,
            x.y_m,
            x.lateral_mps,
            x.lateral_accel_mps2,
            x.tyre_lateral_force_n[0],
            x.tyre_lateral_force_n[1],
            x.tyre_lateral_force_n[2],
            x.tyre_lateral_force_n[3],
            x.wheel_load_n[0],
            x.wheel_load_n[1],
            x.wheel_load_n[2],
            x.wheel_load_n[3],
        ];
        // Writing to a String cannot fail.
        for f in v {
            let _ = write!(line, "{f:.6},");
        }
        for b in x.mode_valves {
            line.push(if b { '1' } else { '0' });
            line.push(',');
        }
        // The HCU's last status at this time (samples are in time order).
        let seen = ecu.partition_point(|e| e.t_s <= x.t_s + 1e-9);
        match seen.checked_sub(1).map(|i| &ecu[i]) {
            Some(e) => {
                let _ = write!(line, "{:?},", e.hcu_mode);
                if let Some(m) = e.vcu_mode {
                    let _ = write!(line, "{m:?}");
                }
                for a in (0..4).map(|k| e.abs.has(k)) {
                    line.push(',');
                    line.push(if a { '1' } else { '0' });
                }
                for v in e.target_mpa.iter().chain(&e.setpoint_mpa) {
                    line.push(',');
                    if v.is_finite() {
                        let _ = write!(line, "{:.1}", v * 1e6);
                    }
                }
            }
            None => line.push_str(",,,,,,,,,,,,,"),
        }
        line.push('\n');
        out.write_all(line.as_bytes())?;
    }
    Ok(())
}
