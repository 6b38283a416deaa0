//! CPU time of the calling thread and of the process (Linux `/proc`; `None` elsewhere).
//!
//! The one home of the CPU meters: the jobs' stage logs, the cost tables and the benchmarks
//! read them. On a shared machine wall time is inflated by the load; CPU time is not.

/// CPU time (s) consumed so far by the calling thread, from `/proc/thread-self/schedstat`
/// (nanoseconds on the CPU). `None` where that file does not exist.
pub fn thread_cpu_seconds() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    let ns: f64 = s.split_whitespace().next()?.parse().ok()?;
    Some(ns * 1e-9)
}

/// CPU time (user + system, s) of the whole process so far, from `/proc/self/stat`
/// (assuming the usual 100 clock ticks per second). `None` where unavailable.
pub fn process_cpu_seconds() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/self/stat").ok()?;
    // Fields after the parenthesised command name; utime and stime are fields 14 and 15.
    let rest = &s[s.rfind(')')? + 2..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    let utime: f64 = f.get(11)?.parse().ok()?;
    let stime: f64 = f.get(12)?.parse().ok()?;
    Some((utime + stime) / 100.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thread_time_grows_with_work_and_stays_below_process_time() {
        let (Some(t0), Some(p0)) = (thread_cpu_seconds(), process_cpu_seconds()) else {
            eprintln!("no /proc CPU meters on this system: nothing to check");
            return;
        };
        // Busy work until the thread meter has moved by at least 30 ms.
        let mut x = 1.0f64;
        while thread_cpu_seconds().unwrap() - t0 < 0.03 {
            for _ in 0..100_000 {
                x = (x * 1.000_001).sin() + 1.0;
            }
        }
        assert!(x.is_finite());
        let t1 = thread_cpu_seconds().unwrap();
        let p1 = process_cpu_seconds().unwrap();
        assert!(t1 > t0);
        // The process meter counts in 10 ms ticks and includes this thread.
        assert!(p1 - p0 >= (t1 - t0) - 0.02, "{p0} {p1} {t0} {t1}");
    }
}
