//! `LISTEN` on a connection of its own: other replicas' notifications become [`Event`]s.

use super::CHANNEL;
use crate::domain::jobs::store::Event;
use tokio::sync::mpsc;
use tokio_postgres::{AsyncMessage, NoTls};

/// One notification connection, until it closes.
pub(super) async fn listen_once(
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
