//! Decode + E2E check of one frame (goal: under 50 ns; opendbc's C++
//! parser needs 1.3–5 µs), and the full receive path with message health.

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use dbc::e2e::Checker;
use dbc::vehicle::{vcu_brake_cmd::BrakeMode, VcuBrakeCmd};
use dbc::CanMessage;

fn frames() -> Vec<dbc::Frame> {
    (0..15u8)
        .map(|c| {
            VcuBrakeCmd {
                brake_mode: BrakeMode::Regenerative,
                front_hyd_force_tgt_n: 1234.5 + f64::from(c),
                rear_hyd_force_tgt_n: 321.0,
                brake_strength_req: 0.25,
                ..VcuBrakeCmd::default()
            }
            .to_frame(c)
            .expect("encodes")
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let frames = frames();
    let cfg = VcuBrakeCmd::INFO.e2e.expect("protected");
    c.bench_function("decode+e2e_check VCU_BrakeCmd", |b| {
        let mut chk = Checker::default();
        let mut i = 0usize;
        b.iter(|| {
            let f = &frames[i % frames.len()];
            i += 1;
            let s = chk.check(&cfg, black_box(f.data()));
            let m = VcuBrakeCmd::decode(black_box(f.data()));
            black_box((s, m))
        })
    });
    c.bench_function("decode VCU_BrakeCmd", |b| {
        let f = frames[3];
        b.iter(|| black_box(VcuBrakeCmd::decode(black_box(f.data()))))
    });
    c.bench_function("encode+protect VCU_BrakeCmd", |b| {
        let m = VcuBrakeCmd {
            front_hyd_force_tgt_n: 777.7,
            ..VcuBrakeCmd::default()
        };
        let mut k = 0u8;
        b.iter(|| {
            k = dbc::e2e::next_counter(k);
            black_box(black_box(&m).to_frame(k))
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
