//! The CPU's measured fp32 FMA throughput, beside the nominal peak the other benches divide by
//! (cores × lanes × 2 FMA units × 2 × clock): independent fused multiply-adds on 12 vector
//! accumulators (more than latency × units on any x86 core), one thread and one per core.
//! What it shows: how much of the nominal peak a kernel could reach at all on this machine
//! (one FMA unit, or AVX-512 clocking down, halves it).
//!
//! `cargo bench --bench peak`

#![allow(missing_docs)]

use std::time::Instant;

/// Vector multiply-adds per accumulator per call.
const ITERS: usize = 20_000_000;
/// Independent accumulators.
const ACC: usize = 12;

#[cfg(target_arch = "x86_64")]
mod x86 {
    use super::{ACC, ITERS};
    use std::arch::x86_64::*;

    /// `ITERS × ACC` 16-lane FMAs; returns a value that depends on all of them.
    #[target_feature(enable = "avx512f")]
    pub unsafe fn fma512(seed: f32) -> f32 {
        let mut acc = [_mm512_set1_ps(seed); ACC];
        let a = _mm512_set1_ps(0.999_999);
        let b = _mm512_set1_ps(1e-7);
        for _ in 0..ITERS {
            for x in acc.iter_mut() {
                *x = _mm512_fmadd_ps(*x, a, b);
            }
        }
        let mut s = _mm512_setzero_ps();
        for x in acc {
            s = _mm512_add_ps(s, x);
        }
        _mm512_reduce_add_ps(s)
    }

    /// The same with 8-lane AVX2 FMAs.
    #[target_feature(enable = "avx2,fma")]
    pub unsafe fn fma256(seed: f32) -> f32 {
        let mut acc = [_mm256_set1_ps(seed); ACC];
        let a = _mm256_set1_ps(0.999_999);
        let b = _mm256_set1_ps(1e-7);
        for _ in 0..ITERS {
            for x in acc.iter_mut() {
                *x = _mm256_fmadd_ps(*x, a, b);
            }
        }
        let mut s = _mm256_setzero_ps();
        for x in acc {
            s = _mm256_add_ps(s, x);
        }
        let mut out = [0f32; 8];
        _mm256_storeu_ps(out.as_mut_ptr(), s);
        out.iter().sum()
    }
}

/// GFLOP/s of `threads` threads each running `f` once (best of 3).
fn measure(threads: usize, lanes: usize, f: fn(f32) -> f32) -> f64 {
    let flops = (threads * ITERS * ACC * lanes * 2) as f64;
    (0..3)
        .map(|_| {
            let t = Instant::now();
            let sink: f32 = std::thread::scope(|s| {
                let hs: Vec<_> = (0..threads)
                    .map(|i| s.spawn(move || f(1.0 + i as f32)))
                    .collect();
                hs.into_iter().map(|h| h.join().unwrap()).sum()
            });
            std::hint::black_box(sink);
            flops / t.elapsed().as_secs_f64() / 1e9
        })
        .fold(0.0, f64::max)
}

fn main() {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let info = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
    let model = info
        .lines()
        .find(|l| l.starts_with("model name"))
        .and_then(|l| l.split(':').nth(1))
        .unwrap_or("?")
        .trim()
        .to_string();
    let mhz = info
        .lines()
        .find(|l| l.starts_with("cpu MHz"))
        .and_then(|l| l.split(':').nth(1)?.trim().parse::<f64>().ok())
        .unwrap_or(2000.0);
    println!("{model}, {cores} cores, {:.2} GHz nominal", mhz / 1000.0);
    #[cfg(target_arch = "x86_64")]
    {
        let mut forms: Vec<(&str, usize, fn(f32) -> f32)> = Vec::new();
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: the feature was detected at run time.
            forms.push(("AVX-512", 16, |s| unsafe { x86::fma512(s) }));
        }
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            // SAFETY: the features were detected at run time.
            forms.push(("AVX2", 8, |s| unsafe { x86::fma256(s) }));
        }
        println!("| form | threads | GFLOP/s | nominal (2 FMA units) | share of nominal |");
        println!("|---|---|---|---|---|");
        for (name, lanes, f) in forms {
            for threads in [1, cores] {
                let nominal = threads as f64 * lanes as f64 * 2.0 * 2.0 * mhz / 1000.0;
                let got = measure(threads, lanes, f);
                println!(
                    "| {name} | {threads} | {got:.1} | {nominal:.1} | {:.0}% |",
                    100.0 * got / nominal
                );
            }
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    println!("*** only x86-64 is measured here ***");
}
