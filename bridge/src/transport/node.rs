//! The node of one process in one run: [`Node`] (named `rcdpr/<run>/<role>`), which opens
//! the run's typed ports and [`Waiter`]s, whether it takes over SIGINT/SIGTERM
//! ([`Signals`]), and what it finds out about a peer role's node ([`PeerState`]).

use iceoryx2::config::Config;
use iceoryx2::node::{NodeState, NodeView};
use iceoryx2::prelude::{
    BackpressureStrategy, CallbackProgression, LogLevel, NodeBuilder, NodeName, ServiceName, SignalHandlingMode, ipc,
};

use super::pubsub::{Publisher, Subscriber};
use super::waiter::Waiter;
use crate::error::BridgeError;
use crate::termination;
use rcdpr_wire::samples::Role;
use rcdpr_wire::services::{Delivery, Qos, RunId, Topic, names};
use rcdpr_wire::wire::Message;

/// Whether the node takes over SIGINT/SIGTERM (see the [module docs](crate::transport)).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Signals {
    /// Catch SIGINT/SIGTERM and report them ([`Node::termination_requested`]).
    #[default]
    Handle,
    /// Leave the default signal dispositions alone (the signal kills the process).
    Default,
}

/// Sets iceoryx2's log level to `Error` unless the environment variable `IOX2_LOG_LEVEL`
/// says otherwise. [`Node::new`] calls it; errors reach the caller as [`BridgeError`]s.
pub fn quiet_iceoryx2_logs() {
    iceoryx2::prelude::set_log_level_from_env_or(LogLevel::Error);
}

/// One process's iceoryx2 node in one run, named `rcdpr/<run>/<role>`.
///
/// It uses iceoryx2's built-in default configuration (no config file is searched, so no
/// "No config file was loaded" warning); isolation between runs comes from the service
/// names, see [`crate::services`].
#[derive(Debug)]
pub struct Node {
    inner: iceoryx2::node::Node<ipc::Service>,
    run: RunId,
    role: Role,
    delivery: Delivery,
    signals: Signals,
}

/// What [`Node::peer`] found about a role's node.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PeerState {
    /// A node of that role exists and its process is alive.
    Alive {
        /// Its process id.
        pid: u32,
    },
    /// A node of that role exists but its process is gone (crashed, killed, or exited
    /// without being reaped: the launcher must `wait()` on its children).
    Dead,
    /// No node of that role in this run.
    Absent,
}

impl Node {
    /// Creates the node of `role` in `run`, with [`Signals::Handle`].
    pub fn new(run: &RunId, role: Role, delivery: Delivery) -> Result<Node, BridgeError> {
        Node::with_signals(run, role, delivery, Signals::Handle)
    }

    /// As [`Node::new`], choosing the signal handling.
    pub fn with_signals(run: &RunId, role: Role, delivery: Delivery, signals: Signals) -> Result<Node, BridgeError> {
        quiet_iceoryx2_logs();
        let name = names::node(run, role);
        let node_name = NodeName::new(&name).map_err(|e| BridgeError::ipc("node name", &name, e))?;
        let mode = match signals {
            Signals::Handle => SignalHandlingMode::HandleTerminationRequests,
            Signals::Default => SignalHandlingMode::Disabled,
        };
        let inner = NodeBuilder::new()
            .name(&node_name)
            .config(&Config::default())
            .signal_handling_mode(mode)
            .create::<ipc::Service>()
            .map_err(|e| BridgeError::ipc("create node", &name, e))?;
        if signals == Signals::Handle {
            // Installs iceoryx2's handler now rather than at the first wait.
            termination::install_handler();
        }
        Ok(Node { inner, run: run.clone(), role, delivery, signals })
    }

    /// The run.
    pub fn run(&self) -> &RunId {
        &self.run
    }
    /// This process's role.
    pub fn role(&self) -> Role {
        self.role
    }
    /// The delivery rule of the run's data services.
    pub fn delivery(&self) -> Delivery {
        self.delivery
    }
    /// The underlying iceoryx2 node, for anything this wrapper does not cover.
    pub fn iceoryx2(&self) -> &iceoryx2::node::Node<ipc::Service> {
        &self.inner
    }

    /// True once SIGINT or SIGTERM was received (with [`Signals::Handle`]) or
    /// [`crate::termination::request_termination`] was called; sticky (latched
    /// process-wide, see [`crate::termination`]).
    pub fn termination_requested(&self) -> bool {
        termination::check(self.signals == Signals::Handle)
    }

