//! TraCI messages, sans-IO: [`encode`] turns requests into the bytes of one
//! message, [`decode_message`] turns the bytes of the reply into one
//! [`Response`] per request.
//!
//! Framing (SUMO's TraCI protocol): a message is a 4-octet big-endian total
//! length (counting itself), then commands. A command is a 1-octet length
//! (counting itself and the id) or, when that would exceed 255, the octet 0
//! and a 4-octet length (counting those 5 octets and the id); then the
//! command id and its content. SUMO answers every command with a status
//! command (the same id, a result octet, a description string), then, for
//! commands that return something, the response command; a simulation step
//! is followed instead by an int count and that many subscription results.

use crate::constants::*;
use crate::value::{put_f64, put_i32, put_string, DecodeError, Reader, Value};

/// Longest message the decoder accepts (octets): a step's subscription
/// results for tens of thousands of vehicles fit many times over.
pub const MAX_MESSAGE_LEN: usize = 64 << 20;

/// Subscription begin time meaning "from now" (SUMO's `INVALID_DOUBLE_VALUE`).
pub const SUBSCRIBE_BEGIN: f64 = INVALID_DOUBLE_VALUE;
/// Subscription end time meaning "for ever" (2^30 s).
pub const SUBSCRIBE_END: f64 = 1073741824.0;

/// A command to SUMO.
#[derive(Debug, Clone, PartialEq)]
pub enum Request {
    /// `CMD_GETVERSION`: answered by the API version and SUMO's version.
    GetVersion,
    /// `CMD_SIMSTEP`: run to `target_s` (s; 0 runs one step). Answered by
    /// the results of every subscription.
    SimStep {
        /// Target time (s).
        target_s: f64,
    },
    /// `CMD_SETORDER`: this client's place among several.
    SetOrder(i32),
    /// `CMD_CLOSE`: ends the simulation.
    Close,
    /// A get command (`0xa0..=0xaf`): one variable of one object.
    Get {
        /// The command id (the domain), e.g. [`CMD_GET_INDUCTIONLOOP_VARIABLE`].
        command: u8,
        /// The variable.
        var: u8,
        /// The object id.
        object: String,
    },
    /// A set command (`0xc0..=0xcf`).
    Set {
        /// The command id (the domain), e.g. [`CMD_SET_VEHICLE_VARIABLE`].
        command: u8,
        /// The variable.
        var: u8,
        /// The object id.
        object: String,
        /// The new value.
        value: Value,
    },
    /// A variable subscription (`0xd0..=0xdf`): the variables come back
    /// with every simulation step between `begin_s` and `end_s`.
    Subscribe {
        /// The command id (the domain), e.g. [`CMD_SUBSCRIBE_VEHICLE_VARIABLE`].
        command: u8,
        /// The object id.
        object: String,
        /// From (s).
        begin_s: f64,
        /// Until (s).
        end_s: f64,
        /// The variables (none: unsubscribe).
        vars: Vec<u8>,
    },
}

impl Request {
    /// Subscribes to vehicle `id`'s variables `vars` from now on.
    pub fn subscribe_vehicle(id: &str, vars: &[u8]) -> Self {
        Request::Subscribe {
            command: CMD_SUBSCRIBE_VEHICLE_VARIABLE,
            object: id.into(),
            begin_s: SUBSCRIBE_BEGIN,
            end_s: SUBSCRIBE_END,
            vars: vars.to_vec(),
        }
    }

    /// Subscribes to simulation variables (object id "").
    pub fn subscribe_simulation(vars: &[u8]) -> Self {
        Request::Subscribe {
            command: CMD_SUBSCRIBE_SIM_VARIABLE,
            object: String::new(),
            begin_s: SUBSCRIBE_BEGIN,
            end_s: SUBSCRIBE_END,
            vars: vars.to_vec(),
        }
    }

    /// `vehicle.setSpeed`: vehicle `id` keeps `speed_mps` (-1: back to its
    /// car-following model).
    pub fn set_speed(id: &str, speed_mps: f64) -> Self {
        Request::Set {
            command: CMD_SET_VEHICLE_VARIABLE,
            var: VAR_SPEED,
            object: id.into(),
            value: Value::Double(speed_mps),
        }
    }

