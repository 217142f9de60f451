//! The worker pool of the studies: a sweep's runs and each of tune's evaluations run on it.
//! Scoped threads each take the next index free, so work is spread as it finishes and nothing
//! outlives the call.

use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// Runs `f` on every index `0..n` on up to `workers` threads; stops handing out indices once one
/// fails (the first error is returned) or `stop` is set.
pub(crate) fn each<F>(n: usize, workers: usize, stop: &AtomicBool, f: F) -> anyhow::Result<()>
where
    F: Fn(usize) -> anyhow::Result<()> + Sync,
{
    let next = AtomicUsize::new(0);
    let failed: Mutex<Option<anyhow::Error>> = Mutex::new(None);
    std::thread::scope(|scope| {
        for _ in 0..workers.min(n).max(1) {
            scope.spawn(|| {
                loop {
                    if stop.load(Ordering::Relaxed) || failed.lock().map_or(true, |f| f.is_some()) {
                        return;
                    }
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    if i >= n {
                        return;
                    }
                    if let Err(e) = f(i)
                        && let Ok(mut first) = failed.lock()
                    {
                        first.get_or_insert(e);
                        return;
                    }
                }
            });
        }
    });
    match failed.into_inner() {
        Ok(Some(e)) => Err(e),
        Ok(None) => Ok(()),
        Err(_) => Err(anyhow::anyhow!("a worker panicked")),
    }
}

/// `f` of every item, in order, on up to `workers` threads; the first error if one failed.
pub(crate) fn map<T: Sync, R: Send, F>(
    items: &[T],
    workers: usize,
    stop: &AtomicBool,
    f: F,
) -> anyhow::Result<Vec<Option<R>>>
where
    F: Fn(&T) -> anyhow::Result<R> + Sync,
{
    let out: Mutex<Vec<Option<R>>> = Mutex::new((0..items.len()).map(|_| None).collect());
    each(items.len(), workers, stop, |i| {
        let r = f(&items[i])?;
        out.lock()
            .map_err(|_| anyhow::anyhow!("a worker panicked"))?[i] = Some(r);
        Ok(())
    })?;
    out.into_inner()
        .map_err(|_| anyhow::anyhow!("a worker panicked"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_item_is_mapped_once_in_order_on_any_number_of_workers() {
        let never = AtomicBool::new(false);
        let items: Vec<u64> = (0..100).collect();
        for workers in [1, 2, 7, 200] {
            let out = map(&items, workers, &never, |x| Ok(x * x)).expect("maps");
            let out: Vec<u64> = out.into_iter().map(|x| x.expect("every item")).collect();
            assert_eq!(out, items.iter().map(|x| x * x).collect::<Vec<_>>());
        }
    }

    #[test]
    fn the_first_error_is_returned_and_a_set_stop_hands_out_nothing() {
        let never = AtomicBool::new(false);
        let r = each(50, 2, &never, |i| {
            if i == 7 {
                anyhow::bail!("seven")
            } else {
                Ok(())
            }
        });
        assert_eq!(r.err().map(|e| e.to_string()).as_deref(), Some("seven"));
        let stopped = AtomicBool::new(true);
        let ran = AtomicUsize::new(0);
        each(50, 2, &stopped, |_| {
            ran.fetch_add(1, Ordering::Relaxed);
            Ok(())
        })
        .expect("no error");
        assert_eq!(ran.load(Ordering::Relaxed), 0);
    }
}
