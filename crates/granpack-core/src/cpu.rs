//! CPU time of the calling thread and of the process, the load average and the CPU model
//! (Linux `/proc`; `None` elsewhere).
//!
//! The one home of the CPU meters and of the machine description: the jobs' stage logs, the
//! cost tables, the benchmark fixture and the xtask reports read them. On a shared machine wall
//! time is inflated by the load; CPU time is not, and every speed measurement states the load.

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

/// The 1-, 5- and 15-minute load averages as `/proc/loadavg` writes them (`"2.99 2.62 2.25"`).
/// `None` where unavailable.
pub fn load_average() -> Option<String> {
    let s = std::fs::read_to_string("/proc/loadavg").ok()?;
    Some(s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
}

/// [`load_average`], or `"unknown"` where unavailable (for reports that always print it).
pub fn load_average_text() -> String {
    load_average().unwrap_or_else(|| "unknown".into())
}

/// The 1-minute load average as a number (the first field of `/proc/loadavg`). `None` where
/// unavailable.
pub fn load_average_1min() -> Option<f64> {
    std::fs::read_to_string("/proc/loadavg")
        .ok()?
        .split_whitespace()
        .next()?
        .parse()
        .ok()
}

/// The CPU model (`model name` of `/proc/cpuinfo`). `None` where unavailable.
pub fn cpu_model() -> Option<String> {
    let s = std::fs::read_to_string("/proc/cpuinfo").ok()?;
    s.lines()
        .find_map(|l| l.strip_prefix("model name")?.split(':').nth(1))
        .map(|m| m.trim().to_string())
}

/// One line describing the machine: `"<CPU model>, <cores> cores"` (`"unknown CPU"` where the
/// model is unavailable; the cores are those available to this process).
pub fn machine() -> String {
    let cpu = cpu_model().unwrap_or_else(|| "unknown CPU".into());
    let cores = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(0);
    format!("{cpu}, {cores} cores")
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

    #[test]
    fn load_average_has_three_numbers_and_machine_names_the_cores() {
        if let Some(l) = load_average() {
            let v: Vec<f64> = l.split(' ').map(|x| x.parse().unwrap()).collect();
            assert_eq!(v.len(), 3, "{l}");
            assert!(v.iter().all(|x| *x >= 0.0), "{l}");
        }
        let m = machine();
        assert!(m.ends_with(" cores"), "{m}");
        assert!(!m.starts_with(", "), "{m}");
    }
}
