//! COREQA's training pass per batch (issue 7), printed as JSON: the forward and backward pass
//! of the first BATCHES batches of fold 0 of the default simulated data on one thread,
//! REPEATS times, as the fastest and the median repeat's milliseconds per batch (wall clock
//! and the thread's CPU time). Steadier on a shared machine than `shopkeeper bench`'s
//! one-epoch figure: compare two builds by it.
//!
//!     cargo bench -p learn --bench coreqa          (`-- BATCHES REPEATS [SYSTEM]`, default
//!                                                   40 5 coreqa-retrieve; `coreqa` for the
//!                                                   authors' network)

use learn::nets::{System, default_device};
// As the `shopkeeper` binary trains: mimalloc, freed memory kept (`main`).
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

use learn::train::bench::{coreqa_batch_benchmark, default_dataset};

/// mimalloc's `purge_delay` option, which `shopkeeper` sets to -1 when it trains (freed memory
/// kept, not handed back to the kernel to come back zeroed; `server/src/main.rs`).
const MI_OPTION_PURGE_DELAY: libmimalloc_sys::mi_option_t = 15;

fn main() {
    // SAFETY: nothing else runs yet. One thread, as each training worker runs its shard.
    unsafe { std::env::set_var("RAYON_NUM_THREADS", "1") };
    if std::env::var_os("MIMALLOC_PURGE_DELAY").is_none() {
        // SAFETY: sets a plain option value, as the training binary does.
        unsafe { libmimalloc_sys::mi_option_set(MI_OPTION_PURGE_DELAY, -1) };
    }
    let args: Vec<usize> = std::env::args().skip(1).filter_map(|a| a.parse().ok()).collect();
    let batches = args.first().copied().unwrap_or(40);
    let repeats = args.get(1).copied().unwrap_or(5);
    let system = match std::env::args().skip(1).find(|a| a.parse::<usize>().is_err()) {
        Some(name) => name.parse::<System>().unwrap_or_else(|e| {
            eprintln!("error: {e}");
            std::process::exit(2)
        }),
        None => System::CoreqaRetrieve,
    };
    let dataset = default_dataset().expect("the default simulation runs");
    let report = coreqa_batch_benchmark(&dataset, system, 0, batches, repeats, &default_device())
        .expect("the benchmark runs");
    println!("{}", serde_json::to_string_pretty(&report).expect("serialisable"));
}
