//! An open-loop HTTP load generator for `benches/server_load.sh`: GETs `URL` at a fixed
//! rate for a fixed time and prints the latency percentiles as one JSON line. Each
//! request's latency counts from when it was due, not from when a busy client got
//! round to it, so a slow server cannot hide queueing (no coordinated omission).
//!
//! `cargo run --release --example load -- URL [RATE/s] [SECONDS] [CONNECTIONS]`

use std::sync::Arc;
use std::time::{Duration, Instant};
use tokio::sync::{Mutex, Semaphore};

#[tokio::main]
async fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(url) = args.first().cloned() else {
        eprintln!("usage: load URL [RATE] [SECONDS] [CONNECTIONS]");
        std::process::exit(2);
    };
    let num = |i: usize, d: f64| args.get(i).and_then(|a| a.parse().ok()).unwrap_or(d);
    let (rate, seconds, conns) = (num(1, 1000.0), num(2, 20.0), num(3, 16.0) as usize);
    let client = reqwest::Client::builder()
        .pool_max_idle_per_host(conns)
        .build()
        .unwrap();
    let slots = Arc::new(Semaphore::new(conns));
    let latencies = Arc::new(Mutex::new(Vec::<f64>::new()));
    let errors = Arc::new(std::sync::atomic::AtomicUsize::new(0));
    let start = Instant::now();
    let total = (rate * seconds) as u64;
    let mut tasks = Vec::with_capacity(total as usize);
    for k in 0..total {
        let due = start + Duration::from_secs_f64(k as f64 / rate);
        tokio::time::sleep_until(due.into()).await;
        let (client, url, slots, latencies, errors) = (
            client.clone(),
            url.clone(),
            slots.clone(),
            latencies.clone(),
            errors.clone(),
        );
        tasks.push(tokio::spawn(async move {
            let _permit = slots.acquire().await.unwrap();
            let ok = match client.get(&url).send().await {
                Ok(r) => r.status().is_success() && r.bytes().await.is_ok(),
                Err(_) => false,
            };
            if ok {
                latencies
                    .lock()
                    .await
                    .push(due.elapsed().as_secs_f64() * 1000.0);
            } else {
                errors.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            }
        }));
    }
    for t in tasks {
        let _ = t.await;
    }
    let elapsed = start.elapsed().as_secs_f64();
    let mut l = latencies.lock().await.clone();
    l.sort_by(f64::total_cmp);
    let q = |p: f64| {
        l.get(((l.len() as f64 - 1.0) * p).round() as usize)
            .copied()
            .unwrap_or(f64::NAN)
    };
    println!(
        "{{\"url\":\"{url}\",\"rate\":{rate},\"seconds\":{elapsed:.1},\"requests\":{},\"errors\":{},\"achieved_rate\":{:.0},\"p50_ms\":{:.2},\"p90_ms\":{:.2},\"p99_ms\":{:.2},\"max_ms\":{:.2}}}",
        l.len(),
        errors.load(std::sync::atomic::Ordering::Relaxed),
        l.len() as f64 / elapsed,
        q(0.5),
        q(0.9),
        q(0.99),
        q(1.0)
    );
}
