//! QueueWarning and SpeedHarmonization in SI units.

use serde::{Deserialize, Serialize};

use super::common::*;
use crate::error::ConversionError;
use crate::wire;

/// Who sent a report.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SenderKind {
    /// A roadside unit.
    Rsu,
    /// An OBU carried by a UAV over the queue.
    UavObu,
    /// A vehicle's OBU.
    VehicleObu,
}

impl SenderKind {
    /// Its snake_case name, as serialized: `rsu`, `uav_obu`, `vehicle_obu`.
    pub fn name(self) -> &'static str {
        match self {
            SenderKind::Rsu => "rsu",
            SenderKind::UavObu => "uav_obu",
            SenderKind::VehicleObu => "vehicle_obu",
        }
    }

    fn to_wire(self) -> wire::SenderKind {
        match self {
            SenderKind::Rsu => wire::SenderKind::rsu,
            SenderKind::UavObu => wire::SenderKind::uavObu,
            SenderKind::VehicleObu => wire::SenderKind::vehicleObu,
        }
    }

    fn from_wire(k: wire::SenderKind) -> Self {
        match k {
            wire::SenderKind::rsu => SenderKind::Rsu,
            wire::SenderKind::uavObu => SenderKind::UavObu,
            wire::SenderKind::vehicleObu => SenderKind::VehicleObu,
        }
    }
}

/// Header fields common to QueueWarning and SpeedHarmonization.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReportHeader {
    /// Message count, 0..=127.
    pub msg_cnt: u8,
    /// Temporary id of the sender.
    pub id: TemporaryId,
    /// Generation time, seconds since the start of the UTC year (0.001 s).
    pub time_of_year_s: f64,
    /// Who sent it.
    pub sender_kind: SenderKind,
    /// Where the sender was.
    pub sender_position: Position,
    /// How long the content stays valid after generation, seconds (1..=3600).
    pub validity_s: u16,
}

type WireHeader = (
    wire::MsgCount,
    wire::TemporaryID,
    wire::MinuteOfTheYear,
    wire::DSecond,
    wire::SenderKind,
    wire::Position3D,
    wire::ValiditySeconds,
);

impl ReportHeader {
    fn to_wire(&self) -> Result<WireHeader, ConversionError> {
        let (minute, sec_mark) = year_time_to_wire("time_of_year_s", self.time_of_year_s)?;
        Ok((
            wire::MsgCount(int_in("msg_cnt", self.msg_cnt.into(), 0, 127)?),
            self.id.to_wire(),
            minute,
            sec_mark,
            self.sender_kind.to_wire(),
            self.sender_position
                .to_wire()
                .map_err(|e| e.within("sender_position"))?,
            wire::ValiditySeconds(int_in("validity_s", self.validity_s.into(), 1, 3600)?),
        ))
    }

    #[allow(clippy::too_many_arguments)]
    fn from_wire(
        msg_cnt: &wire::MsgCount,
        id: &wire::TemporaryID,
        minute: &wire::MinuteOfTheYear,
        sec_mark: &wire::DSecond,
        kind: wire::SenderKind,
        position: &wire::Position3D,
        validity: &wire::ValiditySeconds,
    ) -> Result<Self, ConversionError> {
        Ok(ReportHeader {
            msg_cnt: msg_cnt.0,
            id: TemporaryId::from_wire(id),
            time_of_year_s: year_time_from_wire(minute, sec_mark)?,
            sender_kind: SenderKind::from_wire(kind),
            sender_position: Position::from_wire(position)
                .map_err(|e| e.within("senderPosition"))?,
            validity_s: validity.0,
        })
    }
}

/// The [`ReportHeader`] of `$m`, a wire QueueWarning or SpeedHarmonization
/// (both begin with the same seven fields).
macro_rules! header_from_wire {
    ($m:expr) => {
        ReportHeader::from_wire(
            &$m.msg_cnt,
            &$m.id,
            &$m.time_stamp,
            &$m.sec_mark,
            $m.sender_kind,
            &$m.sender_position,
            &$m.validity,
        )
    };
}

/// The project's QueueWarning (messageId 248), after INFLO Q-WARN.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct QueueWarning {
    /// Sender, time and validity.
    #[serde(flatten)]
    pub header: ReportHeader,
    /// The queues, 1..=8.
    pub queues: Vec<Queue>,
}

/// One detected queue.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Queue {
    /// Sender-local queue id.
    pub queue_id: u8,
    /// Back of queue, where approaching traffic meets it.
    pub back: Position,
    /// Front of queue, where it discharges.
    pub front: Position,
    /// Speed of traffic in the queue, m/s (0.02 m/s).
    pub speed_mps: f64,
    /// Speed at which the back of queue moves upstream, m/s (0.02 m/s;
    /// negative when the queue dissolves from the back).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub growth_mps: Option<f64>,
    /// Confidence in the report, percent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub confidence_pct: Option<u8>,
}

fn speed_to_wire(field: &str, v: f64) -> Result<wire::Speed, ConversionError> {
    Ok(wire::Speed(to_units(field, v, SPEED, 0, 8190)? as u16))
}

fn speed_from_wire(field: &str, s: &wire::Speed) -> Result<f64, ConversionError> {
    from_units(s.0.into(), SPEED, 8191)
        .ok_or_else(|| ConversionError::new(field, "speed unavailable"))
}