    /// Whether a node of `role` exists in this run and is alive. Dead nodes' resources are
    /// cleaned up on the way (iceoryx2 does this too when a node or service is created).
    pub fn peer(&self, role: Role) -> Result<PeerState, BridgeError> {
        let wanted = names::node(&self.run, role);
        let mut state = PeerState::Absent;
        iceoryx2::node::Node::<ipc::Service>::list(self.inner.config(), |node| {
            let (details, alive) = match &node {
                NodeState::Alive(v) => (v.details().clone(), true),
                NodeState::Dead(v) => (v.details().clone(), false),
                _ => (None, false),
            };
            if let Some(d) = details
                && d.name().as_str() == wanted
            {
                state = if alive { PeerState::Alive { pid: d.process_id().value() as u32 } } else { PeerState::Dead };
                if alive {
                    return CallbackProgression::Stop;
                }
            }
            CallbackProgression::Continue
        })
        .map_err(|e| BridgeError::ipc("list nodes", &wanted, e))?;
        if state == PeerState::Dead {
            let _ = self.inner.try_cleanup_dead_nodes();
        }
        Ok(state)
    }

    /// How many live nodes of `role` belong to runs other than ours (concurrent launches,
    /// say, for [`Role::Launcher`]).
    pub fn live_in_other_runs(&self, role: Role) -> Result<usize, BridgeError> {
        let ours = names::node(&self.run, role);
        let suffix = format!("/{}", role.name());
        let mut n = 0;
        iceoryx2::node::Node::<ipc::Service>::list(self.inner.config(), |node| {
            if let NodeState::Alive(v) = &node
                && let Some(d) = v.details()
            {
                let name = d.name().as_str();
                if name.starts_with("rcdpr/") && name.ends_with(&suffix) && name != ours {
                    n += 1;
                }
            }
            CallbackProgression::Continue
        })
        .map_err(|e| BridgeError::ipc("list nodes", &ours, e))?;
        Ok(n)
    }

    /// Opens (or creates) the publish-subscribe service of `topic` with the contract's QoS;
    /// returns its full name, the QoS and the service.
    fn pubsub_service<T: Message>(&self, topic: Topic<T>) -> Result<(String, Qos, PubSubService<T>), BridgeError> {
        let name = topic.service_name(&self.run);
        let qos = topic.qos(self.delivery);
        let service_name = ServiceName::new(&name).map_err(|e| BridgeError::ipc("service name", &name, e))?;
        let service = self
            .inner
            .service_builder(&service_name)
            .publish_subscribe::<T>()
            .subscriber_max_buffer_size(qos.buffer)
            .history_size(qos.history)
            .max_publishers(qos.max_publishers)
            .max_subscribers(qos.max_subscribers)
            .enable_safe_overflow(qos.safe_overflow)
            .open_or_create()
            .map_err(|e| BridgeError::ipc("open publish-subscribe service", &name, e))?;
        Ok((name, qos, service))
    }

    fn event_ports(&self, name: &str, qos_publishers: usize) -> Result<EventService, BridgeError> {
        let service_name = ServiceName::new(name).map_err(|e| BridgeError::ipc("service name", name, e))?;
        self.inner
            .service_builder(&service_name)
            .event()
            .max_notifiers(qos_publishers.max(2) * 2)
            .max_listeners(16)
            .open_or_create()
            .map_err(|e| BridgeError::ipc("open event service", name, e))
    }

    /// A publisher on `topic` (creating the service if this is the first port).
    pub fn publisher<T: Message>(&self, topic: Topic<T>) -> Result<Publisher<T>, BridgeError> {
        let (name, qos, service) = self.pubsub_service(topic)?;
        let publisher = service
            .publisher_builder()
            .backpressure_strategy(BackpressureStrategy::RetryUntilDelivered)
            .create()
            .map_err(|e| BridgeError::ipc("create publisher", &name, e))?;
        let notifier = self
            .event_ports(&name, qos.max_publishers)?
            .notifier_builder()
            .create()
            .map_err(|e| BridgeError::ipc("create notifier", &name, e))?;
        Ok(Publisher::new(publisher, notifier, self.role.code(), name))
    }

    /// A subscriber on `topic` whose local queue holds `capacity` samples (at least the
    /// service buffer is sensible, so a full iceoryx2 buffer always fits).
    pub fn subscriber<T: Message>(&self, topic: Topic<T>, capacity: usize) -> Result<Subscriber<T>, BridgeError> {
        let (name, qos, service) = self.pubsub_service(topic)?;
        let subscriber =
            service.subscriber_builder().create().map_err(|e| BridgeError::ipc("create subscriber", &name, e))?;
        let listener = self
            .event_ports(&name, qos.max_publishers)?
            .listener_builder()
            .create()
            .map_err(|e| BridgeError::ipc("create listener", &name, e))?;
        Ok(Subscriber::new(subscriber, listener, capacity.max(1), !qos.safe_overflow, name, topic.kind().publisher()))
    }

    /// A [`Waiter`] for this process.
    pub fn waiter(&self) -> Result<Waiter, BridgeError> {
        Waiter::new(self.signals == Signals::Handle)
    }
}

type EventService = iceoryx2::service::port_factory::event::PortFactory<ipc::Service>;
type PubSubService<T> = iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, T, ()>;
