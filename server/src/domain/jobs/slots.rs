//! Upload slots per client: how many of the server's `--max-concurrent-uploads` one client (by
//! its IP address) may hold at once, so that one careless pipeline cannot take them all.

use std::collections::HashMap;
use std::net::IpAddr;
use std::sync::{Arc, Mutex};

/// The uploads each client holds, at most `max` each.
#[derive(Debug)]
pub struct ClientSlots {
    max: usize,
    held: Mutex<HashMap<IpAddr, usize>>,
}

/// One upload slot of one client, given back when dropped.
#[derive(Debug)]
pub struct ClientSlot {
    slots: Arc<ClientSlots>,
    client: IpAddr,
}

impl ClientSlots {
    /// At most `max` uploads per client.
    pub fn new(max: usize) -> Arc<ClientSlots> {
        Arc::new(ClientSlots {
            max,
            held: Mutex::new(HashMap::new()),
        })
    }

    /// The most one client may hold.
    pub fn max(&self) -> usize {
        self.max
    }

    /// A slot for `client`, or `None` when it already holds `max`.
    pub fn try_take(self: &Arc<Self>, client: IpAddr) -> Option<ClientSlot> {
        // A poisoned map still counts right: every change is one whole insert or remove.
        let mut held = self.held.lock().unwrap_or_else(|p| p.into_inner());
        let n = held.entry(client).or_insert(0);
        if *n >= self.max {
            return None;
        }
        *n += 1;
        Some(ClientSlot {
            slots: self.clone(),
            client,
        })
    }
}

impl Drop for ClientSlot {
    fn drop(&mut self) {
        let mut held = self.slots.held.lock().unwrap_or_else(|p| p.into_inner());
        if let Some(n) = held.get_mut(&self.client) {
            *n -= 1;
            if *n == 0 {
                held.remove(&self.client);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_client_holds_at_most_its_share_and_gives_it_back() {
        let slots = ClientSlots::new(2);
        let (a, b): (IpAddr, IpAddr) = ("10.0.0.1".parse().unwrap(), "10.0.0.2".parse().unwrap());
        let a1 = slots.try_take(a).expect("first");
        let a2 = slots.try_take(a).expect("second");
        assert!(slots.try_take(a).is_none(), "a third for the same client");
        let b1 = slots.try_take(b).expect("another client is not held back");
        drop(a1);
        let _a3 = slots.try_take(a).expect("given back");
        assert!(slots.try_take(a).is_none(), "two held again");
        drop((a2, b1));
        assert_eq!(
            slots.held.lock().expect("lock").get(&b),
            None,
            "b's entry gone"
        );
    }
}
