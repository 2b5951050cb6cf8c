//! What the server's sessions may take, all together: a number of sessions and one memory
//! budget (bytes of host and device memory: on a CPU Vulkan device they are the same memory).
//! Every session reserves what it will allocate before allocating it: its cache when it opens,
//! its scheduler's buffers when it gets a rig. A reservation is held by what it pays for and
//! returned when that is dropped, so a closed session gives its share back at once.
//!
//! A rig gets what it wants when that fits, else less (lights past the grant are re-rendered
//! into scratch buffers when summed: slower, the same bits), and is refused only when not even
//! its fixed buffers fit. Refusals are BUSY with the figures, so a client can say why.
use std::sync::{Arc, Mutex};

use super::error::{Result, ServiceError};

/// A number of bytes as a person reads it.
pub fn bytes(n: u64) -> String {
    const MIB: f64 = (1u64 << 20) as f64;
    let mib = n as f64 / MIB;
    if mib >= 1024.0 {
        format!("{:.1} GiB", mib / 1024.0)
    } else {
        format!("{mib:.1} MiB")
    }
}

#[derive(Debug)]
struct State {
    sessions: usize,
    used: u64,
}

#[derive(Debug)]
pub struct Budget {
    max_sessions: usize,
    memory: u64,
    state: Mutex<State>,
}

/// Memory (and for a session, a session slot) held until dropped.
#[derive(Debug)]
pub struct Reservation {
    budget: Arc<Budget>,
    bytes: u64,
    session: bool,
}

impl Reservation {
    pub fn bytes(&self) -> u64 {
        self.bytes
    }
}

impl Drop for Reservation {
    fn drop(&mut self) {
        let mut s = self.budget.lock();
        s.used -= self.bytes;
        if self.session {
            s.sessions -= 1;
        }
    }
}

impl Budget {
    pub fn new(max_sessions: usize, memory: u64) -> Arc<Budget> {
        Arc::new(Budget { max_sessions, memory, state: Mutex::new(State { sessions: 0, used: 0 }) })
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, State> {
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }

    pub fn memory(&self) -> u64 {
        self.memory
    }

    /// (sessions open, bytes reserved) now.
    pub fn usage(&self) -> (usize, u64) {
        let s = self.lock();
        (s.sessions, s.used)
    }

    /// A session slot and the `bytes` its cache takes (`what` names it in a refusal).
    pub fn open_session(self: &Arc<Self>, bytes: u64, what: &str) -> Result<Reservation> {
        let mut s = self.lock();
        if s.sessions >= self.max_sessions {
            return Err(ServiceError::busy(format!(
                "the server has {} sessions open, its limit (--max-sessions {}); try again when one closes",
                s.sessions, self.max_sessions
            )));
        }
        self.check(&s, bytes, what)?;
        s.sessions += 1;
        s.used += bytes;
        Ok(Reservation { budget: self.clone(), bytes, session: true })
    }

    /// Exactly `bytes` (shared shadow geometry), or BUSY.
    pub fn open_bytes(self: &Arc<Self>, bytes: u64, what: &str) -> Result<Reservation> {
        self.reserve(bytes, bytes, what)
    }

    /// Between `min` and `want` bytes (as much of `want` as is free), or BUSY when not even
    /// `min` is free.
    pub fn reserve(self: &Arc<Self>, min: u64, want: u64, what: &str) -> Result<Reservation> {
        let mut s = self.lock();
        self.check(&s, min, what)?;
        let bytes = want.max(min).min(self.memory - s.used);
        s.used += bytes;
        Ok(Reservation { budget: self.clone(), bytes, session: false })
    }

    fn check(&self, s: &State, need: u64, what: &str) -> Result<()> {
        let free = self.memory.saturating_sub(s.used);
        if need > free {
            return Err(ServiceError::busy(format!(
                "{what} needs {} of memory; {} of the server's budget of {} are free ({} sessions hold the rest; --memory-budget-mb)",
                bytes(need),
                bytes(free),
                bytes(self.memory),
                s.sessions
            )));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reservations_come_back_when_dropped() {
        let b = Budget::new(2, 1000);
        let a = b.open_session(300, "cache a").unwrap();
        let r = b.reserve(100, 500, "rig").unwrap();
        assert_eq!((r.bytes(), b.usage()), (500, (1, 800)));
        // Less than wanted, at least the minimum.
        let r2 = b.reserve(100, 900, "rig 2").unwrap();
        assert_eq!(r2.bytes(), 200);
        let e = b.reserve(1, 1, "rig 3").unwrap_err();
        assert_eq!(e.code, relit_proto::pb::ErrorCode::Busy);
        assert!(e.message.contains("rig 3 needs") && e.message.contains("are free"), "{}", e.message);
        drop((r, r2));
        let _c = b.open_session(100, "cache c").unwrap();
        let e = b.open_session(1, "cache d").unwrap_err();
        assert!(e.message.contains("--max-sessions 2"), "{}", e.message);
        drop(a);
        assert_eq!(b.usage(), (1, 100));
    }

    #[test]
    fn sizes_read_well() {
        assert_eq!(bytes(3 << 29), "1.5 GiB");
        assert_eq!(bytes(5 << 20), "5.0 MiB");
    }
}
