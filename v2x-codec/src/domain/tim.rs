//! J2735 TravelerInformation (messageId 31) in SI units: times in seconds
//! of the UTC year, durations in seconds, regions in degrees and metres
//! ([`super::tim_path`]), content as ITIS codes and text.

use rasn::types::FixedOctetString;
use serde::{Deserialize, Serialize};

use super::common::*;
use super::tim_path::{ia5_from_wire, ia5_to_wire, GeographicalPath, HeadingSlice, TimPosition};
use crate::error::ConversionError;
use crate::wire;

/// MinutesDuration meaning "indefinite".
const INDEFINITE_MIN: u16 = 32000;
/// One minute.
const MINUTE: Unit = Unit::Times(60.0);

/// A J2735 TravelerInformation message.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TravelerInformation {
    /// Message count, 0..=127.
    pub msg_cnt: u8,
    /// Time of the message, seconds since the start of the UTC year (whole
    /// minutes on the wire; 527040 min, "unavailable", is kept as it came).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub time_stamp_s: Option<f64>,
    /// Packet id, 9 octets.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub packet_id: Option<HexBytes>,
    /// Base URL, 1..=45 IA5 characters.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub url_b: Option<String>,
    /// 1..=8 data frames.
    pub data_frames: Vec<TravelerDataFrame>,
    /// Regional extensions, untouched.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub regional: Vec<RegionalExtension>,
}

/// J2735 TravelerInfoType.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FrameType {
    /// Unknown.
    Unknown,
    /// Advisory.
    Advisory,
    /// Road signage.
    RoadSignage,
    /// Commercial signage.
    CommercialSignage,
}

/// J2735 MUTCDCode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MutcdCode {
    /// None.
    None,
    /// Regulatory.
    Regulatory,
    /// Warning.
    Warning,
    /// Maintenance.
    Maintenance,
    /// Motorist service.
    MotoristService,
    /// Guide.
    Guide,
    /// Recreation.
    Rec,
}

/// The msgId CHOICE of a data frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MsgId {
    /// FurtherInfoID, 2 octets.
    FurtherInfoId(HexBytes),
    /// RoadSignID: where the sign is and which way it faces.
    RoadSignId {
        /// Sign position.
        position: TimPosition,
        /// Headings the sign is seen from.
        view_angle: HeadingSlice,
        /// MUTCD class.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        mutcd_code: Option<MutcdCode>,
        /// MsgCRC, 2 octets.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        crc: Option<HexBytes>,
    },
}

/// The content CHOICE: which of J2735's five lists the items are in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ContentKind {
    /// ITIScodesAndText: 1..=100 items, text up to 500 characters.
    Advisory,
    /// WorkZone: 1..=16 items, text up to 16 characters (also the next three).
    WorkZone,
    /// GenericSignage.
    GenericSign,
    /// SpeedLimit.
    SpeedLimit,
    /// ExitService.
    ExitService,
}

/// One content item: an ITIS code (SAE J2540/2) or text.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ItisItem {
    /// ITIS code.
    Itis(u16),
    /// IA5 text.
    Text(String),
}

/// The content of a data frame.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Content {
    /// Which list.
    pub kind: ContentKind,
    /// Its items.
    pub items: Vec<ItisItem>,
}

/// One TravelerDataFrame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TravelerDataFrame {
    /// J2735 2020 notUsed (2016 sspTimRights), 0..=31.
    pub not_used: u8,
    /// Frame type.
    pub frame_type: FrameType,
    /// Further-info id or road sign id.
    pub msg_id: MsgId,
    /// Year of startTime; `None` when absent (0 is J2735's unavailable).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub start_year: Option<u16>,
    /// Start, seconds since the start of the year (whole minutes on the
    /// wire).
    pub start_time_s: f64,
    /// How long the frame applies, seconds (whole minutes, up to 31999 min);
    /// `None` means indefinite (32000 min).
    pub duration_s: Option<f64>,
    /// Priority, 0..=7 (7 highest).
    pub priority: u8,
    /// notUsed1 (2016 sspLocationRights).
    pub not_used1: u8,
    /// 1..=16 regions.
    pub regions: Vec<GeographicalPath>,
    /// notUsed2 (2016 sspMsgRights1).
    pub not_used2: u8,
    /// notUsed3 (2016 sspMsgRights2).
    pub not_used3: u8,
    /// Content.
    pub content: Content,
    /// Short URL, 1..=15 IA5 characters.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub url: Option<String>,
}

