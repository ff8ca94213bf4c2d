//! `plant`: the plant's nodes on SocketCAN.

use std::process::ExitCode;

use canio::Attach;
use clap::Parser;
use dbc::Network;
use runtime::Instant;

const EXAMPLES: &str = "\
Examples:
  scripts/vcan-up.sh && cargo run -p plant      vehicle network on vcan0, I/O network on vcan1

Sends the messages of BCU, TCU, SNS (vehicle network) and HU, WSS, INV (I/O
network) at their DBC cycle times. Until the physical model lands, the values
are the DBC start values (a restbus).

Exit codes: 0 stopped by a signal, 1 a CAN interface failed, 2 bad usage.";

/// The plant (hydraulics, car, battery, sensors) of the ehb-emu brake emulator.
#[derive(Debug, Parser)]
#[command(version, about, after_help = EXAMPLES)]
struct Args {
    /// SocketCAN interface of the vehicle network.
    #[arg(long, default_value_t = Network::Vehicle.info().default_interface.to_string())]
    iface: String,
    /// SocketCAN interface of the hardware I/O network.
    #[arg(long, default_value_t = Network::Io.info().default_interface.to_string())]
    io_iface: String,
    /// More log output (-v debug, -vv trace). RUST_LOG overrides.
    #[arg(short, long, action = clap::ArgAction::Count)]
    verbose: u8,
    /// Only warnings and errors.
    #[arg(short, long)]
    quiet: bool,
}

fn main() -> ExitCode {
    let args = Args::parse();
    canio::init_logging(args.verbose, args.quiet);
    let mut node = plant::stand_in(Instant::ZERO);
    canio::main_loop(
        &mut node,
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
    )
}
