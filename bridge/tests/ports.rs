//! The port contract ([`rcdpr_core::conformance`]) against the iceoryx2 port of `rcdpr
//! launch` (`rcdpr_bridge::ports::IpcInbox`): an estimator node publishing on a fresh run's
//! estimate service, a controller node's inbox reading it, in one process. A wait for a
//! sample that never comes times out (here after 200 ms) instead of hanging.

use std::time::Duration;

use rcdpr_bridge::ports::IpcInbox;
use rcdpr_bridge::ports::bridge_failure;
use rcdpr_bridge::services::ESTIMATE;
use rcdpr_bridge::{Delivery, Estimate, Node, Publisher, Role, RunId, Waiter};
use rcdpr_core::conformance::{self, Harness};
use rcdpr_core::{Inbox, RuntimeError};

/// The nodes, waiter and publisher are leaked: the inbox borrows the waiter for the
/// harness's life (a test's).
struct Ipc {
    publisher: Publisher<Estimate>,
    inbox: IpcInbox<'static, Estimate>,
}

impl Ipc {
    fn new(case: usize) -> Ipc {
        let run = RunId::new(&format!("ports-{}-{case}", std::process::id())).expect("run id");
        let producer: &'static Node =
            Box::leak(Box::new(Node::new(&run, Role::Estimator, Delivery::Lossless).unwrap()));
        let consumer: &'static Node =
            Box::leak(Box::new(Node::new(&run, Role::Controller, Delivery::Lossless).unwrap()));
        let waiter: &'static Waiter = Box::leak(Box::new(consumer.waiter().expect("waiter")));
        let inbox = IpcInbox::new(consumer, waiter, ESTIMATE, 64, Duration::from_millis(200)).expect("inbox");
        let publisher = producer.publisher(ESTIMATE).expect("publisher");
        Ipc { publisher, inbox }
    }
}

impl Harness for Ipc {
    fn send(&mut self, e: Estimate) -> Result<(), RuntimeError> {
        self.publisher.send_raw(e).map_err(bridge_failure)
    }
    fn inbox(&mut self) -> &mut dyn Inbox<Estimate> {
        &mut self.inbox
    }
}

#[test]
fn the_iceoryx2_port_keeps_the_port_contract() {
    let mut case = 0;
    conformance::run_all(&mut || {
        case += 1;
        Box::new(Ipc::new(case))
    });
}
