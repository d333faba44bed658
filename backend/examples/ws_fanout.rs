//! WebSocket fan-out for `benches/server_load.sh`: `CLIENTS` clients on the live
//! sockets of the given battles (or runs), round robin, for `SECONDS`, at sim rate
//! (`speed=1`).
//! Prints one JSON line: frames received, the delivery latency (receive time minus
//! the frame's `t_ms`, the time the server sent it; one machine, one clock) at p50 /
//! p99 / max, and the lateness of frames against their pacing schedule.
//!
//! `cargo run --release --example ws_fanout -- ADDR battles|runs IDS(comma) [CLIENTS] [SECONDS]`

use futures_util::StreamExt;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};
use tokio_tungstenite::tungstenite::Message;

fn now_ms() -> f64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64() * 1000.0)
}

#[tokio::main]
async fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.len() < 3 || !matches!(args[1].as_str(), "battles" | "runs") {
        eprintln!("usage: ws_fanout ADDR battles|runs IDS [CLIENTS] [SECONDS]");
        std::process::exit(2);
    }
    let (addr, kind) = (args[0].clone(), args[1].clone());
    let runs: Vec<String> = args[2].split(',').map(str::to_string).collect();
    let clients: usize = args.get(3).and_then(|a| a.parse().ok()).unwrap_or(50);
    let seconds: f64 = args.get(4).and_then(|a| a.parse().ok()).unwrap_or(60.0);
    let mut tasks = Vec::new();
    for c in 0..clients {
        let url = format!(
            "ws://{addr}/ws/{kind}/{}/live?speed=1",
            runs[c % runs.len()]
        );
        tasks.push(tokio::spawn(async move {
            let (mut ws, _) = tokio_tungstenite::connect_async(&url)
                .await
                .expect("connects");
            let (mut lat, mut late) = (Vec::new(), Vec::new());
            let (mut skipped, mut dt) = (0u64, 0.1f64);
            let mut episode_start: Option<(f64, u64)> = None;
            let end = Instant::now() + Duration::from_secs_f64(seconds);
            while let Ok(Some(Ok(msg))) = tokio::time::timeout_at(end.into(), ws.next()).await {
                let Message::Text(t) = msg else { continue };
                let now = now_ms();
                let v: serde_json::Value = serde_json::from_str(&t).unwrap();
                match v["type"].as_str() {
                    Some("hello") => dt = v["dt"].as_f64().unwrap_or(0.1),
                    Some("episode") => {
                        skipped += v["skipped"].as_u64().unwrap_or(0);
                        episode_start = None;
                    }
                    Some("frame") => {
                        lat.push(now - v["t_ms"].as_f64().unwrap());
                        let step = v["step"].as_u64().unwrap();
                        let (t0, s0) = *episode_start.get_or_insert((now, step));
                        late.push(now - (t0 + (step - s0) as f64 * dt * 1000.0));
                    }
                    _ => {}
                }
            }
            (lat, late, skipped)
        }));
    }
    let (mut lat, mut late, mut skipped) = (Vec::new(), Vec::new(), 0);
    for t in tasks {
        let (l, d, s) = t.await.unwrap();
        lat.extend(l);
        late.extend(d);
        skipped += s;
    }
    let q = |v: &mut Vec<f64>, p: f64| {
        v.sort_by(f64::total_cmp);
        v.get(((v.len() as f64 - 1.0) * p).round() as usize)
            .copied()
            .unwrap_or(f64::NAN)
    };
    println!(
        "{{\"clients\":{clients},\"sources\":{},\"seconds\":{seconds},\"frames\":{},\"latency_p50_ms\":{:.2},\"latency_p99_ms\":{:.2},\"latency_max_ms\":{:.2},\"late_p50_ms\":{:.2},\"late_p99_ms\":{:.2},\"episodes_skipped\":{skipped}}}",
        runs.len(),
        lat.len(),
        q(&mut lat, 0.5),
        q(&mut lat, 0.99),
        q(&mut lat, 1.0),
        q(&mut late, 0.5),
        q(&mut late, 0.99),
    );
}
