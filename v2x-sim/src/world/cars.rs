//! The background cars (`[traffic]`: the platoon's, or SUMO's connected
//! vehicles): beside the world's nodes with a timer heap, so a step costs
//! O(log n) in their number rather than a scan of all, their receptions
//! decoded once per transmission ([`DecodeOnce`]).

use std::cmp::Reverse;
use std::collections::{BinaryHeap, HashMap};

use obu_agent::background::{BackgroundStats, BackgroundVehicle, Heard};
use v2x_node::{Instant, Node, NodeId};
use v2x_radio::idhash::IdHashBuilder;
use v2x_radio::medium::MediumError;
use v2x_radio::{Delivered, Medium};

/// The background cars, by index in order of joining.
#[derive(Debug, Default)]
pub(super) struct Fleet {
    pub(super) cars: Vec<BackgroundVehicle>,
    index: HashMap<NodeId, usize, IdHashBuilder>,
    timers: BinaryHeap<Reverse<(Instant, usize)>>,
    decoded: DecodeOnce,
}

impl Fleet {
    /// Puts `car` on the medium, as a receiver or, unless it `listens`, as a
    /// node that only transmits (`traffic.receive = "none"`); returns its
    /// index.
    pub(super) fn add(
        &mut self,
        medium: &mut Medium,
        car: BackgroundVehicle,
        listens: bool,
    ) -> Result<usize, MediumError> {
        if listens {
            medium.add_node(car.id(), car.position())?;
        } else {
            medium.add_transmit_only(car.id(), car.position())?;
        }
        let k = self.cars.len();
        self.index.insert(car.id(), k);
        self.timers
            .extend(car.poll_timeout().map(|t| Reverse((t, k))));
        self.cars.push(car);
        Ok(k)
    }

    /// When the next car is due.
    pub(super) fn next_timeout(&self) -> Option<Instant> {
        self.timers.peek().map(|Reverse((t, _))| *t)
    }

    /// Hands `d` to the car it is for, decoded once per transmission;
    /// `false` when it is for no car.
    pub(super) fn receive(&mut self, now: Instant, d: &Delivered) -> bool {
        let Some(&k) = self.index.get(&d.rx) else {
            return false;
        };
        let heard = self.decoded.get(&d.info, &d.wsm);
        self.cars[k].handle_heard(now, &d.info, heard);
        true
    }

    /// Runs the cars due at `now`: their timers, moves and transmissions.
    pub(super) fn run_due(&mut self, now: Instant, medium: &mut Medium) -> Result<(), MediumError> {
        while let Some(&Reverse((t, k))) = self.timers.peek() {
            if t > now {
                break;
            }
            self.timers.pop();
            let car = &mut self.cars[k];
            if car.has_congestion_control() {
                if let Some((windows, busy)) = medium.channel_busy_windows(car.id(), now) {
                    car.channel_busy(windows, busy);
                }
            }
            car.handle_timeout(now);
            medium.set_position(car.id(), car.position())?;
            while let Some(tx) = car.poll_transmit(now) {
                medium.transmit(now, &tx);
            }
            self.timers
                .extend(car.poll_timeout().map(|t| Reverse((t, k))));
        }
        Ok(())
    }

    /// The cars' counts summed over all of them, with the frames decoded.
    pub(super) fn stats(&self) -> BackgroundStats {
        let mut total = BackgroundStats::default();
        for car in &self.cars {
            total.add(&car.stats());
        }
        total.decoded_once = Some(self.decoded.decoded);
        total
    }
}

/// Frames decoded for background cars, by (sender, seq), each with its
/// octets: every receiver of one transmission gets the decoding of the
/// first (issue 17: decode each frame once per transmission, not once per
/// receiver), and a frame whose octets differ (the same sender and seq
/// reused, or a replay) is decoded again. Bounded: cleared at
/// [`DecodeOnce::MAX`] entries (a frame's receivers all take it within its
/// latency and jitter, far fewer frames than that).
#[derive(Debug, Default)]
struct DecodeOnce {
    frames: HashMap<(NodeId, u32), (bytes::Bytes, Heard), IdHashBuilder>,
    decoded: u64,
}

impl DecodeOnce {
    const MAX: usize = 8192;

    fn get(&mut self, info: &v2x_node::RxInfo, wsm: &bytes::Bytes) -> &Heard {
        let key = (info.sender, info.seq);
        let fresh = self.frames.get(&key).is_none_or(|(b, _)| b != wsm);
        if fresh {
            if self.frames.len() >= Self::MAX {
                self.frames.clear();
            }
            self.decoded += 1;
            self.frames.insert(key, (wsm.clone(), Heard::of(wsm)));
        }
        &self.frames[&key].1
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use v2x_node::GeoPos;

    fn info(sender: u32, seq: u32) -> v2x_node::RxInfo {
        let meta = v2x_node::TxMeta {
            sender: NodeId(sender),
            seq,
            tx_time: Instant::from_micros(0),
            position: GeoPos::new(40.0, -83.0),
            tx_power_dbm: 20.0,
            channel: 172,
        };
        v2x_node::RxInfo::new(&meta, Instant::from_micros(3_000), None)
    }

    #[test]
    fn decode_once_shares_a_transmission_and_decodes_other_octets_again() {
        let mut d = DecodeOnce::default();
        let junk = bytes::Bytes::from_static(&[0xff, 0x00, 0x01]);
        let heard = d.get(&info(1, 7), &junk).clone();
        assert!(matches!(heard, Heard::Dropped(_)), "{heard:?}");
        // The same frame at another receiver: no second decoding.
        assert_eq!(d.get(&info(1, 7), &junk.clone()), &heard);
        assert_eq!(d.decoded, 1);
        // The same sender and seq with other octets (a replay, a reused
        // seq): decoded again, and the entry replaced.
        let other = bytes::Bytes::from_static(&[0x03, 0x80]);
        d.get(&info(1, 7), &other);
        assert_eq!(d.decoded, 2);
        // Bounded.
        for seq in 0..(DecodeOnce::MAX as u32 + 10) {
            d.get(&info(2, seq), &junk);
        }
        assert!(d.frames.len() <= DecodeOnce::MAX);
    }
}