    /// `vehicle.slowDown`: vehicle `id` changes its speed to `speed_mps`
    /// linearly over `duration_s`.
    pub fn slow_down(id: &str, speed_mps: f64, duration_s: f64) -> Self {
        Request::Set {
            command: CMD_SET_VEHICLE_VARIABLE,
            var: CMD_SLOWDOWN,
            object: id.into(),
            value: Value::Compound(vec![Value::Double(speed_mps), Value::Double(duration_s)]),
        }
    }

    /// `lane.setMaxSpeed`.
    pub fn set_lane_max_speed(lane: &str, speed_mps: f64) -> Self {
        Request::Set {
            command: CMD_SET_LANE_VARIABLE,
            var: VAR_MAXSPEED,
            object: lane.into(),
            value: Value::Double(speed_mps),
        }
    }

    /// `lane.setDisallowed`: vehicles of these classes may no longer use
    /// the lane (a closure for them).
    pub fn set_lane_disallowed(lane: &str, classes: &[&str]) -> Self {
        Request::Set {
            command: CMD_SET_LANE_VARIABLE,
            var: LANE_DISALLOWED,
            object: lane.into(),
            value: Value::StringList(classes.iter().map(|c| c.to_string()).collect()),
        }
    }

    /// An induction loop's variable, e.g. [`LAST_STEP_VEHICLE_NUMBER`].
    pub fn induction_loop(id: &str, var: u8) -> Self {
        Request::Get {
            command: CMD_GET_INDUCTIONLOOP_VARIABLE,
            var,
            object: id.into(),
        }
    }

    /// The command id it is sent with.
    pub fn command_id(&self) -> u8 {
        match self {
            Request::GetVersion => CMD_GETVERSION,
            Request::SimStep { .. } => CMD_SIMSTEP,
            Request::SetOrder(_) => CMD_SETORDER,
            Request::Close => CMD_CLOSE,
            Request::Get { command, .. }
            | Request::Set { command, .. }
            | Request::Subscribe { command, .. } => *command,
        }
    }

    /// Appends it as one framed command.
    pub fn encode(&self, out: &mut Vec<u8>) {
        let mut content = Vec::new();
        match self {
            Request::GetVersion | Request::Close => {}
            Request::SimStep { target_s } => put_f64(&mut content, *target_s),
            Request::SetOrder(order) => put_i32(&mut content, *order),
            Request::Get { var, object, .. } => {
                content.push(*var);
                put_string(&mut content, object);
            }
            Request::Set {
                var, object, value, ..
            } => {
                content.push(*var);
                put_string(&mut content, object);
                value.encode(&mut content);
            }
            Request::Subscribe {
                object,
                begin_s,
                end_s,
                vars,
                ..
            } => {
                put_f64(&mut content, *begin_s);
                put_f64(&mut content, *end_s);
                put_string(&mut content, object);
                let n = vars.len().min(255);
                content.push(n as u8);
                content.extend_from_slice(&vars[..n]);
            }
        }
        frame_command(self.command_id(), &content, out);
    }
}

/// Appends one command: its length (short or extended), id and content.
pub fn frame_command(id: u8, content: &[u8], out: &mut Vec<u8>) {
    let short = content.len() + 2;
    if short <= 255 {
        out.push(short as u8);
    } else {
        out.push(0);
        let long = u32::try_from(content.len() + 6).unwrap_or(u32::MAX);
        out.extend_from_slice(&long.to_be_bytes());
    }
    out.push(id);
    out.extend_from_slice(content);
}

/// One message carrying `requests`, in order.
pub fn encode(requests: &[Request]) -> Vec<u8> {
    let mut out = vec![0; 4];
    for r in requests {
        r.encode(&mut out);
    }
    let len = u32::try_from(out.len()).unwrap_or(u32::MAX);
    out[..4].copy_from_slice(&len.to_be_bytes());
    out
}

