//! `diag`: send UDS requests to an ECU over SocketCAN and print the answers decoded.

use std::process::ExitCode;

use canio::Attach;
use clap::Parser;
use dbc::{Network, NodeId};
use runtime::uds::{self, tester::Exchange, Tester};
use runtime::Instant;

const EXAMPLES: &str = "\
Examples:
  diag hcu 22F190                     the HCU's VIN (ReadDataByIdentifier 0xF190)
  diag vcu '22 0101 0102' 1902FF      the VCU's braking mode and z, then its DTCs
  diag --unlock mcu '2E 0400 42C80000' write the MCU's front_peak_torque_nm (100.0)
  diag --functional vcu 3E00          tester present to every ECU (the VCU's answer shown)

Each REQUEST is hex bytes (spaces allowed). The requests go one after the other to the
ECU's physical address (docs/diagnostics.md: 0x7E0 VCU, 0x7E1 HCU, 0x7E2 MCU, answers at
+ 8); --unlock first opens the extended session and passes SecurityAccess with the key of
--keys (keys/dev.toml's shape; the development keys without it).

Exit codes: 0 every answer positive, 3 a negative answer or none, 1 a CAN interface
failed, 2 bad usage.";

/// Send UDS requests to an emulated (or real) ECU and print the decoded answers.
#[derive(Debug, Parser)]
#[command(version, about, after_help = EXAMPLES)]
struct Args {
    /// The ECU: vcu, hcu or mcu.
    ecu: String,
    /// The requests, each hex bytes.
    #[arg(required = true)]
    requests: Vec<String>,
    /// SocketCAN interface of the vehicle network.
    #[arg(long, default_value_t = Network::Vehicle.info().default_interface.to_string())]
    iface: String,
    /// Send to the functional address (0x7DF; single frames only).
    #[arg(long)]
    functional: bool,
    /// Extended session and SecurityAccess before the requests.
    #[arg(long)]
    unlock: bool,
    /// The key file for --unlock.
    #[arg(long, value_name = "FILE")]
    keys: Option<std::path::PathBuf>,
}

fn hex(s: &str) -> Result<Vec<u8>, String> {
    let digits: String = s.chars().filter(|c| !c.is_whitespace()).collect();
    if digits.is_empty() || !digits.len().is_multiple_of(2) {
        return Err(format!("{s:?}: an even number of hex digits expected"));
    }
    (0..digits.len())
        .step_by(2)
        .map(|i| {
            u8::from_str_radix(&digits[i..i + 2], 16)
                .map_err(|_| format!("{s:?}: not hex at {:?}", &digits[i..i + 2]))
        })
        .collect()
}

fn bytes(b: &[u8]) -> String {
    b.iter()
        .map(|x| format!("{x:02X}"))
        .collect::<Vec<_>>()
        .join(" ")
}

/// One exchange as a line: the answer's bytes and what they mean.
fn describe(x: &Exchange) -> (String, bool) {
    let Some((_, r)) = &x.response else {
        return ("(no answer within P2)".into(), false);
    };
    let mut line = format!("< {}", bytes(r));
    let ok = match r.as_slice() {
        [0x7F, sid, code, ..] => {
            line += &format!(
                "   negative: {} {:02X} {}",
                uds::service_name(*sid),
                code,
                uds::nrc_name(*code)
            );
            false
        }
        [sid, rest @ ..] => {
            line += &format!("   positive: {}", uds::service_name(sid.wrapping_sub(0x40)));
            let text: String = rest
                .iter()
                .map(|&c| if c.is_ascii_graphic() { c as char } else { '.' })
                .collect();
            if rest.len() >= 4
                && rest.iter().filter(|c| c.is_ascii_alphanumeric()).count() * 2 > rest.len()
            {
                line += &format!("   \"{text}\"");
            }
            true
        }
        [] => false,
    };
    (line, ok)
}

fn run(tester: &mut Tester, iface: &str) -> Result<Vec<Exchange>, ExitCode> {
    let attach = [Attach {
        network: Network::Vehicle,
        iface: iface.to_string(),
    }];
    canio::rt::run_until(tester, &attach, |t| t.idle()).map_err(|e| {
        eprintln!("error: {e}");
        ExitCode::from(1)
    })?;
    Ok(tester.take())
}

fn main() -> ExitCode {
    let args = Args::parse();
    canio::init_logging(0, true);
    let ecu = match args.ecu.to_ascii_lowercase().as_str() {
        "vcu" => NodeId::Vcu,
        "hcu" => NodeId::Hcu,
        "mcu" => NodeId::Mcu,
        other => {
            eprintln!("error: unknown ECU {other:?}: vcu, hcu or mcu");
            return ExitCode::from(2);
        }
    };
    let mut requests = Vec::new();
    for r in &args.requests {
        match hex(r) {
            Ok(b) if b.len() <= runtime::isotp::MAX_LEN => requests.push(b),
            Ok(b) => {
                eprintln!(
                    "error: a request of {} bytes: ISO-TP carries at most 4095",
                    b.len()
                );
                return ExitCode::from(2);
            }
            Err(e) => {
                eprintln!("error: {e}");
                return ExitCode::from(2);
            }
        }
    }
    let Some(mut tester) = Tester::new(ecu) else {
        eprintln!("error: the DBC gives {ecu:?} no diagnostic addresses");
        return ExitCode::from(2);
    };
    let mut all_ok = true;
    if args.unlock {
        let keys = match &args.keys {
            None => uds::Keys::dev(),
            Some(p) => match canio::read_file(p)
                .and_then(|t| uds::Keys::parse(&t, &p.display().to_string()))
            {
                Ok(k) => k,
                Err(e) => {
                    eprintln!("error: {e}");
                    return ExitCode::from(2);
                }
            },
        };
        let Some(key) = keys.security_access(ecu) else {
            eprintln!(
                "error: the key file has no [{}] security_access",
                ecu.name()
            );
            return ExitCode::from(2);
        };
        tester.ask(Instant::ZERO, &[0x10, 0x03]);
        tester.ask(Instant::ZERO, &[0x27, 0x01]);
        let x = match run(&mut tester, &args.iface) {
            Ok(x) => x,
            Err(code) => return code,
        };
        let seed = x
            .get(1)
            .and_then(|x| x.response.as_ref())
            .filter(|r| r.1.len() == 18 && r.1[0] == 0x67)
            .map(|r| <[u8; 16]>::try_from(&r.1[2..18]).unwrap_or([0; 16]));
        for e in &x {
            println!("> {}", bytes(&e.request));
            println!("{}", describe(e).0);
        }
        let Some(seed) = seed else {
            eprintln!("error: no seed: the ECU did not open SecurityAccess");
            return ExitCode::from(3);
        };
        let mut req = vec![0x27, 0x02];
        req.extend_from_slice(&uds::security::key_for(&key, &seed));
        tester.ask(Instant::ZERO, &req);
    }
    for r in &requests {
        if args.functional {
            tester.ask_all(Instant::ZERO, r);
        } else {
            tester.ask(Instant::ZERO, r);
        }
    }
    let x = match run(&mut tester, &args.iface) {
        Ok(x) => x,
        Err(code) => return code,
    };
    for e in &x {
        println!("> {}", bytes(&e.request));
        let (line, ok) = describe(e);
        println!("{line}");
        all_ok &= ok;
    }
    if all_ok {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(3)
    }
}