fn ssp(field: &str, v: u8) -> Result<wire::SSPindex, ConversionError> {
    int_in(field, v.into(), 0, 31).map(wire::SSPindex)
}

fn minute_of_year(field: &str, s: f64) -> Result<wire::MinuteOfTheYear, ConversionError> {
    to_units(field, s, MINUTE, 0, 527_040).map(|m| wire::MinuteOfTheYear(m as u32))
}

fn fixed<const N: usize>(
    field: &str,
    bytes: &HexBytes,
) -> Result<FixedOctetString<N>, ConversionError> {
    let arr: [u8; N] = bytes.0.as_slice().try_into().map_err(|_| {
        ConversionError::new(
            field,
            format!("{} octets, exactly {N} expected", bytes.0.len()),
        )
    })?;
    Ok(FixedOctetString::from(arr))
}

impl Content {
    fn to_wire(&self) -> Result<wire::TravelerContent, ConversionError> {
        let (max_items, max_text) = match self.kind {
            ContentKind::Advisory => (100, 500),
            _ => (16, 16),
        };
        count_in("items", "items", self.items.len(), 1, max_items)?;
        if self.kind == ContentKind::Advisory {
            let items = self
                .items
                .iter()
                .map(|i| {
                    Ok(wire::ITISitem::new(match i {
                        ItisItem::Itis(c) => wire::ITISchoice::itis(wire::ITIScodes(*c)),
                        ItisItem::Text(t) => wire::ITISchoice::text(wire::ITIStext(ia5_to_wire(
                            "text", t, max_text,
                        )?)),
                    }))
                })
                .collect::<Result<Vec<_>, ConversionError>>()?;
            return Ok(wire::TravelerContent::advisory(wire::ITIScodesAndText(
                items,
            )));
        }
        let items = self
            .items
            .iter()
            .map(|i| {
                Ok(wire::ITISphraseItem::new(match i {
                    ItisItem::Itis(c) => wire::ITISphraseChoice::itis(wire::ITIScodes(*c)),
                    ItisItem::Text(t) => wire::ITISphraseChoice::text(wire::ITIStextPhrase(
                        ia5_to_wire("text", t, max_text)?,
                    )),
                }))
            })
            .collect::<Result<Vec<_>, ConversionError>>()?;
        Ok(match self.kind {
            ContentKind::WorkZone => wire::TravelerContent::workZone(wire::WorkZone(items)),
            ContentKind::GenericSign => {
                wire::TravelerContent::genericSign(wire::GenericSignage(items))
            }
            ContentKind::SpeedLimit => wire::TravelerContent::speedLimit(wire::SpeedLimit(items)),
            // Advisory returned above.
            ContentKind::ExitService | ContentKind::Advisory => {
                wire::TravelerContent::exitService(wire::ExitService(items))
            }
        })
    }

    fn from_wire(c: &wire::TravelerContent) -> Self {
        let phrases = |kind, items: &[wire::ITISphraseItem]| Content {
            kind,
            items: items
                .iter()
                .map(|i| match &i.item {
                    wire::ITISphraseChoice::itis(c) => ItisItem::Itis(c.0),
                    wire::ITISphraseChoice::text(t) => ItisItem::Text(ia5_from_wire(&t.0)),
                })
                .collect(),
        };
        match c {
            wire::TravelerContent::advisory(a) => Content {
                kind: ContentKind::Advisory,
                items: a
                    .0
                    .iter()
                    .map(|i| match &i.item {
                        wire::ITISchoice::itis(c) => ItisItem::Itis(c.0),
                        wire::ITISchoice::text(t) => ItisItem::Text(ia5_from_wire(&t.0)),
                    })
                    .collect(),
            },
            wire::TravelerContent::workZone(w) => phrases(ContentKind::WorkZone, &w.0),
            wire::TravelerContent::genericSign(w) => phrases(ContentKind::GenericSign, &w.0),
            wire::TravelerContent::speedLimit(w) => phrases(ContentKind::SpeedLimit, &w.0),
            wire::TravelerContent::exitService(w) => phrases(ContentKind::ExitService, &w.0),
        }
    }
}