/// The total length of a message (counting the 4 octets) from its first 4
/// octets: at least 4, at most [`MAX_MESSAGE_LEN`].
pub fn message_len(header: [u8; 4]) -> Result<usize, DecodeError> {
    let n = u32::from_be_bytes(header);
    usize::try_from(n)
        .ok()
        .filter(|n| (4..=MAX_MESSAGE_LEN).contains(n))
        .ok_or(DecodeError::BadLength {
            what: "message",
            length: i64::from(n),
        })
}

/// Reads one framed command: its id and a reader over its content.
pub fn read_command<'a>(r: &mut Reader<'a>) -> Result<(u8, Reader<'a>), DecodeError> {
    let len = r.u8("command length")?;
    let content_len = if len == 0 {
        let long = r.u32("extended command length")?;
        usize::try_from(long)
            .ok()
            .and_then(|l| l.checked_sub(6))
            .ok_or(DecodeError::BadLength {
                what: "extended command",
                length: i64::from(long),
            })?
    } else {
        usize::from(len)
            .checked_sub(2)
            .ok_or(DecodeError::BadLength {
                what: "command",
                length: i64::from(len),
            })?
    };
    let id = r.u8("command id")?;
    let content = r.take(content_len, "command content")?;
    Ok((id, Reader::new(content)))
}

/// SUMO's answer to a command other than OK.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Status {
    /// `RTYPE_ERR`.
    Error,
    /// `RTYPE_NOTIMPLEMENTED`.
    NotImplemented,
    /// Another result octet.
    Unknown(u8),
}

/// Why a reply could not be turned into responses.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ResponseError {
    /// Malformed bytes.
    #[error("malformed TraCI response: {0}")]
    Decode(#[from] DecodeError),
    /// SUMO refused a command, saying why.
    #[error("SUMO answered command 0x{command:02x} with {status:?}: {description}")]
    Status {
        /// The command.
        command: u8,
        /// The result.
        status: Status,
        /// SUMO's description.
        description: String,
    },
}

/// One variable in a subscription result.
#[derive(Debug, Clone, PartialEq)]
pub struct VarResult {
    /// The variable.
    pub var: u8,
    /// Its value, or SUMO's description of why it has none.
    pub value: Result<Value, String>,
}

/// The variables of one subscribed object.
#[derive(Debug, Clone, PartialEq)]
pub struct SubscriptionResult {
    /// The response id (`0xe0..=0xef`, the domain).
    pub response: u8,
    /// The object id.
    pub object: String,
    /// Its variables, in the subscription's order.
    pub vars: Vec<VarResult>,
}

impl SubscriptionResult {
    /// The value of `var`, if present and OK.
    pub fn get(&self, var: u8) -> Option<&Value> {
        self.vars
            .iter()
            .find(|v| v.var == var)
            .and_then(|v| v.value.as_ref().ok())
    }
}

/// SUMO's answer to one request.
#[derive(Debug, Clone, PartialEq)]
pub enum Response {
    /// Done, nothing returned (set, setOrder, close).
    Ok,
    /// getVersion.
    Version {
        /// TraCI API version (20 for SUMO 1.15).
        api: i32,
        /// e.g. "SUMO 1.15.0".
        sumo: String,
    },
    /// A simulation step: every subscription's results.
    Step(Vec<SubscriptionResult>),
    /// A subscription: the current values (none when unsubscribing).
    Subscribed(Option<SubscriptionResult>),
    /// A get command.
    Value {
        /// The variable.
        var: u8,
        /// The object.
        object: String,
        /// Its value.
        value: Value,
    },
}

