//! Every QoS value of the stack (module docs, *QoS*) and the two functions through which every
//! process opens or creates a service with them, so creators and openers always agree.

use std::fmt::Debug;

use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::{event, publish_subscribe};

use super::error::{iox, IpcError};
use super::services::{service_name, RunId, Svc, Topic};

/// Every QoS value of one topic's pair of services. See the module docs for the reasoning.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Qos {
    /// Samples a publisher keeps for subscribers that connect later.
    pub history_size: usize,
    /// Samples a subscriber can queue.
    pub subscriber_max_buffer_size: usize,
    /// Samples a subscriber can hold at once (we copy out at once: small).
    pub subscriber_max_borrowed_samples: usize,
    /// Overwrite the oldest sample of a full subscriber instead of blocking or failing.
    pub enable_safe_overflow: bool,
    /// Samples a publisher can loan at once.
    pub publisher_max_loaned_samples: usize,
    /// Publishers of the pub-sub service.
    pub max_publishers: usize,
    /// Subscribers of the pub-sub service.
    pub max_subscribers: usize,
    /// Nodes that can open the pub-sub service and the event service.
    pub max_nodes: usize,
    /// Listeners of the event service.
    pub max_listeners: usize,
    /// Notifiers of the event service.
    pub max_notifiers: usize,
}

/// The QoS of `topic`: the only place any QoS value is set, used by creators and openers alike.
pub const fn qos(topic: Topic) -> Qos {
    let base = Qos {
        history_size: 0,
        subscriber_max_buffer_size: 1024,
        subscriber_max_borrowed_samples: 4,
        enable_safe_overflow: true,
        publisher_max_loaned_samples: 2,
        max_publishers: 2,
        max_subscribers: 8,
        max_nodes: 16,
        max_listeners: 8,
        max_notifiers: 8,
    };
    match topic {
        Topic::State => base,
        // A restarted controller's publisher may overlap its dead predecessor's stale one.
        Topic::Torque => Qos {
            max_publishers: 4,
            ..base
        },
        Topic::Gains => Qos {
            history_size: 1,
            subscriber_max_buffer_size: 256,
            ..base
        },
        Topic::Events => Qos {
            history_size: 8,
            subscriber_max_buffer_size: 256,
            max_publishers: 8,
            ..base
        },
    }
}

/// Opens or creates the pub-sub service of `topic` with [`qos`].
pub fn open_pubsub<T>(
    node: &Node<Svc>,
    run: &RunId,
    topic: Topic,
) -> Result<publish_subscribe::PortFactory<Svc, T, ()>, IpcError>
where
    T: ZeroCopySend + Debug + 'static,
{
    let q = qos(topic);
    let name = service_name(run, topic);
    let service_name: ServiceName = name.as_str().try_into().map_err(iox("service name"))?;
    node.service_builder(&service_name)
        .publish_subscribe::<T>()
        .history_size(q.history_size)
        .subscriber_max_buffer_size(q.subscriber_max_buffer_size)
        .subscriber_max_borrowed_samples(q.subscriber_max_borrowed_samples)
        .enable_safe_overflow(q.enable_safe_overflow)
        .max_publishers(q.max_publishers)
        .max_subscribers(q.max_subscribers)
        .max_nodes(q.max_nodes)
        .open_or_create()
        .map_err(iox(format!("open or create pub-sub service {name}")))
}

/// Opens or creates the event service of `topic` with [`qos`].
pub fn open_event(
    node: &Node<Svc>,
    run: &RunId,
    topic: Topic,
) -> Result<event::PortFactory<Svc>, IpcError> {
    let q = qos(topic);
    let name = service_name(run, topic);
    let service_name: ServiceName = name.as_str().try_into().map_err(iox("service name"))?;
    node.service_builder(&service_name)
        .event()
        .max_listeners(q.max_listeners)
        .max_notifiers(q.max_notifiers)
        .max_nodes(q.max_nodes)
        .open_or_create()
        .map_err(iox(format!("open or create event service {name}")))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn qos_is_consistent() {
        for t in Topic::ALL {
            let q = qos(t);
            // Must hold for a non-overflowing service, keep it true anyway.
            assert!(q.subscriber_max_buffer_size >= q.history_size);
            assert!(
                q.enable_safe_overflow,
                "the plant must never block on a reader"
            );
        }
        assert!(qos(Topic::State).subscriber_max_buffer_size >= 256);
        assert!(qos(Topic::Torque).subscriber_max_buffer_size >= 256);
        assert_eq!(qos(Topic::State).history_size, 0);
        assert_eq!(qos(Topic::Gains).history_size, 1);
    }
}
