//! The server's memory budget: every upload being read, every scene being prepared and every
//! accepted job holds a reservation of its estimated bytes until it is done with them, and a
//! reservation the budget cannot cover is refused at once (429 with `Retry-After`), never
//! waited for, so that no burst of requests can take the process past the budget.

use std::sync::{Arc, Mutex};

use super::problem::ApiError;

/// Bytes in use and the limit.
#[derive(Debug)]
pub struct Budget {
    limit: u64,
    used: Mutex<u64>,
}

/// Bytes held against a [`Budget`]; released when dropped.
#[derive(Debug)]
pub struct Reservation {
    budget: Arc<Budget>,
    bytes: u64,
}

impl Budget {
    pub fn new(limit: u64) -> Arc<Budget> {
        Arc::new(Budget {
            limit,
            used: Mutex::new(0),
        })
    }

    pub fn limit(&self) -> u64 {
        self.limit
    }

    /// Bytes reserved now.
    pub fn used(&self) -> u64 {
        *self.used.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// A reservation of nothing yet, to [`resize`](Reservation::resize) as a request grows.
    pub fn empty(self: &Arc<Self>) -> Reservation {
        Reservation {
            budget: self.clone(),
            bytes: 0,
        }
    }

    /// Reserves `bytes`, or `None` if they do not fit beside what is reserved already.
    #[cfg(test)]
    pub fn reserve(self: &Arc<Self>, bytes: u64) -> Option<Reservation> {
        let mut r = self.empty();
        r.resize(bytes).then_some(r)
    }
}

impl Reservation {
    pub fn bytes(&self) -> u64 {
        self.bytes
    }

    /// Changes the reservation to `bytes`: shrinking always succeeds; growing fails (and
    /// leaves it as it was) when the budget cannot cover the difference.
    pub fn resize(&mut self, bytes: u64) -> bool {
        let mut used = self.budget.used.lock().unwrap_or_else(|p| p.into_inner());
        let others = *used - self.bytes;
        match others
            .checked_add(bytes)
            .filter(|&u| u <= self.budget.limit)
        {
            Some(after) if bytes > self.bytes => *used = after,
            _ if bytes <= self.bytes => *used = others + bytes,
            _ => return false,
        }
        self.bytes = bytes;
        true
    }
}

impl Reservation {
    /// [`resize`](Self::resize), or the `429` that says the budget cannot hold `bytes` of
    /// `what` now.
    pub fn hold(&mut self, bytes: u64, what: &str, retry_after: u64) -> Result<(), ApiError> {
        if self.resize(bytes) {
            return Ok(());
        }
        Err(ApiError::Busy {
            what: format!(
                "the server's memory budget cannot hold {what} now ({bytes} bytes, {} of {} in \
                 use)",
                self.budget.used(),
                self.budget.limit()
            ),
            retry_after,
        })
    }
}

impl Drop for Reservation {
    fn drop(&mut self) {
        let mut used = self.budget.used.lock().unwrap_or_else(|p| p.into_inner());
        *used -= self.bytes;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reservations_fit_the_limit_and_are_returned_on_drop() {
        let b = Budget::new(100);
        let mut r = b.reserve(60).unwrap();
        assert!(b.reserve(50).is_none());
        let s = b.reserve(40).unwrap();
        assert!(!r.resize(61));
        assert_eq!((r.bytes(), b.used()), (60, 100));
        assert!(r.resize(10));
        assert!(r.resize(60));
        drop(s);
        assert!(r.resize(100));
        assert!(b.reserve(1).is_none());
        drop(r);
        assert_eq!(b.used(), 0);
        assert!(b.reserve(u64::MAX).is_none());
    }
}