fn decode_subscription(id: u8, mut c: Reader<'_>) -> Result<SubscriptionResult, DecodeError> {
    if (0x90..=0x9f).contains(&id) {
        return Err(DecodeError::UnsupportedResponse(id));
    }
    if !(0xe0..=0xef).contains(&id) {
        return Err(DecodeError::UnexpectedCommand {
            expected: 0xe0,
            got: id,
        });
    }
    let object = c.string("subscription object id")?;
    let n = c.u8("subscription variable count")?;
    let mut vars = Vec::with_capacity(usize::from(n));
    for _ in 0..n {
        let var = c.u8("subscription variable id")?;
        let status = c.u8("subscription variable status")?;
        let value = c.value()?;
        let value = if status == RTYPE_OK {
            Ok(value)
        } else {
            Err(cut_text(
                value.as_str().unwrap_or("(no description)").to_string(),
            ))
        };
        vars.push(VarResult { var, value });
    }
    finished(&c, "subscription result")?;
    Ok(SubscriptionResult {
        response: id,
        object,
        vars,
    })
}

/// The longest text of SUMO's kept in an error (octets): a description can
/// be as long as a message (64 MiB), and an error prints it.
pub const MAX_ERROR_TEXT: usize = 512;

/// `text` cut to [`MAX_ERROR_TEXT`] octets at a character boundary, saying
/// how much was cut.
fn cut_text(mut text: String) -> String {
    if text.len() <= MAX_ERROR_TEXT {
        return text;
    }
    let total = text.len();
    let mut end = MAX_ERROR_TEXT;
    while !text.is_char_boundary(end) {
        end -= 1;
    }
    text.truncate(end);
    text.push_str(&format!("... ({} of {total} octets cut)", total - end));
    text
}

fn finished(r: &Reader<'_>, what: &'static str) -> Result<(), DecodeError> {
    match r.remaining() {
        0 => Ok(()),
        extra => Err(DecodeError::Trailing { what, extra }),
    }
}

fn expect_command<'a>(r: &mut Reader<'a>, expected: u8) -> Result<Reader<'a>, DecodeError> {
    let (got, c) = read_command(r)?;
    if got != expected {
        return Err(DecodeError::UnexpectedCommand { expected, got });
    }
    Ok(c)
}

fn decode_one(request: &Request, r: &mut Reader<'_>) -> Result<Response, ResponseError> {
    let command = request.command_id();
    let mut status = expect_command(r, command)?;
    let result = status.u8("status result")?;
    let description = cut_text(status.string("status description")?);
    finished(&status, "status")?;
    if result != RTYPE_OK {
        return Err(ResponseError::Status {
            command,
            status: match result {
                RTYPE_ERR => Status::Error,
                RTYPE_NOTIMPLEMENTED => Status::NotImplemented,
                other => Status::Unknown(other),
            },
            description,
        });
    }
    Ok(match request {
        Request::SetOrder(_) | Request::Close | Request::Set { .. } => Response::Ok,
        Request::GetVersion => {
            let mut c = expect_command(r, CMD_GETVERSION)?;
            let api = c.i32("API version")?;
            let sumo = c.string("SUMO version")?;
            finished(&c, "getVersion response")?;
            Response::Version { api, sumo }
        }
        Request::SimStep { .. } => {
            // Each subscription result is a command of at least 2 octets.
            let n = r.count("subscription results", 2)?;
            let mut results = Vec::with_capacity(n);
            for _ in 0..n {
                let (id, c) = read_command(r)?;
                results.push(decode_subscription(id, c)?);
            }
            Response::Step(results)
        }
        Request::Subscribe { vars, .. } => {
            if vars.is_empty() && r.is_empty() {
                Response::Subscribed(None)
            } else {
                let (id, c) = read_command(r)?;
                let want = command + 0x10;
                if id != want {
                    return Err(DecodeError::UnexpectedCommand {
                        expected: want,
                        got: id,
                    }
                    .into());
                }
                Response::Subscribed(Some(decode_subscription(id, c)?))
            }
        }
        Request::Get { .. } => {
            let mut c = expect_command(r, command.wrapping_add(0x10))?;
            let var = c.u8("variable id")?;
            let object = c.string("object id")?;
            let value = c.value()?;
            finished(&c, "get response")?;
            Response::Value { var, object, value }
        }
    })
}

