//! Running the units of runs: every (run, trial) on a thread pool of its own, largest scene first,
//! finished trials written strictly in trial order by the calling thread.

use crate::error::{Error, Result};
use crate::trial::{AttemptRow, TrialResult};
use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use super::plan::RunPlan;
use super::write::RunWriter;
use super::Progress;

/// A trial's stack: the main thread's usual 8 MiB rather than a spawned thread's 2 MiB.
pub(super) const UNIT_STACK: usize = 8 << 20;

/// Runs every unit not yet finished. Once `stop` is set (a user's interrupt), no new unit
/// starts; those running finish and are written, and the run ends as [`Error::Interrupted`].
pub(super) fn run_units(
    plans: &[RunPlan],
    writers: &mut [RunWriter],
    progress: &mut dyn FnMut(Progress),
    stop: &AtomicBool,
) -> Result<()> {
    progress(Progress::Started {
        trials: plans.iter().map(|p| p.held.len() as u32).sum(),
    });
    for w in writers.iter_mut() {
        for t in std::mem::take(&mut w.results) {
            w.write(&t)?;
            progress(Progress::TrialDone { trial: &t });
            w.results.push(t);
        }
    }
    let mut order: Vec<usize> = (0..plans.len()).collect();
    order.sort_by_key(|&i| std::cmp::Reverse(plans[i].scene.spec.objects.count));
    let units: Vec<(usize, u32)> = order
        .iter()
        .flat_map(|&i| plans[i].held[writers[i].results.len()..].iter().map(move |&t| (i, t)))
        .collect();

    // Units run on threads of their own, not on the rayon pool: a rayon worker waiting in a
    // trial's parallel loop (the CPU renderer's rows, the detector's) would otherwise pick up a
    // whole other trial and run it on top, holding both piles and defeating largest-first.
    let threads = rayon::current_num_threads().clamp(1, units.len().max(1));
    let next = AtomicUsize::new(0);
    let cancel = AtomicBool::new(false);
    let (tx, rx) = std::sync::mpsc::channel::<Event>();
    let mut failure: Option<Error> = None;
    std::thread::scope(|s| -> Result<()> {
        for _ in 0..threads {
            let (tx, next, cancel, units) = (tx.clone(), &next, &cancel, &units);
            std::thread::Builder::new()
                .stack_size(UNIT_STACK)
                .spawn_scoped(s, move || {
                    while let Some(&(run, trial)) = units.get(next.fetch_add(1, Ordering::Relaxed)) {
                        if cancel.load(Ordering::Relaxed) || stop.load(Ordering::Relaxed) {
                            break;
                        }
                        // A panic in the unit (the physics engine, a policy, ONNX Runtime) ends
                        // this unit, not the process: the trials before it are still written.
                        let result = crate::guard::catch(|| {
                            plans[run].trial(trial, &mut |row| {
                                let _ = tx.send(Event::Attempt(run, Box::new(row.clone())));
                            })
                        })
                        .unwrap_or_else(|p| Err(plans[run].panicked(trial, p)));
                        if result.is_err() {
                            cancel.store(true, Ordering::Relaxed);
                        }
                        let _ = tx.send(Event::Done(run, trial, result));
                    }
                })
                .map_err(|e| Error::Internal(format!("starting a trial thread: {e}")))?;
        }
        drop(tx);
        let mut finished: Vec<BTreeMap<u32, TrialResult>> = plans.iter().map(|_| BTreeMap::new()).collect();
        for event in rx {
            let outcome = match event {
                Event::Attempt(run, row) => {
                    progress(Progress::Attempt {
                        row: &row,
                        trials: plans[run].req.trials,
                    });
                    Ok(())
                }
                // After a failure the units still running finish, and their trials are kept (a
                // resumed run starts from them); nothing new starts.
                Event::Done(run, trial, result) => result.and_then(|r| {
                    finished[run].insert(trial, r);
                    let w = &mut writers[run];
                    let held = &plans[run].held;
                    while let Some(next) = held.get(w.results.len()).and_then(|t| finished[run].remove(t)) {
                        w.write(&next)?;
                        progress(Progress::TrialDone { trial: &next });
                        w.results.push(next);
                    }
                    Ok(())
                }),
            };
            if let Err(e) = outcome {
                cancel.store(true, Ordering::Relaxed);
                failure.get_or_insert(e);
            }
        }
        Ok(())
    })?;
    let unfinished = writers.iter().zip(plans).any(|(w, p)| w.results.len() < p.held.len());
    match failure {
        Some(e) => Err(e),
        None if unfinished && stop.load(Ordering::Relaxed) => Err(Error::Interrupted),
        None => Ok(()),
    }
}

pub(super) enum Event {
    Attempt(usize, Box<AttemptRow>),
    Done(usize, u32, Result<TrialResult>),
}
