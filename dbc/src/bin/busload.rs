//! Print the worst-case bus load of every network from the DBCs.
//!
//! Usage: `cargo run -p dbc --bin busload`. Exit code 1 when a network is over
//! the 40 % bound.

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.iter().any(|a| a == "-V" || a == "--version") {
        println!("busload {}", env!("CARGO_PKG_VERSION"));
        return;
    }
    if let Some(bad) = args
        .iter()
        .find(|a| !(a.as_str() == "-h" || a.as_str() == "--help"))
    {
        eprintln!("error: unexpected argument {bad:?}; busload takes none (try --help)");
        std::process::exit(2);
    }
    if !args.is_empty() {
        println!(
            "busload: worst-case load of each CAN network, from its DBC\n\n\
             Usage: busload\n\n\
             Per message: ID, DLC, cycle time, worst-case frame bits with bit stuffing and bit/s;\n\
             per network: total load against its bitrate and the 40 % bound.\n\
             Example:\n  cargo run -p dbc --bin busload\n\n\
             Exit codes: 0 every network within the bound, 1 a network over it, 2 bad usage."
        );
        return;
    }
    print!("{}", dbc::load::report());
    let over = dbc::Network::ALL
        .iter()
        .any(|&n| dbc::load::network_load(n) > dbc::load::MAX_LOAD);
    if over {
        std::process::exit(1);
    }
}