impl MsgId {
    fn to_wire(&self) -> Result<wire::TravelerMsgId, ConversionError> {
        Ok(match self {
            MsgId::FurtherInfoId(b) => wire::TravelerMsgId::furtherInfoID(wire::FurtherInfoID(
                fixed::<2>("further_info_id", b)?,
            )),
            MsgId::RoadSignId {
                position,
                view_angle,
                mutcd_code,
                crc,
            } => wire::TravelerMsgId::roadSignID(wire::RoadSignID::new(
                position.to_wire().map_err(|e| e.within("position"))?,
                view_angle.to_wire(),
                mutcd_code.map(|m| match m {
                    MutcdCode::None => wire::MUTCDCode::none,
                    MutcdCode::Regulatory => wire::MUTCDCode::regulatory,
                    MutcdCode::Warning => wire::MUTCDCode::warning,
                    MutcdCode::Maintenance => wire::MUTCDCode::maintenance,
                    MutcdCode::MotoristService => wire::MUTCDCode::motoristService,
                    MutcdCode::Guide => wire::MUTCDCode::guide,
                    MutcdCode::Rec => wire::MUTCDCode::rec,
                }),
                crc.as_ref()
                    .map(|c| fixed::<2>("crc", c).map(wire::MsgCRC))
                    .transpose()?,
            )),
        })
    }

    fn from_wire(m: &wire::TravelerMsgId) -> Self {
        match m {
            wire::TravelerMsgId::furtherInfoID(f) => MsgId::FurtherInfoId(HexBytes(f.0.to_vec())),
            wire::TravelerMsgId::roadSignID(r) => MsgId::RoadSignId {
                position: TimPosition::from_wire(&r.position),
                view_angle: HeadingSlice::from_wire(&r.view_angle),
                mutcd_code: r.mutcd_code.map(|m| match m {
                    wire::MUTCDCode::none => MutcdCode::None,
                    wire::MUTCDCode::regulatory => MutcdCode::Regulatory,
                    wire::MUTCDCode::warning => MutcdCode::Warning,
                    wire::MUTCDCode::maintenance => MutcdCode::Maintenance,
                    wire::MUTCDCode::motoristService => MutcdCode::MotoristService,
                    wire::MUTCDCode::guide => MutcdCode::Guide,
                    wire::MUTCDCode::rec => MutcdCode::Rec,
                }),
                crc: r.crc.as_ref().map(|c| HexBytes(c.0.to_vec())),
            },
        }
    }
}

impl TravelerDataFrame {
    fn to_wire(&self) -> Result<wire::TravelerDataFrame, ConversionError> {
        count_in("regions", "regions", self.regions.len(), 1, 16)?;
        let duration = match self.duration_s {
            None => INDEFINITE_MIN,
            Some(d) => to_units("duration_s", d, MINUTE, 0, 31_999)? as u16,
        };
        let regions = each("regions", &self.regions, |r| r.to_wire())?;
        Ok(wire::TravelerDataFrame::new(
            ssp("not_used", self.not_used)?,
            match self.frame_type {
                FrameType::Unknown => wire::TravelerInfoType::unknown,
                FrameType::Advisory => wire::TravelerInfoType::advisory,
                FrameType::RoadSignage => wire::TravelerInfoType::roadSignage,
                FrameType::CommercialSignage => wire::TravelerInfoType::commercialSignage,
            },
            self.msg_id.to_wire().map_err(|e| e.within("msg_id"))?,
            self.start_year
                .map(|y| int_in("start_year", y.into(), 0, 4095).map(wire::DYear))
                .transpose()?,
            minute_of_year("start_time_s", self.start_time_s)?,
            wire::MinutesDuration(duration),
            int_in("priority", self.priority.into(), 0, 7).map(wire::SignPriority)?,
            ssp("not_used1", self.not_used1)?,
            regions,
            ssp("not_used2", self.not_used2)?,
            ssp("not_used3", self.not_used3)?,
            self.content.to_wire().map_err(|e| e.within("content"))?,
            self.url
                .as_deref()
                .map(|u| ia5_to_wire("url", u, 15).map(wire::URLShort))
                .transpose()?,
        ))
    }

