//! Criterion measurements of CPU time instead of wall time: on a shared or virtual machine a
//! wall-clock median counts the time the bench waited for a core; CPU time does not.
//!
//! - [`ThreadCpu`]: the bench thread's CPU time (what a control loop on that thread pays);
//! - [`ProcessCpu`]: the whole process's (helper threads included: the total cost).

use criterion::measurement::{Measurement, ValueFormatter};
use criterion::Throughput;

fn clock_ns(clock: libc::clockid_t) -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes into the timespec we own.
    unsafe { libc::clock_gettime(clock, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// CPU time of the calling thread (`CLOCK_THREAD_CPUTIME_ID`), ns.
pub fn thread_cpu_ns() -> u64 {
    clock_ns(libc::CLOCK_THREAD_CPUTIME_ID)
}

/// CPU time of the process, all threads (`CLOCK_PROCESS_CPUTIME_ID`), ns.
pub fn process_cpu_ns() -> u64 {
    clock_ns(libc::CLOCK_PROCESS_CPUTIME_ID)
}

struct NsFormatter;

impl ValueFormatter for NsFormatter {
    fn scale_values(&self, ns: f64, values: &mut [f64]) -> &'static str {
        let (f, unit) = if ns < 1e3 {
            (1.0, "ns")
        } else if ns < 1e6 {
            (1e-3, "µs")
        } else {
            (1e-6, "ms")
        };
        values.iter_mut().for_each(|v| *v *= f);
        unit
    }
    fn scale_throughputs(&self, _t: f64, _th: &Throughput, values: &mut [f64]) -> &'static str {
        self.scale_values(1.0, values)
    }
    fn scale_for_machines(&self, _values: &mut [f64]) -> &'static str {
        "ns"
    }
}

macro_rules! cpu_measurement {
    ($name:ident, $clock:ident, $doc:literal) => {
        #[doc = $doc]
        #[derive(Clone, Copy, Debug, Default)]
        pub struct $name;

        impl Measurement for $name {
            type Intermediate = u64;
            type Value = u64;
            fn start(&self) -> u64 {
                $clock()
            }
            fn end(&self, i: u64) -> u64 {
                $clock().saturating_sub(i)
            }
            fn add(&self, a: &u64, b: &u64) -> u64 {
                a + b
            }
            fn zero(&self) -> u64 {
                0
            }
            fn to_f64(&self, v: &u64) -> f64 {
                *v as f64
            }
            fn formatter(&self) -> &dyn ValueFormatter {
                &NsFormatter
            }
        }
    };
}

cpu_measurement!(
    ThreadCpu,
    thread_cpu_ns,
    "A criterion measurement: CPU time of the bench thread, ns."
);
cpu_measurement!(
    ProcessCpu,
    process_cpu_ns,
    "A criterion measurement: CPU time of the whole process (every thread), ns."
);

#[cfg(test)]
mod tests {
    use super::*;

    /// Spins until the calling thread has used `ns` of CPU time (not wall time: the test
    /// holds on a loaded machine).
    fn spin_cpu(ns: u64) -> u64 {
        let t0 = thread_cpu_ns();
        let mut x = 0u64;
        while thread_cpu_ns() - t0 < ns {
            x = x.wrapping_add(std::hint::black_box(1));
        }
        x
    }

    #[test]
    fn cpu_clocks_advance_with_work_and_the_process_counts_other_threads() {
        let (t0, p0) = (thread_cpu_ns(), process_cpu_ns());
        std::thread::spawn(|| spin_cpu(50_000_000)).join().unwrap();
        let (t1, p1) = (thread_cpu_ns(), process_cpu_ns());
        assert!(
            t1 - t0 < 25_000_000,
            "waiting on a join costs this thread little"
        );
        assert!(
            p1 - p0 >= 50_000_000,
            "the other thread's work counts for the process"
        );
        spin_cpu(50_000_000);
        assert!(thread_cpu_ns() - t1 >= 50_000_000);
        assert!(process_cpu_ns() - p1 >= 50_000_000);
    }
}
