//! `vcu`: the vehicle control unit on a SocketCAN interface.

use std::process::ExitCode;

use canio::Attach;
use clap::Parser;
use dbc::Network;

const EXAMPLES: &str = "\
Examples:
  scripts/vcan-up.sh && cargo run -p vcu      run on vcan0 (the vehicle network's default)
  vcu --iface can0                              run on a real CAN interface
  RUST_LOG=debug vcu                            log every input change
  candump -L vcan0 | cantools decode dbc/vehicle.dbc   watch what it sends

Sends VCU_BrakeCmd, VCU_MotorCmd (10 ms), VCU_CvtCmd (20 ms) and VCU_Status (100 ms)
as dbc/vehicle.dbc defines them, with E2E counters and CRCs; logs once when an input
goes missing or stale and once when it returns. Stops on SIGINT/SIGTERM.

With --clock lockstep it waits for the plant's SIM_Sync (plant --scenario FILE --clock
lockstep), runs one tick per SYNC and stops when the plant ends the run.

Exit codes: 0 stopped by a signal or the run ended, 1 the CAN interface failed, 2 bad usage.";

/// Vehicle control unit of the ehb-emu electro-hydraulic brake emulator.
#[derive(Debug, Parser)]
#[command(version, about, after_help = EXAMPLES)]
struct Args {
    /// SocketCAN interface of the vehicle network.
    #[arg(long, default_value_t = Network::Vehicle.info().default_interface.to_string())]
    iface: String,
    #[command(flatten)]
    common: canio::CommonArgs,
}

fn main() -> ExitCode {
    let args = Args::parse();
    args.common.init_logging();
    let params = match args
        .common
        .calibration(vcu::strategy::VcuParams::from_scenario)
    {
        Ok(p) => p,
        Err(code) => return code,
    };
    let keys = match args.common.security_keys() {
        Ok(k) => k,
        Err(code) => return code,
    };
    canio::run_ecu(
        move |at| {
            vcu::Vcu::with_params(at, params.clone())
                .with_keys(&keys)
                .with_entropy(canio::entropy())
        },
        &[Attach {
            network: Network::Vehicle,
            iface: args.iface,
        }],
        &args.common,
    )
}
