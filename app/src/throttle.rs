//! Sign-in throttling (server only): password guessing is slowed per account and per network
//! address with token buckets from the `governor` crate. Each attempt takes a token from both
//! buckets before its password is checked; an empty bucket answers 429 with `Retry-After`, and
//! the bucket refills with time, so the right password works again once the pause is over.

use std::net::IpAddr;
use std::num::NonZeroU32;
use std::sync::Arc;
use std::time::Duration;

use governor::clock::{Clock, DefaultClock};
use governor::{DefaultKeyedRateLimiter, Quota, RateLimiter};

/// Attempts an account may have at once, and the pause after which it gets one more.
pub const ACCOUNT_BURST: u32 = 5;
pub const ACCOUNT_REFILL: Duration = Duration::from_secs(12);
/// Attempts one address may have at once (several people behind one router), and its refill.
pub const ADDRESS_BURST: u32 = 100;
pub const ADDRESS_REFILL: Duration = Duration::from_secs(1);

/// The two buckets, shared by every request (cloned cheaply).
#[derive(Clone)]
pub struct SignInThrottle {
    accounts: Arc<DefaultKeyedRateLimiter<String>>,
    addresses: Arc<DefaultKeyedRateLimiter<Option<IpAddr>>>,
}

impl Default for SignInThrottle {
    fn default() -> Self {
        SignInThrottle::new(ACCOUNT_BURST, ACCOUNT_REFILL, ADDRESS_BURST, ADDRESS_REFILL)
    }
}

fn quota(burst: u32, refill: Duration) -> Quota {
    let burst = NonZeroU32::new(burst.max(1)).expect("at least one");
    Quota::with_period(refill.max(Duration::from_millis(1)))
        .expect("a positive period")
        .allow_burst(burst)
}

impl SignInThrottle {
    pub fn new(
        account_burst: u32,
        account_refill: Duration,
        address_burst: u32,
        address_refill: Duration,
    ) -> SignInThrottle {
        SignInThrottle {
            accounts: Arc::new(RateLimiter::keyed(quota(account_burst, account_refill))),
            addresses: Arc::new(RateLimiter::keyed(quota(address_burst, address_refill))),
        }
    }

    /// Takes one attempt for `name` from `address` (None when the server does not know it, as
    /// in tests without a socket); `Err(seconds)` is how long to wait before the next one.
    pub fn attempt(&self, name: &str, address: Option<IpAddr>) -> Result<(), u64> {
        let clock = DefaultClock::default();
        let wait = |not_until: governor::NotUntil<_>| {
            not_until.wait_time_from(clock.now()).as_secs_f64().ceil().max(1.0) as u64
        };
        self.addresses.check_key(&address).map_err(wait)?;
        // Names are compared as sign-in compares them (trimmed), folded so that case games
        // do not give an attacker fresh buckets.
        self.accounts.check_key(&name.trim().to_lowercase()).map_err(wait)?;
        self.accounts.retain_recent();
        self.addresses.retain_recent();
        Ok(())
    }
}
