//! The world's nodes: senders (RSUs, the UAV), the ego's agent and the
//! attackers, each a sans-IO [`Node`].

use obu_agent::ObuNode;
use rsu_emulator::SenderNode;
use v2x_node::Node;

use crate::attacker::AttackerNode;

#[derive(Debug)]
#[allow(clippy::large_enum_variant)] // a handful of nodes per run
pub(super) enum AnyNode {
    Sender(SenderNode),
    Obu(ObuNode),
    Attacker(AttackerNode),
}

impl AnyNode {
    pub(super) fn node(&mut self) -> &mut dyn Node {
        match self {
            AnyNode::Sender(s) => s,
            AnyNode::Obu(o) => o,
            AnyNode::Attacker(a) => a,
        }
    }

    /// Its pcap's name: `obu-100`, `rsu-1`, `uav-2`, `attacker-7`.
    pub(super) fn name(&self) -> String {
        match self {
            AnyNode::Sender(s) => format!("{}-{}", s.role().name(), s.id().0),
            AnyNode::Obu(o) => format!("obu-{}", o.id().0),
            AnyNode::Attacker(a) => format!("attacker-{}", a.id().0),
        }
    }
}
