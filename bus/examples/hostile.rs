//! A stranger on a served run's port: `cargo run --release -p bus --example hostile --
//! ENDPOINT ROBOTS SECONDS [HELLOS [SESSIONS]]` attacks the run at ENDPOINT (`hpr serve`) for SECONDS with a
//! hostile Zenoh session (`bus::zenoh::hostile`; HELLOS per robot every 20 ms, 4 unless given;
//! SESSIONS further idle sessions, none unless given)
//! and says what it saw and did; with `HPR_JOIN_TOKEN` set, also how many of the frames it saw
//! held the token.

use bus::zenoh::hostile::{Hostile, HostileOptions};
use std::time::Duration;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let (Some(endpoint), Some(Ok(n_robots)), Some(Ok(seconds))) =
        (args.get(1), args.get(2).map(|a| a.parse::<usize>()), args.get(3).map(|a| a.parse::<f64>()))
    else {
        eprintln!("usage: hostile ENDPOINT ROBOTS SECONDS [HELLOS [SESSIONS]]");
        std::process::exit(2);
    };
    let hellos_per_period = args.get(4).and_then(|a| a.parse().ok()).unwrap_or(4);
    let idle_sessions = args.get(5).and_then(|a| a.parse().ok()).unwrap_or(0);
    let options = HostileOptions { n_robots, hellos_per_period, idle_sessions, ..HostileOptions::default() };
    let hostile = match Hostile::attach(endpoint, options, Duration::from_secs(30)) {
        Ok(hostile) => hostile,
        Err(e) => {
            eprintln!("hostile: {e}");
            std::process::exit(1);
        }
    };
    std::thread::sleep(Duration::from_secs_f64(seconds));
    let report = hostile.finish();
    let token = std::env::var("HPR_JOIN_TOKEN").ok().and_then(|t| u64::from_str_radix(&t, 16).ok());
    println!(
        "seen {} frames on {} keys, {} liveliness tokens; put {} replays, {} altered, {} forged, {} HELLOs; \
         faked {} liveliness tokens; {} idle sessions; frames holding the token: {}",
        report.frames_seen,
        report.keys.len(),
        report.liveliness.len(),
        report.replayed,
        report.altered,
        report.forged,
        report.hellos,
        report.tokens_faked,
        report.idle_sessions,
        token.map_or("(HPR_JOIN_TOKEN not set)".into(), |t| report.frames_holding(t).to_string())
    );
}
