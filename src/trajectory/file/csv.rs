//! CSV trajectories: a header row, then one row per point, SI units.
//!
//! Columns, in any order: `time` (s, the point's `time_from_start`); per joint, its position
//! named by the joint's name (or `NAME.position`); optionally `NAME.velocity` and
//! `NAME.acceleration`. Velocity (acceleration) columns are given for every joint or for
//! none; on a row they are all filled (the point has velocities) or all empty (it has not).
//! Read by the `csv` crate; every error names the row's line.

use std::path::Path;

use crate::trajectory::file::{FileError, RawPoint, RawTrajectory};

/// What a column holds.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Field {
    Position,
    Velocity,
    Acceleration,
}

/// Parses a CSV trajectory file.
pub fn parse(bytes: &[u8], path: &Path) -> Result<RawTrajectory, FileError> {
    let mut reader = ::csv::ReaderBuilder::new()
        .has_headers(true)
        .trim(::csv::Trim::Headers)
        .flexible(false)
        .from_reader(bytes);
    let located = |e: &::csv::Error| {
        let line = e.position().map_or(0, |p| p.line() as usize);
        let message = match e.kind() {
            ::csv::ErrorKind::UnequalLengths {
                expected_len, len, ..
            } => format!("the row has {len} fields but the header {expected_len}"),
            ::csv::ErrorKind::Utf8 { .. } => "the row is not UTF-8 text".to_string(),
            _ => format!("not CSV: {e}"),
        };
        FileError::whole(path, message).at_line(line)
    };
    let header = reader.headers().map_err(|e| located(&e))?.clone();
    let mut time_column = None;
    let mut names: Vec<String> = Vec::new();
    // Per column: (joint index, field), or None for `time`.
    let mut columns: Vec<Option<(usize, Field)>> = Vec::with_capacity(header.len());
    for (c, title) in header.iter().enumerate() {
        if title == "time" {
            if time_column.replace(c).is_some() {
                return Err(FileError::whole(path, "the header names `time` twice").at_line(1));
            }
            columns.push(None);
            continue;
        }
        let (name, field) = match title.rsplit_once('.') {
            Some((n, "position")) => (n, Field::Position),
            Some((n, "velocity")) => (n, Field::Velocity),
            Some((n, "acceleration")) => (n, Field::Acceleration),
            _ => (title, Field::Position),
        };
        if name.is_empty() {
            return Err(FileError::whole(
                path,
                format!("column {} has no joint name in its title `{title}`", c + 1),
            )
            .at_line(1));
        }
        let j = match names.iter().position(|n| n == name) {
            Some(j) => j,
            None => {
                names.push(name.to_string());
                names.len() - 1
            }
        };
        if columns.contains(&Some((j, field))) {
            return Err(FileError {
                joint: Some(name.to_string()),
                ..FileError::whole(path, format!("the header has column `{title}` twice"))
                    .at_line(1)
            });
        }
        columns.push(Some((j, field)));
    }
    let Some(time_column) = time_column else {
        return Err(FileError::whole(
            path,
            "the header has no `time` column (the time_from_start of each row, s)",
        )
        .at_line(1));
    };
    let has = |field: Field, j: usize| columns.contains(&Some((j, field)));
    for (j, name) in names.iter().enumerate() {
        for field in [Field::Position, Field::Velocity, Field::Acceleration] {
            let any = (0..names.len()).any(|k| has(field, k));
            if any && !has(field, j) {
                let what = match field {
                    Field::Position => "position",
                    Field::Velocity => "velocity",
                    Field::Acceleration => "acceleration",
                };
                return Err(FileError {
                    joint: Some(name.clone()),
                    ..FileError::whole(
                        path,
                        format!(
                            "the header has {what} columns but none for this joint (`{name}{}`): give them for every joint or for none",
                            if field == Field::Position { "" } else { if what == "velocity" { ".velocity" } else { ".acceleration" } }
                        ),
                    )
                    .at_line(1)
                });
            }
        }
    }
    let nj = names.len();
    let mut points = Vec::new();
    // Rows as bytes: each cell is checked as UTF-8 and trimmed on its own (a whole-record
    // StringRecord with Trim::All costs a third of the read).
    let mut record = ::csv::ByteRecord::new();
    loop {
        match reader.read_byte_record(&mut record) {
            Ok(false) => break,
            Ok(true) => {}
            Err(e) => return Err(located(&e)),
        }
        let line = record.position().map_or(0, |p| p.line() as usize);
        let k = points.len();
        if k >= crate::bounds::MAX_TRAJECTORY_POINTS {
            return Err(FileError::whole(
                path,
                format!(
                    "more than the {} points armcheck validates",
                    crate::bounds::MAX_TRAJECTORY_POINTS
                ),
            )
            .at_line(line));
        }
        let at = |c: usize, message: String| FileError {
            file: path.to_path_buf(),
            line,
            point: Some(k),
            joint: columns[c].map(|(j, _)| names[j].clone()),
            message,
        };
        let number = |c: usize| -> Result<Option<f64>, FileError> {
            let cell = std::str::from_utf8(record[c].trim_ascii()).map_err(|_| {
                at(
                    c,
                    format!("column `{}`: the cell is not UTF-8 text", &header[c]),
                )
            })?;
            if cell.is_empty() {
                return Ok(None);
            }
            cell.parse::<f64>().map(Some).map_err(|_| {
                at(
                    c,
                    format!(
                        "column `{}`: `{}` is not a number",
                        &header[c],
                        cell.chars().take(40).collect::<String>()
                    ),
                )
            })
        };
        let time = number(time_column)?
            .ok_or_else(|| at(time_column, "the `time` cell is empty".into()))?;
        let mut p = RawPoint {
            line,
            time,
            positions: vec![f64::NAN; nj],
            velocities: Vec::new(),
            accelerations: Vec::new(),
        };
        let (mut vel, mut acc) = (vec![None; nj], vec![None; nj]);
        for (c, col) in columns.iter().enumerate() {
            let Some((j, field)) = *col else { continue };
            let value = number(c)?;
            match field {
                Field::Position => {
                    p.positions[j] = value.ok_or_else(|| {
                        at(c, format!("column `{}`: the position is empty", &header[c]))
                    })?;
                }
                Field::Velocity => vel[j] = Some(value),
                Field::Acceleration => acc[j] = Some(value),
            }
        }
        for (field, cells, out) in [
            ("velocity", &vel, &mut p.velocities),
            ("acceleration", &acc, &mut p.accelerations),
        ] {
            if cells.iter().all(Option::is_none) {
                continue;
            }
            let filled = cells.iter().filter(|c| matches!(c, Some(Some(_)))).count();
            if filled == 0 {
                continue;
            }
            if filled < nj {
                let j = cells
                    .iter()
                    .position(|c| !matches!(c, Some(Some(_))))
                    .unwrap_or(0);
                return Err(FileError {
                    file: path.to_path_buf(),
                    line,
                    point: Some(k),
                    joint: Some(names[j].clone()),
                    message: format!(
                        "the {field} cell is empty while other joints' are not: fill every joint's {field} on a row, or none"
                    ),
                });
            }
            *out = cells
                .iter()
                .map(|c| c.flatten().unwrap_or(f64::NAN))
                .collect();
        }
        points.push(p);
    }
    Ok(RawTrajectory {
        names,
        names_line: 1,
        points,
    })
}
