//! `LISTEN` on a connection of its own: other replicas' notifications become [`Event`]s.

use crate::error::describe;
use crate::record::Event;
use std::time::Duration;
use tokio::sync::mpsc;
use tokio_postgres::{AsyncMessage, NoTls};

/// The notification channel.
pub(super) const CHANNEL: &str = "uplift_jobs";

/// Starts listening on connections made from `config`; reconnects with backoff (after each
/// reconnection it reports [`Event::Queued`], since notifications sent meanwhile are lost).
/// Stops when the receiver is dropped.
pub(super) fn spawn(config: tokio_postgres::Config) -> mpsc::UnboundedReceiver<Event> {
    let (tx, rx) = mpsc::unbounded_channel();
    tokio::spawn(async move {
        let mut pause = Duration::from_millis(100);
        let mut first = true;
        while !tx.is_closed() {
            match listen_once(&config, &tx, &mut first).await {
                Ok(()) => {
                    tracing::warn!("job database: notification connection closed; reconnecting");
                    pause = Duration::from_millis(100);
                }
                Err(e) => {
                    tracing::warn!(error = %describe(&e), retry_in_ms = pause.as_millis() as u64,
                        "job database: cannot listen for notifications");
                    pause = (pause * 2).min(Duration::from_secs(5));
                }
            }
            tokio::time::sleep(pause).await;
        }
    });
    rx
}

/// One notification connection, until it closes.
async fn listen_once(
    config: &tokio_postgres::Config,
    tx: &mpsc::UnboundedSender<Event>,
    first: &mut bool,
) -> Result<(), tokio_postgres::Error> {
    let (client, mut connection) = config.connect(NoTls).await?;
    let forward = tx.clone();
    let driver = tokio::spawn(async move {
        while let Some(msg) = std::future::poll_fn(|cx| connection.poll_message(cx)).await {
            match msg {
                Ok(AsyncMessage::Notification(n)) => {
                    let event = match n.payload().strip_prefix("cancel ") {
                        Some(id) => Event::Cancelled(id.to_string()),
                        None => Event::Queued,
                    };
                    if forward.send(event).is_err() {
                        return Ok(());
                    }
                }
                Ok(_) => {}
                Err(e) => return Err(e),
            }
        }
        Ok(())
    });
    client.batch_execute(&format!("LISTEN {CHANNEL}")).await?;
    if !*first {
        // Whatever was queued while this connection was down.
        let _ = tx.send(Event::Queued);
    }
    *first = false;
    match driver.await {
        Ok(r) => r,
        Err(_) => Ok(()),
    }
}