/// The responses, one per request, in the body of a reply (the octets after
/// its 4-octet length).
pub fn decode(requests: &[Request], body: &[u8]) -> Result<Vec<Response>, ResponseError> {
    let mut r = Reader::new(body);
    let responses = requests
        .iter()
        .map(|q| decode_one(q, &mut r))
        .collect::<Result<Vec<_>, _>>()?;
    finished(&r, "message")?;
    Ok(responses)
}

/// The responses in a whole reply message (its 4-octet length included).
pub fn decode_message(requests: &[Request], msg: &[u8]) -> Result<Vec<Response>, ResponseError> {
    let Some(header) = msg.first_chunk::<4>() else {
        return Err(DecodeError::Truncated {
            what: "message length",
            needed: 4,
            available: msg.len(),
        }
        .into());
    };
    let len = message_len(*header)?;
    if len != msg.len() {
        return Err(DecodeError::BadLength {
            what: "message",
            length: len as i64,
        }
        .into());
    }
    decode(requests, &msg[4..])
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hex(b: &[u8]) -> String {
        b.iter().map(|x| format!("{x:02x}")).collect()
    }

    #[test]
    fn short_and_extended_command_framing() {
        let mut out = Vec::new();
        frame_command(0x02, &[1, 2, 3], &mut out);
        assert_eq!(hex(&out), "0502010203");
        let mut long = Vec::new();
        frame_command(0xc4, &[0; 254], &mut long);
        assert_eq!(&long[..6], &[0, 0, 0, 1, 4, 0xc4]);
        assert_eq!(long.len(), 260);
        let mut r = Reader::new(&long);
        let (id, c) = read_command(&mut r).unwrap();
        assert_eq!((id, c.remaining()), (0xc4, 254));
        // 253 octets of content still fit a short length.
        let mut edge = Vec::new();
        frame_command(0xc4, &[0; 253], &mut edge);
        assert_eq!(edge[0], 255);
    }

    #[test]
    fn bad_command_lengths_are_typed() {
        for bad in [&[1u8, 2][..], &[0, 0, 0, 0, 5, 2], &[9, 2, 0]] {
            let e = read_command(&mut Reader::new(bad)).unwrap_err();
            assert!(
                matches!(
                    e,
                    DecodeError::BadLength { .. } | DecodeError::Truncated { .. }
                ),
                "{bad:?}: {e:?}"
            );
        }
        assert!(message_len([0, 0, 0, 3]).is_err());
        assert!(message_len([0xff, 0, 0, 0]).is_err());
        assert_eq!(message_len([0, 0, 0, 4]).unwrap(), 4);
    }

    #[test]
    fn status_error_carries_sumos_description() {
        // Status for setSpeed on an unknown vehicle.
        let mut body = Vec::new();
        let mut content = vec![RTYPE_ERR];
        put_string(&mut content, "Vehicle 'x' is not known.");
        frame_command(CMD_SET_VEHICLE_VARIABLE, &content, &mut body);
        let e = decode(&[Request::set_speed("x", 1.0)], &body).unwrap_err();
        assert_eq!(
            e,
            ResponseError::Status {
                command: CMD_SET_VEHICLE_VARIABLE,
                status: Status::Error,
                description: "Vehicle 'x' is not known.".into()
            }
        );
        assert!(e.to_string().ends_with("Vehicle 'x' is not known."));
    }

    #[test]
    fn a_status_for_another_command_or_trailing_bytes_is_an_error() {
        let mut body = Vec::new();
        let mut ok = vec![RTYPE_OK];
        put_string(&mut ok, "");
        frame_command(CMD_CLOSE, &ok, &mut body);
        assert!(matches!(
            decode(&[Request::SetOrder(1)], &body),
            Err(ResponseError::Decode(DecodeError::UnexpectedCommand {
                expected: 3,
                got: 0x7f
            }))
        ));
        assert_eq!(
            decode(&[Request::Close], &body).unwrap(),
            vec![Response::Ok]
        );
        body.push(0);
        assert!(matches!(
            decode(&[Request::Close], &body),
            Err(ResponseError::Decode(DecodeError::Trailing {
                what: "message",
                extra: 1
            }))
        ));
    }
}
