//! rosbag2 MCAP files: `trajectory_msgs/msg/JointTrajectory` messages, CDR-encoded (profile
//! `ros2`, message encoding `cdr`), on a named topic (or the bag's only JointTrajectory
//! topic); the first message by log time unless an index is given.
//!
//! The container is read by the `mcap` crate; the CDR payload (a 4-byte encapsulation header,
//! little- or big-endian) by `cdr-encoding` (serde, reading from the slice with bounds checks:
//! a corrupt length is an error, never an allocation of its size).

use std::path::Path;

use serde::Deserialize;

use crate::trajectory::file::{FileError, RawPoint, RawTrajectory};

/// The schema name of the messages read.
pub const SCHEMA: &str = "trajectory_msgs/msg/JointTrajectory";

#[derive(Deserialize)]
struct Time {
    _sec: i32,
    _nanosec: u32,
}

#[derive(Deserialize)]
struct Header {
    _stamp: Time,
    _frame_id: String,
}

#[derive(Deserialize)]
struct Duration {
    sec: i32,
    nanosec: u32,
}

#[derive(Deserialize)]
struct Point {
    positions: Vec<f64>,
    velocities: Vec<f64>,
    accelerations: Vec<f64>,
    _effort: Vec<f64>,
    time_from_start: Duration,
}

#[derive(Deserialize)]
struct JointTrajectory {
    _header: Header,
    joint_names: Vec<String>,
    points: Vec<Point>,
}

/// Parses message `index` on `topic` of a rosbag2 MCAP file.
pub fn parse(
    bytes: &[u8],
    path: &Path,
    topic: Option<&str>,
    index: usize,
) -> Result<RawTrajectory, FileError> {
    let whole = |m: String| FileError::whole(path, m);
    if !bytes.starts_with(b"\x89MCAP0\r\n") {
        return Err(whole(
            "not an MCAP file (it does not start with MCAP's magic bytes); a rosbag2 directory's .db3 (SQLite) bags are not read: convert them with `ros2 bag convert` to the mcap storage".into(),
        ));
    }
    check_chunks(bytes).map_err(whole)?;
    let stream =
        mcap::MessageStream::new(bytes).map_err(|e| whole(format!("not an MCAP file: {e}")))?;
    let mut topics: Vec<String> = Vec::new();
    let mut found: Vec<(u64, usize, Vec<u8>)> = Vec::new();
    for (order, message) in stream.enumerate() {
        let message = message.map_err(|e| whole(format!("the MCAP file is damaged: {e}")))?;
        let channel = &message.channel;
        let is_trajectory = channel.schema.as_ref().is_some_and(|s| s.name == SCHEMA);
        if is_trajectory && !topics.contains(&channel.topic) {
            topics.push(channel.topic.clone());
        }
        let wanted = match topic {
            Some(t) => channel.topic == t,
            None => is_trajectory,
        };
        if !wanted {
            continue;
        }
        if topic.is_some() && !is_trajectory {
            let schema = channel.schema.as_ref().map_or("none", |s| s.name.as_str());
            return Err(whole(format!(
                "topic `{}` carries `{schema}` messages, not `{SCHEMA}`",
                channel.topic
            )));
        }
        if channel.message_encoding != "cdr" {
            return Err(whole(format!(
                "topic `{}` is encoded as `{}`; armcheck reads rosbag2's `cdr`",
                channel.topic, channel.message_encoding
            )));
        }
        found.push((message.log_time, order, message.data.into_owned()));
    }
    if topic.is_none() && topics.len() > 1 {
        return Err(whole(format!(
            "the bag has {} JointTrajectory topics ({}): name one with [trajectory] topic",
            topics.len(),
            topics.join(", ")
        )));
    }
    if found.is_empty() {
        return Err(whole(match topic {
            Some(t) if topics.is_empty() => {
                format!("the bag has no message on topic `{t}` and no `{SCHEMA}` topic")
            }
            Some(t) => format!(
                "the bag has no message on topic `{t}` (its JointTrajectory topics: {})",
                topics.join(", ")
            ),
            None => format!("the bag has no `{SCHEMA}` message"),
        }));
    }
    found.sort_by_key(|(time, order, _)| (*time, *order));
    let count = found.len();
    let Some((_, _, data)) = found.into_iter().nth(index) else {
        return Err(whole(format!(
            "the topic has {count} messages; index {index} is past them (0-based)"
        )));
    };
    let msg = decode(&data)
        .map_err(|m| whole(format!("message {index} is not a JointTrajectory: {m}")))?;
    Ok(RawTrajectory {
        names: msg.joint_names,
        names_line: 0,
        points: msg
            .points
            .into_iter()
            .map(|p| RawPoint {
                line: 0,
                time: super::seconds(
                    i64::from(p.time_from_start.sec),
                    u64::from(p.time_from_start.nanosec),
                ),
                positions: p.positions,
                velocities: p.velocities,
                accelerations: p.accelerations,
            })
            .collect(),
    })
}