impl Queue {
    fn to_wire(&self) -> Result<wire::QueueInfo, ConversionError> {
        Ok(wire::QueueInfo::new(
            wire::QueueId(self.queue_id),
            self.back.to_wire().map_err(|e| e.within("back"))?,
            self.front.to_wire().map_err(|e| e.within("front"))?,
            speed_to_wire("speed_mps", self.speed_mps)?,
            match self.growth_mps {
                None => None,
                Some(g) => Some(wire::QueueGrowthRate(
                    to_units("growth_mps", g, SPEED, -8191, 8191)? as i16,
                )),
            },
            match self.confidence_pct {
                None => None,
                Some(c) => Some(wire::ConfidencePercent(int_in(
                    "confidence_pct",
                    c.into(),
                    0,
                    100,
                )?)),
            },
        ))
    }

    fn from_wire(q: &wire::QueueInfo) -> Result<Self, ConversionError> {
        Ok(Queue {
            queue_id: q.queue_id.0,
            back: Position::from_wire(&q.back_of_queue).map_err(|e| e.within("backOfQueue"))?,
            front: Position::from_wire(&q.front_of_queue).map_err(|e| e.within("frontOfQueue"))?,
            speed_mps: speed_from_wire("speedInQueue", &q.speed_in_queue)?,
            growth_mps: q.growth_rate.as_ref().map(|g| SPEED.to_si(g.0.into())),
            confidence_pct: q.confidence.as_ref().map(|c| c.0),
        })
    }
}

impl QueueWarning {
    /// Converts to the wire type, checking every range.
    pub fn to_wire(&self) -> Result<wire::QueueWarning, ConversionError> {
        in_message("QueueWarning", || {
            let (msg_cnt, id, minute, sec_mark, kind, position, validity) =
                self.header.to_wire()?;
            count_in("queues", "entries", self.queues.len(), 1, 8)?;
            let queues = each("queues", &self.queues, Queue::to_wire)?;
            Ok(wire::QueueWarning::new(
                msg_cnt, id, minute, sec_mark, kind, position, validity, queues,
            ))
        })
    }

    /// Converts from the wire type; fails on values with no domain meaning
    /// (an unavailable position, time or queue speed), naming the field.
    pub fn from_wire(m: &wire::QueueWarning) -> Result<Self, ConversionError> {
        in_message("QueueWarning", || {
            Ok(QueueWarning {
                header: header_from_wire!(m)?,
                queues: each("queues", &m.queues, Queue::from_wire)?,
            })
        })
    }
}

/// Why a speed advisory is given.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AdvisoryReason {
    /// A queue downstream.
    QueueAhead,
    /// Congestion.
    Congestion,
    /// Weather.
    Weather,
    /// An incident.
    Incident,
    /// A work zone.
    WorkZone,
}

/// The project's SpeedHarmonization (messageId 249), after INFLO SPD-HARM.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SpeedHarmonization {
    /// Sender, time and validity.
    #[serde(flatten)]
    pub header: ReportHeader,
    /// Advisory zones, 1..=16.
    pub zones: Vec<AdvisoryZone>,
}

/// A stretch of road with a recommended speed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AdvisoryZone {
    /// Sender-local zone id.
    pub zone_id: u8,
    /// Where the zone starts (upstream end).
    pub start: Position,
    /// Where it ends.
    pub end: Position,
    /// Recommended speed, m/s (0.02 m/s).
    pub speed_mps: f64,
    /// Why.
    pub reason: AdvisoryReason,
}

impl AdvisoryZone {
    fn to_wire(&self) -> Result<wire::AdvisoryZone, ConversionError> {
        use wire::AdvisoryReason as W;
        Ok(wire::AdvisoryZone::new(
            wire::ZoneId(self.zone_id),
            self.start.to_wire().map_err(|e| e.within("start"))?,
            self.end.to_wire().map_err(|e| e.within("end"))?,
            speed_to_wire("speed_mps", self.speed_mps)?,
            match self.reason {
                AdvisoryReason::QueueAhead => W::queueAhead,
                AdvisoryReason::Congestion => W::congestion,
                AdvisoryReason::Weather => W::weather,
                AdvisoryReason::Incident => W::incident,
                AdvisoryReason::WorkZone => W::workZone,
            },
        ))
    }

    fn from_wire(z: &wire::AdvisoryZone) -> Result<Self, ConversionError> {
        use wire::AdvisoryReason as W;
        Ok(AdvisoryZone {
            zone_id: z.zone_id.0,
            start: Position::from_wire(&z.zone_start).map_err(|e| e.within("zoneStart"))?,
            end: Position::from_wire(&z.zone_end).map_err(|e| e.within("zoneEnd"))?,
            speed_mps: speed_from_wire("recommendedSpeed", &z.recommended_speed)?,
            reason: match z.reason {
                W::queueAhead => AdvisoryReason::QueueAhead,
                W::congestion => AdvisoryReason::Congestion,
                W::weather => AdvisoryReason::Weather,
                W::incident => AdvisoryReason::Incident,
                W::workZone => AdvisoryReason::WorkZone,
            },
        })
    }
}

impl SpeedHarmonization {
    /// Converts to the wire type, checking every range.
    pub fn to_wire(&self) -> Result<wire::SpeedHarmonization, ConversionError> {
        in_message("SpeedHarmonization", || {
            let (msg_cnt, id, minute, sec_mark, kind, position, validity) =
                self.header.to_wire()?;
            count_in("zones", "entries", self.zones.len(), 1, 16)?;
            let zones = each("zones", &self.zones, AdvisoryZone::to_wire)?;
            Ok(wire::SpeedHarmonization::new(
                msg_cnt, id, minute, sec_mark, kind, position, validity, zones,
            ))
        })
    }

    /// Converts from the wire type; fails on values with no domain meaning.
    pub fn from_wire(m: &wire::SpeedHarmonization) -> Result<Self, ConversionError> {
        in_message("SpeedHarmonization", || {
            Ok(SpeedHarmonization {
                header: header_from_wire!(m)?,
                zones: each("zones", &m.zones, AdvisoryZone::from_wire)?,
            })
        })
    }
}
