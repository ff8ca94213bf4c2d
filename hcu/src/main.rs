//! `hcu`: the hydraulic control unit on SocketCAN.

use std::process::ExitCode;

use canio::Attach;
use clap::Parser;
use dbc::Network;

const EXAMPLES: &str = "\
Examples:
  scripts/vcan-up.sh && cargo run -p hcu        vehicle network on vcan0, I/O network on vcan1
  hcu --iface can0 --io-iface can1              real interfaces

Receives VCU_BrakeCmd and the sensors; sends HCU_Status, HCU_WheelPressure and
HCU_WheelSpeed (10 ms) on the vehicle network and HCU_ValveDriveFront/Rear (5 ms)
on the I/O network, as dbc/vehicle.dbc and dbc/io.dbc define them.

With --clock lockstep it waits for the plant's SIM_Sync (plant --scenario FILE --clock
lockstep), runs one tick per SYNC and stops when the plant ends the run.

Exit codes: 0 stopped by a signal or the run ended, 1 a CAN interface failed, 2 bad usage.";

/// Hydraulic control unit of the ehb-emu electro-hydraulic brake emulator.
#[derive(Debug, Parser)]
#[command(version, about, after_help = EXAMPLES)]
struct Args {
    /// SocketCAN interface of the vehicle network.
    #[arg(long, default_value_t = Network::Vehicle.info().default_interface.to_string())]
    iface: String,
    /// SocketCAN interface of the hardware I/O network.
    #[arg(long, default_value_t = Network::Io.info().default_interface.to_string())]
    io_iface: String,
    #[command(flatten)]
    common: canio::CommonArgs,
}

fn main() -> ExitCode {
    let args = Args::parse();
    args.common.init_logging();
    let params = match args.common.calibration(hcu::HcuParams::from_scenario) {
        Ok(p) => p,
        Err(code) => return code,
    };
    let keys = match args.common.security_keys() {
        Ok(k) => k,
        Err(code) => return code,
    };
    canio::run_ecu(
        move |at| {
            hcu::Hcu::with_params(at, params)
                .with_keys(&keys)
                .with_entropy(canio::entropy())
        },
        &[
            Attach {
                network: Network::Vehicle,
                iface: args.iface,
            },
            Attach {
                network: Network::Io,
                iface: args.io_iface,
            },
        ],
        &args.common,
    )
}