    fn from_wire(f: &wire::TravelerDataFrame) -> Self {
        TravelerDataFrame {
            not_used: f.not_used.0,
            frame_type: match f.frame_type {
                wire::TravelerInfoType::unknown => FrameType::Unknown,
                wire::TravelerInfoType::advisory => FrameType::Advisory,
                wire::TravelerInfoType::roadSignage => FrameType::RoadSignage,
                wire::TravelerInfoType::commercialSignage => FrameType::CommercialSignage,
            },
            msg_id: MsgId::from_wire(&f.msg_id),
            start_year: f.start_year.as_ref().map(|y| y.0),
            start_time_s: MINUTE.to_si(f.start_time.0.into()),
            duration_s: (f.duration_time.0 != INDEFINITE_MIN)
                .then(|| MINUTE.to_si(f.duration_time.0.into())),
            priority: f.priority.0,
            not_used1: f.not_used1.0,
            regions: f.regions.iter().map(GeographicalPath::from_wire).collect(),
            not_used2: f.not_used2.0,
            not_used3: f.not_used3.0,
            content: Content::from_wire(&f.content),
            url: f.url.as_ref().map(|u| ia5_from_wire(&u.0)),
        }
    }
}

impl TravelerInformation {
    /// Converts to the wire type, checking every range.
    pub fn to_wire(&self) -> Result<wire::TravelerInformation, ConversionError> {
        in_message("TravelerInformation", || self.to_wire_inner())
    }

    fn to_wire_inner(&self) -> Result<wire::TravelerInformation, ConversionError> {
        count_in("data_frames", "frames", self.data_frames.len(), 1, 8)?;
        let frames = each("data_frames", &self.data_frames, |f| f.to_wire())?;
        Ok(wire::TravelerInformation::new(
            int_in("msg_cnt", self.msg_cnt.into(), 0, 127).map(wire::MsgCount)?,
            self.time_stamp_s
                .map(|t| minute_of_year("time_stamp_s", t))
                .transpose()?,
            self.packet_id
                .as_ref()
                .map(|p| fixed::<9>("packet_id", p).map(wire::UniqueMSGID))
                .transpose()?,
            self.url_b
                .as_deref()
                .map(|u| ia5_to_wire("url_b", u, 45).map(wire::URLBase))
                .transpose()?,
            wire::TravelerDataFrameList(frames),
            regional_to_wire("regional", &self.regional)?,
        ))
    }

    /// Converts from the wire type. Every wire value has a domain value.
    pub fn from_wire(t: &wire::TravelerInformation) -> Result<Self, ConversionError> {
        Ok(TravelerInformation {
            msg_cnt: t.msg_cnt.0,
            time_stamp_s: t.time_stamp.as_ref().map(|m| MINUTE.to_si(m.0.into())),
            packet_id: t.packet_id.as_ref().map(|p| HexBytes(p.0.to_vec())),
            url_b: t.url_b.as_ref().map(|u| ia5_from_wire(&u.0)),
            data_frames: t
                .data_frames
                .0
                .iter()
                .map(TravelerDataFrame::from_wire)
                .collect(),
            regional: regional_from_wire(&t.regional),
        })
    }
}
