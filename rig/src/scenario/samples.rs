//! A run's plant and ECU samples, held in memory or spilled to files as the run goes
//! and read back in passes, so that a long run's memory does not grow with its length:
//! the summary, `timeseries.csv` and the figures each read the samples in time order.

use crate::conductor::EcuSample;
use plant::world::WorldSample;

/// A run's plant samples, read in time order, as often as needed.
pub trait Samples: Sync {
    /// Each sample in time order.
    fn each(&self, f: &mut dyn FnMut(&WorldSample));
}

impl Samples for &[WorldSample] {
    fn each(&self, f: &mut dyn FnMut(&WorldSample)) {
        self.iter().for_each(f);
    }
}

impl Samples for Vec<WorldSample> {
    fn each(&self, f: &mut dyn FnMut(&WorldSample)) {
        self.iter().for_each(f);
    }
}

/// A run's ECU samples, read in time order, as often as needed.
pub trait EcuSamples: Sync {
    /// The samples in time order.
    fn iter(&self) -> Box<dyn Iterator<Item = EcuSample> + '_>;
}

impl EcuSamples for &[EcuSample] {
    fn iter(&self) -> Box<dyn Iterator<Item = EcuSample> + '_> {
        Box::new(<[EcuSample]>::iter(self).copied())
    }
}

impl EcuSamples for Vec<EcuSample> {
    fn iter(&self) -> Box<dyn Iterator<Item = EcuSample> + '_> {
        Box::new(<[EcuSample]>::iter(self).copied())
    }
}

/// Each plant sample with the ECUs' last sample at or before its time (none before the
/// first), in time order.
pub fn with_ecu(
    trace: &dyn Samples,
    ecu: &dyn EcuSamples,
    f: &mut dyn FnMut(&WorldSample, Option<&EcuSample>),
) {
    let mut it = ecu.iter().peekable();
    let mut seen: Option<EcuSample> = None;
    trace.each(&mut |x| {
        while let Some(e) = it.next_if(|e| e.t_s <= x.t_s + 1e-9) {
            seen = Some(e);
        }
        f(x, seen.as_ref());
    });
}

/// Bytes of one ECU record: the time, the targets and set-points (f64, little-endian,
/// bit for bit), the ABS wheels, the HCU's mode, whether the VCU's is known and it.
pub const ECU_RECORD_BYTES: usize = 9 * 8 + 4;

/// The record of an ECU sample.
#[inline]
pub fn encode_ecu(e: &EcuSample, out: &mut [u8; ECU_RECORD_BYTES]) {
    let vals = core::iter::once(e.t_s)
        .chain(e.target_mpa)
        .chain(e.setpoint_mpa);
    for (k, v) in vals.enumerate() {
        out[k * 8..k * 8 + 8].copy_from_slice(&v.to_le_bytes());
    }
    out[72] = e.abs.bits();
    out[73] = e.hcu_mode.raw() as u8;
    out[74] = u8::from(e.vcu_mode.is_some());
    out[75] = e.vcu_mode.map_or(0, |m| m.raw() as u8);
}

/// The ECU sample of a record ([`encode_ecu`]'s inverse; none for a mode no DBC value has).
#[inline]
pub fn decode_ecu(r: &[u8; ECU_RECORD_BYTES]) -> Option<EcuSample> {
    use dbc::vehicle::hcu_status::HcuMode;
    use dbc::vehicle::vcu_brake_cmd::BrakeModeReason;
    let f = |k: usize| {
        let mut b = [0u8; 8];
        b.copy_from_slice(&r[k * 8..k * 8 + 8]);
        f64::from_le_bytes(b)
    };
    Some(EcuSample {
        t_s: f(0),
        target_mpa: core::array::from_fn(|i| f(1 + i)),
        setpoint_mpa: core::array::from_fn(|i| f(5 + i)),
        abs: runtime::WheelSet::from_bits_truncate(r[72]),
        hcu_mode: HcuMode::from_raw(i64::from(r[73]))?,
        vcu_mode: match r[74] {
            0 => None,
            _ => Some(BrakeModeReason::from_raw(i64::from(r[75]))?),
        },
    })
}

/// The f64 fields of a sample, in record order (the mode valves are the record's last bytes).
const F64S: usize = 58;
/// Bytes of one record.
pub const RECORD_BYTES: usize = F64S * 8 + 3;

