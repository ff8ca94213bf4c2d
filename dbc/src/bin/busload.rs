//! Print the worst-case bus load of every network from the DBCs.
//!
//! Usage: `cargo run -p dbc --bin busload`. Exit code 1 when a network is over
//! the 40 % bound.

use clap::Parser;

#[derive(Debug, Parser)]
#[command(
    version,
    about = "Worst-case load of each CAN network, from its DBC.",
    long_about = "Worst-case load of each CAN network, from its DBC.\n\n\
                  Per message: ID, DLC, cycle time, worst-case frame bits with bit stuffing and \
                  bit/s; per network: total load against its bitrate and the 40 % bound.",
    after_help = "Example:\n  cargo run -p dbc --bin busload\n\n\
                  Exit codes: 0 every network within the bound, 1 a network over it, 2 bad usage."
)]
struct Args {}

fn main() {
    let _ = Args::parse();
    print!("{}", dbc::load::report());
    let over = dbc::Network::ALL
        .iter()
        .any(|&n| dbc::load::network_load(n) > dbc::load::MAX_LOAD);
    if over {
        std::process::exit(1);
    }
}
