//! A fixed pool of scoped worker threads over a list of independent jobs (the trials of the
//! simulation study and of the protocol).

use crate::error::Error;

/// Runs `f` on every job with `threads` workers (job `i` goes to worker `i % threads`) and
/// returns the results in job order; the first error (in job order) wins. `done` is called
/// after each job (a progress bar). A panicking worker is an error, not a panic.
pub fn par_map<J, R, F>(
    jobs: &[J],
    threads: usize,
    f: F,
    done: impl Fn() + Sync,
) -> Result<Vec<R>, Error>
where
    J: Sync,
    R: Send,
    F: Fn(&J) -> Result<R, Error> + Sync,
{
    let threads = threads.clamp(1, jobs.len().max(1));
    let (f, done) = (&f, &done);
    let per_worker: Vec<Vec<(usize, Result<R, Error>)>> = std::thread::scope(|scope| {
        let handles: Vec<_> = (0..threads)
            .map(|w| {
                scope.spawn(move || {
                    (w..jobs.len())
                        .step_by(threads)
                        .map(|i| {
                            let r = f(&jobs[i]);
                            done();
                            (i, r)
                        })
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        handles
            .into_iter()
            .enumerate()
            .map(|(w, h)| {
                h.join().unwrap_or_else(|_| {
                    vec![(
                        w,
                        Err(Error::from(hri_sim::Error::Panicked(format!(
                            "worker {w} panicked"
                        )))),
                    )]
                })
            })
            .collect()
    });
    let mut all: Vec<(usize, Result<R, Error>)> = per_worker.into_iter().flatten().collect();
    all.sort_by_key(|(i, _)| *i);
    all.into_iter().map(|(_, r)| r).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::{AtomicUsize, Ordering};

    #[test]
    fn results_keep_job_order_and_errors_surface() {
        let jobs: Vec<u64> = (0..23).collect();
        let count = AtomicUsize::new(0);
        for threads in [1, 2, 5, 64] {
            let r = par_map(
                &jobs,
                threads,
                |&j| Ok(j * j),
                || {
                    count.fetch_add(1, Ordering::Relaxed);
                },
            )
            .unwrap();
            assert_eq!(r, jobs.iter().map(|j| j * j).collect::<Vec<_>>());
        }
        assert_eq!(count.load(Ordering::Relaxed), 4 * 23);
        let e = par_map(
            &jobs,
            3,
            |&j| {
                if j % 7 == 5 {
                    Err(Error::from(hri_sim::Error::Argument(format!(
                        "job {j} failed"
                    ))))
                } else {
                    Ok(j)
                }
            },
            || {},
        )
        .unwrap_err();
        assert_eq!(e.to_string(), "job 5 failed");
        let empty: Vec<u8> = Vec::new();
        assert!(par_map(&empty, 2, |&j| Ok(j), || {}).unwrap().is_empty());
    }

    #[test]
    fn a_panicking_job_is_an_error() {
        let jobs = [0, 1, 2];
        let r = par_map(
            &jobs,
            2,
            |&j| {
                assert!(j != 1, "boom");
                Ok(j)
            },
            || {},
        );
        assert!(r.unwrap_err().to_string().contains("panicked"));
    }
}