/// Every chunk of the file, decompressed within its declared size (at most
/// [`MAX_BAG_CHUNK_BYTES`](crate::bounds::MAX_BAG_CHUNK_BYTES)), holds whole records: the mcap
/// reader allocates a chunk's declared size, and then each record's declared length, before it
/// reads them, so a damaged or hostile size would be an allocation of it (a flipped byte asked
/// for 3.9e18 bytes and aborted the process). Checked here first, so that it never is.
fn check_chunks(bytes: &[u8]) -> Result<(), String> {
    use std::io::Read;
    let reader =
        mcap::read::LinearReader::new(bytes).map_err(|e| format!("not an MCAP file: {e}"))?;
    for record in reader {
        let record = record.map_err(|e| format!("the MCAP file is damaged: {e}"))?;
        let mcap::records::Record::Chunk { header, data } = record else {
            continue;
        };
        let size = header.uncompressed_size;
        if size > crate::bounds::MAX_BAG_CHUNK_BYTES {
            return Err(format!(
                "the MCAP file is damaged or too large: a chunk says it holds {size} bytes, more than the {} armcheck reads",
                crate::bounds::MAX_BAG_CHUNK_BYTES
            ));
        }
        let damaged =
            |e: String| format!("the MCAP file is damaged: a chunk does not decompress ({e})");
        let body: Vec<u8> = match header.compression.as_str() {
            "" => data.into_owned(),
            "zstd" => {
                zstd::bulk::decompress(&data, size as usize).map_err(|e| damaged(e.to_string()))?
            }
            "lz4" => {
                let mut out = Vec::new();
                lz4::Decoder::new(&data[..])
                    .map_err(|e| damaged(e.to_string()))?
                    .take(size + 1)
                    .read_to_end(&mut out)
                    .map_err(|e| damaged(e.to_string()))?;
                out
            }
            other => {
                return Err(format!(
                    "a chunk is compressed as `{other}`, which armcheck does not read (zstd, lz4 or none)"
                ));
            }
        };
        if body.len() as u64 != size {
            return Err(format!(
                "the MCAP file is damaged: a chunk holds {} bytes, not the {size} it says",
                body.len()
            ));
        }
        // Each record: an opcode, a little-endian u64 length, that many bytes.
        let mut rest = &body[..];
        while !rest.is_empty() {
            let len = rest
                .get(1..9)
                .map(|b| u64::from_le_bytes(b.try_into().unwrap_or([0xff; 8])))
                .ok_or("the MCAP file is damaged: a chunk ends inside a record's header")?;
            if len > (rest.len() - 9) as u64 {
                return Err(format!(
                    "the MCAP file is damaged: a record in a chunk says it is {len} bytes long, past the chunk's end"
                ));
            }
            rest = &rest[9 + len as usize..];
        }
    }
    Ok(())
}

/// A CDR payload: the encapsulation header (`00 01` little-endian, `00 00` big-endian, two
/// option bytes), then the message.
fn decode(data: &[u8]) -> Result<JointTrajectory, String> {
    if data.len() < 4 {
        return Err(format!("{} bytes, shorter than the CDR header", data.len()));
    }
    let body = &data[4..];
    let decoded = match [data[0], data[1]] {
        [0, 1] => cdr_encoding::from_bytes::<JointTrajectory, byteorder::LittleEndian>(body),
        [0, 0] => cdr_encoding::from_bytes::<JointTrajectory, byteorder::BigEndian>(body),
        other => {
            return Err(format!(
                "encapsulation {:02x} {:02x} is not plain CDR",
                other[0], other[1]
            ));
        }
    };
    decoded.map(|(m, _)| m).map_err(|e| e.to_string())
}
