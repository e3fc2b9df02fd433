//! The sweeps' frames measured on every core.

/// `f(0..n)` on `available_parallelism` scoped threads, each a contiguous run of
/// indices; the results in index order.
pub fn map_frames<T: Send>(n: u32, f: impl Fn(u32) -> T + Sync) -> Vec<T> {
    let threads = std::thread::available_parallelism().map_or(1, |t| t.get());
    let ks: Vec<u32> = (0..n).collect();
    let chunk = ks.len().div_ceil(threads).max(1);
    let f = &f;
    std::thread::scope(|sc| {
        let handles: Vec<_> = ks
            .chunks(chunk)
            .map(|part| sc.spawn(move || part.iter().map(|&k| f(k)).collect::<Vec<T>>()))
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().expect("a sweep frame panicked"))
            .collect()
    })
}
