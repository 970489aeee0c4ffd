//! How long a model takes to load, and whether its prebuilt tables were used: loads each file
//! given `ROUNDS` times in alternation (paired rounds: the machine's load moves both alike) and
//! prints the median and range per file.
//!
//! `cargo run --release -p uplift-model --example load_time -- ROUNDS FILE...`, e.g. a model
//! written by `uplift fit` and the same written with `--with-cache`. Each round also times
//! 200,000 queries at random RGB on each loaded model (81 samples each), so that a cache read
//! in place from the mapped file is raced against a built one.

use std::time::Instant;
use uplift_model::model::Model;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let rounds: usize = args.next().ok_or("ROUNDS FILE...")?.parse()?;
    let files: Vec<String> = args.collect();
    let mut times = vec![Vec::new(); files.len()];
    let mut prebuilt = vec![false; files.len()];
    let mut queries = vec![Vec::new(); files.len()];
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut next = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let rgb: Vec<[f64; 3]> = (0..200_000).map(|_| [next(), next(), next()]).collect();
    for _ in 0..rounds {
        for (i, f) in files.iter().enumerate() {
            let start = Instant::now();
            let m = Model::load(std::path::Path::new(f))?;
            times[i].push(start.elapsed().as_secs_f64() * 1e3);
            prebuilt[i] = m.cache_from_file();
            let mut s = [0f32; 81];
            let mut sum = 0f32;
            let start = Instant::now();
            for x in &rgb {
                m.uplift(*x, &mut s);
                sum += s[40];
            }
            queries[i].push(start.elapsed().as_secs_f64() * 1e9 / rgb.len() as f64);
            std::hint::black_box(sum);
        }
    }
    for (i, f) in files.iter().enumerate() {
        let t = &mut times[i];
        t.sort_by(f64::total_cmp);
        let q = &mut queries[i];
        q.sort_by(f64::total_cmp);
        println!(
            "{f}: load median {:.1} ms (fastest {:.1}, slowest {:.1}) over {rounds} rounds; tables from the file: {}; random query median {:.0} ns",
            t[t.len() / 2],
            t[0],
            t[t.len() - 1],
            prebuilt[i],
            q[q.len() / 2]
        );
    }
    Ok(())
}
