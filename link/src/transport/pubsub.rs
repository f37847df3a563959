//! Opening a publish/subscribe service with the settings both ends must share, and, when an
//! existing service refuses them, an error that names what differs.

use iceoryx2::prelude::{MessagingPattern, ServiceName};
use iceoryx2::service::Service as _;
use iceoryx2::service::builder::publish_subscribe::{
    PublishSubscribeOpenError, PublishSubscribeOpenOrCreateError,
};
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;
use iceoryx2::service::static_config::message_type_details::{TypeDetail, TypeVariant};

use super::error::LinkError;
use super::middleware::{MAX_DEPTH, MAX_NODES, MAX_PUBLISHERS, MAX_SUBSCRIBERS, Payload, Svc};
use super::node::Link;
use super::options::{LinkOptions, Overflow};

impl Link {
    pub(super) fn open_pubsub<T: Payload>(
        &self,
        service: &str,
        options: LinkOptions,
        op: &'static str,
    ) -> Result<PubSubFactory<Svc, T, ()>, LinkError> {
        if !(1..=MAX_DEPTH).contains(&options.depth) {
            return Err(LinkError::InvalidOptions {
                service: service.to_owned(),
                reason: format!("depth {} is not in 1..={MAX_DEPTH}", options.depth),
            });
        }
        let name = Self::service_name(service, op)?;
        self.node
            .service_builder(&name)
            .publish_subscribe::<T>()
            .enable_safe_overflow(options.overflow == Overflow::Overwrite)
            .subscriber_max_buffer_size(options.depth)
            .history_size(options.history_size())
            .subscriber_max_borrowed_samples(1)
            .max_publishers(MAX_PUBLISHERS)
            .max_subscribers(MAX_SUBSCRIBERS)
            .max_nodes(MAX_NODES)
            .open_or_create()
            .map_err(|e| self.pubsub_open_error::<T>(service, &name, op, e))
    }

    fn pubsub_open_error<T: Payload>(
        &self,
        service: &str,
        name: &ServiceName,
        op: &'static str,
        error: PublishSubscribeOpenOrCreateError,
    ) -> LinkError {
        use PublishSubscribeOpenError as E;
        let settings = |what: &str| LinkError::IncompatibleSettings {
            service: service.to_owned(),
            op,
            detail: format!("{what}; existing service: {}", self.describe_pubsub(name)),
        };
        match error {
            PublishSubscribeOpenOrCreateError::PublishSubscribeOpenError(open) => match open {
                E::IncompatibleTypes => LinkError::IncompatiblePayload {
                    service: service.to_owned(),
                    op,
                    expected: describe_type(&TypeDetail::new::<T>(TypeVariant::FixedSize)),
                    offered: self.describe_pubsub_payload(name),
                },
                E::IncompatibleOverflowBehavior => {
                    settings("overflow mode (Block/Overwrite) differs")
                }
                E::DoesNotSupportRequestedMinBufferSize => {
                    settings("this side wants a larger depth (buffer)")
                }
                E::DoesNotSupportRequestedMinHistorySize => {
                    settings("this side wants a larger depth (history)")
                }
                E::DoesNotSupportRequestedMinSubscriberBorrowedSamples => {
                    settings("this side wants more borrowed samples")
                }
                E::DoesNotSupportRequestedAmountOfPublishers => {
                    settings("this side wants more publishers")
                }
                E::DoesNotSupportRequestedAmountOfSubscribers => {
                    settings("this side wants more subscribers")
                }
                E::DoesNotSupportRequestedAmountOfNodes => settings("this side wants more nodes"),
                E::VersionMismatch => LinkError::Open {
                    service: service.to_owned(),
                    op,
                    reason: "the service was created by a different iceoryx2 version".to_owned(),
                },
                other => LinkError::Open {
                    service: service.to_owned(),
                    op,
                    reason: other.to_string(),
                },
            },
            other => LinkError::Open {
                service: service.to_owned(),
                op,
                reason: other.to_string(),
            },
        }
    }

    /// Static config of an existing publish/subscribe service, for error messages.
    fn pubsub_details(
        &self,
        name: &ServiceName,
    ) -> Option<iceoryx2::service::static_config::publish_subscribe::StaticConfig> {
        let details = Svc::details(name, self.node.config(), MessagingPattern::PublishSubscribe)
            .ok()
            .flatten()?;
        match details.static_details.messaging_pattern() {
            iceoryx2::service::static_config::messaging_pattern::MessagingPattern::PublishSubscribe(
                config,
            ) => Some(*config),
            _ => None,
        }
    }

    fn describe_pubsub_payload(&self, name: &ServiceName) -> String {
        self.pubsub_details(name).map_or_else(
            || "unknown".to_owned(),
            |c| describe_type(&c.message_type_details().payload),
        )
    }

    fn describe_pubsub(&self, name: &ServiceName) -> String {
        self.pubsub_details(name).map_or_else(
            || "unknown".to_owned(),
            |c| {
                format!(
                    "overflow {}, depth {}, history {}, max publishers {}, max subscribers {}, \
                     max nodes {}",
                    if c.has_safe_overflow() {
                        "Overwrite"
                    } else {
                        "Block"
                    },
                    c.subscriber_max_buffer_size(),
                    c.history_size(),
                    c.max_publishers(),
                    c.max_subscribers(),
                    c.max_nodes()
                )
            },
        )
    }
}

fn describe_type(t: &TypeDetail) -> String {
    format!(
        "type '{}', {} bytes, alignment {}",
        t.type_name(),
        t.size(),
        t.alignment()
    )
}