/// A sample's fields, in record order, and back. One list, so that the two cannot
/// disagree (`a_record_holds_every_field_to_the_bit`).
macro_rules! fields {
    ($m:ident) => {
        $m!(
            t_s,
            speed_mps,
            distance_m,
            accel_mps2,
            z_demand,
            wheel_pa[4],
            omega_radps[4],
            slip[4],
            motor_nm[2],
            cvt_ratio,
            soc,
            hydraulic_force_n[2],
            motor_force_n[2],
            energy_recovered_j,
            tyre_force_n[4],
            motor_speed_radps[2],
            battery_voltage_v,
            battery_current_a,
            inlet_duty[4],
            outlet_duty[4],
            pump_rpm,
            steer_rad,
            yaw_rate_radps,
            heading_rad,
            x_m,
            y_m,
            lateral_mps,
            lateral_accel_mps2,
            tyre_lateral_force_n[4],
            wheel_load_n[4]
        )
    };
}

/// The record of one sample: its f64 fields little-endian, bit for bit, then the mode
/// valves as bytes 0/1.
#[inline]
pub fn encode(x: &WorldSample, out: &mut [u8; RECORD_BYTES]) {
    let mut k = 0;
    let mut put = |v: f64| {
        out[k..k + 8].copy_from_slice(&v.to_le_bytes());
        k += 8;
    };
    macro_rules! put_all {
        ($($f:ident $([$n:literal])?),*) => {
            $( put_all!(@one $f $([$n])?); )*
        };
        (@one $f:ident) => { put(x.$f); };
        (@one $f:ident [$n:literal]) => { for v in x.$f { put(v); } };
    }
    fields!(put_all);
    for (i, &b) in x.mode_valves.iter().enumerate() {
        out[F64S * 8 + i] = u8::from(b);
    }
}

/// The sample of a record ([`encode`]'s inverse).
#[inline]
pub fn decode(r: &[u8; RECORD_BYTES]) -> WorldSample {
    let mut k = 0;
    let mut get = || {
        let mut b = [0u8; 8];
        b.copy_from_slice(&r[k..k + 8]);
        k += 8;
        f64::from_le_bytes(b)
    };
    macro_rules! get_all {
        ($($f:ident $([$n:literal])?),*) => {
            WorldSample {
                $( $f: get_all!(@one $([$n])?), )*
                mode_valves: [false; 3],
            }
        };
        (@one) => { get() };
        (@one [$n:literal]) => { core::array::from_fn::<f64, $n, _>(|_| get()) };
    }
    let mut x = fields!(get_all);
    for (i, v) in x.mode_valves.iter_mut().enumerate() {
        *v = r[F64S * 8 + i] != 0;
    }
    x
}

/// Where a run's plant samples go as the run goes, to be read back after it
/// ([`crate::scenario::CarBuilder::spill`]): `plant run`'s is a file.
pub trait Spill: Samples + EcuSamples + Send + core::fmt::Debug {
    /// Append a plant sample.
    fn push(&mut self, x: &WorldSample);
    /// Append an ECU sample.
    fn push_ecu(&mut self, e: &EcuSample);
    /// Done writing: what was pushed can be read.
    fn seal(&mut self);
    /// The first error writing or reading, if any: what was read from it is incomplete.
    fn error(&self) -> Option<String>;
}

/// A run's spilled samples, shared by what reads them; equal only to itself.
#[derive(Clone, Debug)]
pub struct Spilled(pub std::sync::Arc<dyn Spill + Sync>);

