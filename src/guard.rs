//! Panics turned into values, where code we do not own may panic.
//!
//! Third-party geometry (parry's VHACD and convex hulls), the physics engine and ONNX Runtime
//! can panic on input they were not written for. The harness runs those calls through
//! [`catch`], which returns the panic as a [`Panic`] (its message and where it happened) instead
//! of unwinding further, so the caller can fall back or record the failure. While a call runs
//! under [`catch`], the panic hook stays quiet: the user sees the one line the caller prints,
//! not a backtrace. Panics outside [`catch`] are reported by the previous hook as usual.

use std::cell::{Cell, RefCell};
use std::panic::{AssertUnwindSafe, PanicHookInfo};
use std::sync::atomic::{AtomicU32, Ordering};
use std::sync::{Mutex, Once};

/// A caught panic.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Panic {
    /// The panic's message, on one line.
    pub message: String,
    /// `file:line` of the panic, when the hook saw it.
    pub location: Option<String>,
}

impl std::fmt::Display for Panic {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match &self.location {
            Some(at) => write!(f, "{} (at {at})", self.message),
            None => f.write_str(&self.message),
        }
    }
}

thread_local! {
    /// How many [`catch`] calls are running on this thread (they nest).
    static QUIET: Cell<u32> = const { Cell::new(0) };
    /// Where the hook saw the last quiet panic of this thread.
    static LOCATION: RefCell<Option<String>> = const { RefCell::new(None) };
}

/// How many [`catch`] calls are running in the process. A panic on a helper thread (a rayon
/// worker of the code under `catch`) travels back to the caller, which reports it: it is quiet
/// too, and its location is kept here for the caller.
static QUIET_ANYWHERE: AtomicU32 = AtomicU32::new(0);
static LAST_LOCATION: Mutex<Option<String>> = Mutex::new(None);

static HOOK: Once = Once::new();

/// Wraps the process's panic hook once: quiet inside [`catch`], the previous hook elsewhere.
fn install_hook() {
    HOOK.call_once(|| {
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info: &PanicHookInfo| {
            let quiet = QUIET.with(Cell::get) > 0 || QUIET_ANYWHERE.load(Ordering::SeqCst) > 0;
            if quiet {
                let at = info.location().map(|l| format!("{}:{}", l.file(), l.line()));
                if let Ok(mut last) = LAST_LOCATION.lock() {
                    last.clone_from(&at);
                }
                LOCATION.with(|l| *l.borrow_mut() = at);
            }
            if !quiet {
                previous(info);
            }
        }));
    });
}

/// Runs `f`, returning its panic as an error instead of unwinding through the caller.
///
/// ```
/// let caught = pmsgp::guard::catch(|| -> u32 { panic!("bad input") }).unwrap_err();
/// assert_eq!(caught.message, "bad input");
/// assert_eq!(pmsgp::guard::catch(|| 7), Ok(7));
/// ```
pub fn catch<T>(f: impl FnOnce() -> T) -> Result<T, Panic> {
    install_hook();
    QUIET.with(|q| q.set(q.get() + 1));
    QUIET_ANYWHERE.fetch_add(1, Ordering::SeqCst);
    // Whatever `f` touched is dropped or discarded by the caller on failure: no state it may
    // have left half-updated is looked at again.
    let result = std::panic::catch_unwind(AssertUnwindSafe(f));
    QUIET_ANYWHERE.fetch_sub(1, Ordering::SeqCst);
    QUIET.with(|q| q.set(q.get() - 1));
    result.map_err(|payload| {
        let message = payload
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| payload.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "a panic without a message".into());
        let here = LOCATION.with(|l| l.borrow_mut().take());
        let elsewhere = || LAST_LOCATION.lock().ok().and_then(|l| l.clone());
        Panic {
            message: message.split_whitespace().collect::<Vec<_>>().join(" "),
            location: here.or_else(elsewhere),
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_caught_panic_keeps_its_message_and_location() {
        let p = catch(|| -> () { panic!("two\nlines {}", 2) }).unwrap_err();
        assert_eq!(p.message, "two lines 2");
        assert!(p.location.as_deref().is_some_and(|l| l.contains("guard.rs")), "{p:?}");
    }

    #[test]
    fn a_panic_on_a_worker_thread_comes_back_with_its_message() {
        let p = catch(|| {
            rayon::scope(|s| {
                s.spawn(|_| panic!("in a worker"));
            })
        })
        .unwrap_err();
        assert_eq!(p.message, "in a worker");
        assert!(p.location.as_deref().is_some_and(|l| l.contains("guard.rs")), "{p:?}");
    }

    #[test]
    fn catches_nest_and_leave_the_thread_as_it_was() {
        let inner = catch(|| catch(|| -> u8 { panic!("inner") }).unwrap_err().message).unwrap();
        assert_eq!(inner, "inner");
        assert_eq!(QUIET.with(Cell::get), 0);
        let outer = catch(|| {
            let _ = catch(|| 1);
            panic!("outer")
        });
        assert_eq!(outer.unwrap_err().message, "outer");
        assert_eq!(QUIET.with(Cell::get), 0);
    }
}
