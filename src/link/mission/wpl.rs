//! The QGC WPL 110 waypoint file (what MAVProxy's `wp load` / `wp save`
//! and pymavlink's `mavwp.MAVWPLoader` read and write): a `QGC WPL 110`
//! line, then one tab-separated line per item: index, current, frame,
//! command, param1..param4, x, y, z, autocontinue.

use std::fmt::Write as _;

use super::item::MissionItem;

pub const HEADER: &str = "QGC WPL 110";

/// The file text of `items`.
pub fn write(items: &[MissionItem]) -> String {
    let mut out = format!("{HEADER}\n");
    for it in items {
        let [p1, p2, p3, p4] = it.params;
        let _ = writeln!(
            out,
            "{}\t{}\t{}\t{}\t{p1}\t{p2}\t{p3}\t{p4}\t{}\t{}\t{}\t{}",
            it.seq, it.current, it.frame, it.command, it.x, it.y, it.z, it.autocontinue
        );
    }
    out
}

/// The items of a file's text.
///
/// # Errors
/// No `QGC WPL 110` header, a line without its twelve fields, a field that
/// is not a number, or indices not 0, 1, 2, … (the message names the line).
pub fn read(text: &str) -> Result<Vec<MissionItem>, String> {
    let mut lines = text.lines().enumerate();
    match lines.next() {
        Some((_, l)) if l.trim() == HEADER => {}
        _ => return Err(format!("line 1: not a `{HEADER}` file")),
    }
    let mut items = Vec::new();
    for (i, line) in lines {
        let n = i + 1;
        if line.trim().is_empty() {
            continue;
        }
        let f: Vec<&str> = line.split_whitespace().collect();
        let [seq, current, frame, command, p1, p2, p3, p4, x, y, z, autocontinue] = f[..] else {
            return Err(format!("line {n}: {} fields, expected 12", f.len()));
        };
        let int = |s: &str, what: &str| -> Result<i64, String> {
            s.parse::<i64>()
                .or_else(|_| {
                    s.parse::<f64>()
                        .ok()
                        .filter(|v| v.fract() == 0.0 && v.abs() < 1e15)
                        .map(|v| v as i64)
                        .ok_or(())
                })
                .map_err(|()| format!("line {n}: {what} `{s}` is not an integer"))
        };
        let small = |s: &str, what: &str, max: i64| -> Result<i64, String> {
            let v = int(s, what)?;
            if (0..=max).contains(&v) {
                Ok(v)
            } else {
                Err(format!("line {n}: {what} {v} is not in 0..={max}"))
            }
        };
        let float = |s: &str, what: &str| -> Result<f32, String> {
            s.parse::<f32>()
                .map_err(|_| format!("line {n}: {what} `{s}` is not a number"))
        };
        let coord = |s: &str, what: &str| -> Result<i32, String> {
            i32::try_from(int(s, what)?)
                .map_err(|_| format!("line {n}: {what} `{s}` is out of range"))
        };
        let item = MissionItem {
            seq: small(seq, "index", i64::from(u16::MAX))? as u16,
            current: small(current, "current", 1)? as u8,
            frame: small(frame, "frame", 255)? as u8,
            command: small(command, "command", i64::from(u16::MAX))? as u16,
            params: [
                float(p1, "param1")?,
                float(p2, "param2")?,
                float(p3, "param3")?,
                float(p4, "param4")?,
            ],
            x: coord(x, "param5 (x)")?,
            y: coord(y, "param6 (y)")?,
            z: float(z, "param7 (z)")?,
            autocontinue: small(autocontinue, "autocontinue", 1)? as u8,
        };
        if usize::from(item.seq) != items.len() {
            return Err(format!(
                "line {n}: index {}, expected {}",
                item.seq,
                items.len()
            ));
        }
        items.push(item);
    }
    Ok(items)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::link::mission::item::FRAME_MISSION;
    use crate::link::mission::SEGMENT_COMMAND;

    #[test]
    fn items_survive_the_file() {
        let items = vec![
            MissionItem {
                seq: 0,
                command: SEGMENT_COMMAND,
                frame: FRAME_MISSION,
                current: 1,
                autocontinue: 1,
                params: [2.0, 3.0, 1.0, 60.0],
                x: 0,
                y: 0,
                z: 2.0,
            },
            MissionItem {
                seq: 1,
                current: 0,
                params: [0.0, 1.0, 3.25, 0.1],
                x: 1,
                z: 0.7,
                ..MissionItem {
                    seq: 0,
                    command: SEGMENT_COMMAND,
                    frame: FRAME_MISSION,
                    current: 0,
                    autocontinue: 1,
                    params: [0.0; 4],
                    x: 0,
                    y: 0,
                    z: 0.0,
                }
            },
        ];
        let text = write(&items);
        assert!(text.starts_with("QGC WPL 110\n0\t1\t2\t42900\t2\t3\t1\t60\t0\t0\t2\t1\n"));
        assert_eq!(read(&text), Ok(items));
    }

    #[test]
    fn a_bad_file_names_its_line() {
        assert!(read("QGC WPL 120\n")
            .expect_err("header")
            .starts_with("line 1"));
        let e =
            read("QGC WPL 110\n0\t1\t2\t42900\t2\t3\t1\tsixty\t0\t0\t2\t1\n").expect_err("field");
        assert!(e.starts_with("line 2: param4"), "{e}");
        let e = read("QGC WPL 110\n1\t1\t2\t42900\t2\t3\t1\t6\t0\t0\t2\t1\n").expect_err("index");
        assert!(e.contains("expected 0"), "{e}");
        let e = read("QGC WPL 110\n0\t1\t2\n").expect_err("short");
        assert!(e.contains("3 fields"), "{e}");
    }
}