impl PartialEq for Spilled {
    fn eq(&self, other: &Self) -> bool {
        std::sync::Arc::ptr_eq(&self.0, &other.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(seed: f64) -> WorldSample {
        let mut v = seed;
        let mut next = || {
            v = v * 1.618_033 + 0.1;
            v
        };
        WorldSample {
            t_s: next(),
            speed_mps: next(),
            distance_m: next(),
            accel_mps2: next(),
            z_demand: next(),
            wheel_pa: [next(), next(), next(), next()],
            omega_radps: [next(), next(), next(), next()],
            slip: [next(), next(), next(), next()],
            motor_nm: [next(), next()],
            cvt_ratio: next(),
            soc: next(),
            hydraulic_force_n: [next(), next()],
            motor_force_n: [next(), next()],
            energy_recovered_j: next(),
            tyre_force_n: [next(), next(), next(), next()],
            motor_speed_radps: [next(), next()],
            battery_voltage_v: next(),
            battery_current_a: next(),
            inlet_duty: [next(), next(), next(), next()],
            outlet_duty: [next(), next(), next(), next()],
            pump_rpm: next(),
            mode_valves: [true, false, true],
            steer_rad: next(),
            yaw_rate_radps: next(),
            heading_rad: next(),
            x_m: next(),
            y_m: next(),
            lateral_mps: next(),
            lateral_accel_mps2: next(),
            tyre_lateral_force_n: [next(), next(), next(), next()],
            wheel_load_n: [next(), next(), next(), next()],
        }
    }

    #[test]
    fn an_ecu_record_holds_every_field_to_the_bit() {
        use dbc::vehicle::hcu_status::HcuMode;
        use dbc::vehicle::vcu_brake_cmd::BrakeModeReason;
        let e = EcuSample {
            t_s: 1.23,
            target_mpa: [1.0, 2.0, f64::NAN, -0.0],
            setpoint_mpa: [5.0, 6.0, 7.0, 8.5],
            abs: runtime::WheelSet::from_fn(|k| k % 2 == 1),
            hcu_mode: HcuMode::Fault,
            vcu_mode: Some(BrakeModeReason::Regenerative),
        };
        let mut r = [0u8; ECU_RECORD_BYTES];
        for e in [
            e,
            EcuSample {
                vcu_mode: None,
                hcu_mode: HcuMode::Coordinated,
                ..e
            },
        ] {
            encode_ecu(&e, &mut r);
            let back = decode_ecu(&r).expect("decodes");
            assert_eq!(back.t_s, e.t_s);
            assert_eq!(
                back.target_mpa.map(f64::to_bits),
                e.target_mpa.map(f64::to_bits)
            );
            assert_eq!(back.setpoint_mpa, e.setpoint_mpa);
            assert_eq!(back.abs, e.abs);
            assert_eq!(back.hcu_mode, e.hcu_mode);
            assert_eq!(back.vcu_mode, e.vcu_mode);
        }
        r[73] = 99;
        assert!(decode_ecu(&r).is_none(), "no such mode");
    }

    #[test]
    fn each_plant_sample_meets_the_ecus_last_sample_at_or_before_it() {
        let at = |t: f64| EcuSample {
            t_s: t,
            target_mpa: [t; 4],
            setpoint_mpa: [0.0; 4],
            abs: runtime::WheelSet::empty(),
            hcu_mode: dbc::vehicle::hcu_status::HcuMode::Conventional,
            vcu_mode: None,
        };
        let ecu = vec![at(0.01), at(0.02), at(0.025), at(0.05)];
        let trace: Vec<WorldSample> = [0.0, 0.01, 0.02, 0.03, 0.06]
            .iter()
            .map(|&t| WorldSample {
                t_s: t,
                ..sample(1.0)
            })
            .collect();
        let mut got = Vec::new();
        with_ecu(&trace, &ecu, &mut |x, e| {
            got.push((x.t_s, e.map(|e| e.t_s)))
        });
        assert_eq!(
            got,
            vec![
                (0.0, None),
                (0.01, Some(0.01)),
                (0.02, Some(0.02)),
                (0.03, Some(0.025)),
                (0.06, Some(0.05)),
            ]
        );
    }

    #[test]
    fn a_record_holds_every_field_to_the_bit() {
        // Every field distinct, so that two fields swapped or one left out shows.
        let x = sample(0.3);
        let mut r = [0u8; RECORD_BYTES];
        encode(&x, &mut r);
        assert_eq!(decode(&r), x);
        let y = WorldSample {
            mode_valves: [false, true, false],
            wheel_pa: [f64::MIN_POSITIVE / 4.0, -0.0, 1e300, 5e-324],
            ..x
        };
        encode(&y, &mut r);
        let back = decode(&r);
        assert_eq!(back.mode_valves, y.mode_valves);
        assert_eq!(
            back.wheel_pa.map(f64::to_bits),
            y.wheel_pa.map(f64::to_bits)
        );
    }
}
