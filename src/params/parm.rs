//! The ArduPilot/MAVProxy `.parm` format: one `NAME VALUE` per line (a comma
//! or tabs may separate them), `#` starts a comment, blank lines are ignored.
//! Files written here load in MAVProxy with `param load FILE`.

use std::fmt;
use std::io::Write;
use std::path::{Path, PathBuf};

use super::{ParamError, ParamSet};

/// A bad `.parm` file: where (`origin:line`) and why.
#[derive(Debug, Clone, PartialEq)]
pub struct ParmError {
    pub origin: String,
    /// 1-based line number; 0 when the file could not be read at all.
    pub line: usize,
    pub kind: ParmErrorKind,
}

#[derive(Debug, Clone, PartialEq)]
pub enum ParmErrorKind {
    Io(String),
    Syntax(String),
    BadNumber(String),
    Duplicate(String),
    Invalid(ParamError),
}

impl fmt::Display for ParmErrorKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ParmErrorKind::Io(e) => write!(f, "cannot read: {e}"),
            ParmErrorKind::Syntax(line) => {
                write!(f, "expected `NAME VALUE`, found `{line}`")
            }
            ParmErrorKind::BadNumber(v) => write!(f, "`{v}` is not a number"),
            ParmErrorKind::Duplicate(n) => write!(f, "{n} is set twice"),
            ParmErrorKind::Invalid(e) => write!(f, "{e}"),
        }
    }
}

impl fmt::Display for ParmError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.line == 0 {
            write!(f, "{}: {}", self.origin, self.kind)
        } else {
            write!(f, "{}:{}: {}", self.origin, self.line, self.kind)
        }
    }
}

impl std::error::Error for ParmError {}

/// One `NAME VALUE` entry with its line number.
#[derive(Debug, Clone, PartialEq)]
pub struct ParmEntry {
    pub line: usize,
    pub name: String,
    pub value: f32,
}

/// Parse `.parm` text into entries; names and ranges are not checked here.
///
/// # Errors
/// The first malformed or duplicated line.
pub fn parse(text: &str, origin: &str) -> Result<Vec<ParmEntry>, ParmError> {
    let mut entries: Vec<ParmEntry> = Vec::new();
    let err = |line: usize, kind| ParmError {
        origin: origin.to_string(),
        line,
        kind,
    };
    for (i, raw) in text.lines().enumerate() {
        let line_no = i + 1;
        let content = raw.split('#').next().unwrap_or("").trim();
        if content.is_empty() {
            continue;
        }
        let fields: Vec<&str> = content
            .split(|c: char| c == ',' || c.is_whitespace())
            .filter(|f| !f.is_empty())
            .collect();
        let [name, value] = fields.as_slice() else {
            return Err(err(line_no, ParmErrorKind::Syntax(content.to_string())));
        };
        let value: f32 = value
            .parse()
            .map_err(|_| err(line_no, ParmErrorKind::BadNumber(value.to_string())))?;
        if entries.iter().any(|e| e.name == *name) {
            return Err(err(line_no, ParmErrorKind::Duplicate(name.to_string())));
        }
        entries.push(ParmEntry {
            line: line_no,
            name: name.to_string(),
            value,
        });
    }
    Ok(entries)
}

/// What a `.parm` name the table does not know does to the file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum UnknownNames {
    /// Skipped with a warning naming file, line and name (as ArduPilot
    /// does): renaming or retiring a parameter does not break saved files.
    Skip,
    /// The file is refused (`--strict`).
    Refuse,
}

/// A line skipped because the table does not know its name.
#[derive(Debug, Clone, PartialEq)]
pub struct SkippedName {
    pub origin: String,
    pub line: usize,
    pub name: String,
}

impl fmt::Display for SkippedName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}:{}: unknown parameter {} skipped",
            self.origin,
            self.line,
            crate::link::log::escaped(&self.name)
        )
    }
}

impl ParamSet {
    /// Apply `.parm` text on top of this set, refusing unknown names.
    /// All-or-nothing: on error the set is unchanged.
    ///
    /// # Errors
    /// Syntax errors, unknown names and out-of-range values, with the line.
    pub fn apply_parm_text(&mut self, text: &str, origin: &str) -> Result<(), ParmError> {
        self.apply_parm_text_with(text, origin, UnknownNames::Refuse)
            .map(|_| ())
    }

    /// Apply `.parm` text on top of this set; unknown names as `unknown`
    /// says. All-or-nothing: on error the set is unchanged. Returns the
    /// lines skipped.
    ///
    /// # Errors
    /// Syntax errors, out-of-range values and (with [`UnknownNames::Refuse`])
    /// unknown names, with the line.
    pub fn apply_parm_text_with(
        &mut self,
        text: &str,
        origin: &str,
        unknown: UnknownNames,
    ) -> Result<Vec<SkippedName>, ParmError> {
        let entries = parse(text, origin)?;
        let mut next = self.clone();
        let mut skipped = Vec::new();
        for e in entries {
            match next.set(&e.name, e.value) {
                Ok(_) => {}
                Err(ParamError::Unknown(_)) if unknown == UnknownNames::Skip => {
                    skipped.push(SkippedName {
                        origin: origin.to_string(),
                        line: e.line,
                        name: e.name,
                    });
                }
                Err(kind) => {
                    return Err(ParmError {
                        origin: origin.to_string(),
                        line: e.line,
                        kind: ParmErrorKind::Invalid(kind),
                    })
                }
            }
        }
        *self = next;
        Ok(skipped)
    }

    /// Defaults overridden by the file at `path`; unknown names skipped,
    /// each with a WARN line naming file, line and name.
    ///
    /// # Errors
    /// The file cannot be read, or a line is bad (see [`Self::apply_parm_text`]).
    pub fn load_parm(path: &Path) -> Result<ParamSet, ParmError> {
        let (set, skipped) = Self::load_parm_with(path, UnknownNames::Skip)?;
        for s in skipped {
            tracing::warn!("{s}");
        }
        Ok(set)
    }

    /// Defaults overridden by the file at `path`, and the lines skipped.
    ///
    /// # Errors
    /// As [`Self::apply_parm_text_with`], or the file cannot be read.
    pub fn load_parm_with(
        path: &Path,
        unknown: UnknownNames,
    ) -> Result<(ParamSet, Vec<SkippedName>), ParmError> {
        let origin = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| ParmError {
            origin: origin.clone(),
            line: 0,
            kind: ParmErrorKind::Io(e.to_string()),
        })?;
        let mut set = ParamSet::defaults();
        let skipped = set.apply_parm_text_with(&text, &origin, unknown)?;
        Ok((set, skipped))
    }

    /// Every parameter as `.parm` text, one per line with its units and
    /// description as a comment. Values are written with enough digits to
    /// read back bit-identical.
    pub fn to_parm_text(&self) -> String {
        let mut out = String::from("# backstep parameters (NAME VALUE); load with `param load`\n");
        for (_, spec, value) in self.iter() {
            out.push_str(&format!(
                "{:<16} {:<14} # {} [{}]\n",
                spec.name,
                format_value(value),
                spec.description,
                spec.units
            ));
        }
        out
    }

    /// Write [`Self::to_parm_text`] atomically: a temporary file in the same
    /// directory, flushed and synced, then renamed over `path`.
    ///
    /// # Errors
    /// Any I/O failure; `path` is untouched then.
    pub fn save_parm_atomic(&self, path: &Path) -> std::io::Result<()> {
        let (dir, name) = temp_name(path, std::process::id());
        let tmp = dir.join(name);
        let result = (|| {
            let mut f = std::fs::File::create(&tmp)?;
            f.write_all(self.to_parm_text().as_bytes())?;
            f.sync_all()?;
            std::fs::rename(&tmp, path)
        })();
        if result.is_err() {
            let _ = std::fs::remove_file(&tmp);
        }
        result
    }
}

/// The temporary file [`ParamSet::save_parm_atomic`] writes for `path` in
/// process `pid`, as (directory, file name).
fn temp_name(path: &Path, pid: u32) -> (PathBuf, String) {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let file_name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "params.parm".to_string());
    (dir, format!(".{file_name}.tmp{pid}"))
}

/// Removes the temporary files of [`ParamSet::save_parm_atomic`] for
/// `path` that writers killed mid-save (kill -9, power loss) left behind:
/// those of processes that no longer run (on Linux, no `/proc/PID`;
/// elsewhere every process but this one). The `.parm` itself is never
/// touched: the rename either happened or did not. Returns what was
/// removed.
pub fn remove_stale_temp_files(path: &Path) -> Vec<PathBuf> {
    let own = std::process::id();
    let (dir, own_name) = temp_name(path, own);
    let prefix = own_name.trim_end_matches(char::is_numeric).to_string();
    let proc_fs = Path::new("/proc/self").exists();
    let Ok(entries) = std::fs::read_dir(&dir) else {
        return Vec::new();
    };
    let mut removed = Vec::new();
    for entry in entries.flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        let Some(pid) = name
            .strip_prefix(&prefix)
            .and_then(|p| p.parse::<u32>().ok())
        else {
            continue;
        };
        let running = pid == own || (proc_fs && Path::new("/proc").join(pid.to_string()).exists());
        if !running && std::fs::remove_file(entry.path()).is_ok() {
            removed.push(entry.path());
        }
    }
    removed
}

/// Shortest text that parses back to the same f32.
fn format_value(v: f32) -> String {
    // Rust's `Display` for floats is the shortest round-tripping form.
    format!("{v}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_is_bit_identical() {
        let mut p = ParamSet::defaults();
        p.set("BS_C_ALPHA", 7.123_456_7).unwrap();
        p.set("OBS_EPS", 0.001).unwrap();
        p.set("LOOP_HZ", 10000.0).unwrap();
        let text = p.to_parm_text();
        let mut q = ParamSet::defaults();
        q.apply_parm_text(&text, "mem").unwrap();
        assert_eq!(p, q);
    }

    #[test]
    fn mavproxy_and_mission_planner_styles_parse() {
        let text = "# comment\n\nBS_C_ALPHA 12\nBS_C_BETA,9.5\nBS_C_PS\t3 # trailing\n";
        let e = parse(text, "x").unwrap();
        assert_eq!(e.len(), 3);
        assert_eq!(
            (e[0].line, e[0].name.as_str(), e[0].value),
            (3, "BS_C_ALPHA", 12.0)
        );
        assert_eq!((e[1].line, e[1].value), (4, 9.5));
        assert_eq!((e[2].line, e[2].value), (5, 3.0));
    }

    #[test]
    fn bad_lines_name_their_line() {
        let mut p = ParamSet::defaults();
        let cases = [
            ("BS_C_ALPHA 5\nBS_C_BETA\n", 2),
            ("BS_C_ALPHA 5\n\nBS_C_BETA abc\n", 3),
            ("NOT_A_PARAM 1\n", 1),
            ("# x\nBS_C_ALPHA 1e9\n", 2),
            ("BS_C_ALPHA 5\nBS_C_ALPHA 6\n", 2),
            ("OBS_EPS nan\n", 1),
        ];
        for (text, line) in cases {
            let before = p.clone();
            let err = p.apply_parm_text(text, "f.parm").unwrap_err();
            assert_eq!(err.line, line, "{text:?} -> {err}");
            assert!(err.to_string().starts_with(&format!("f.parm:{line}:")));
            assert_eq!(p, before, "a bad file must not change the set");
        }
    }

    #[test]
    fn atomic_save_then_load() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t.parm");
        let mut p = ParamSet::defaults();
        p.set("BS_KAPPA", 0.5).unwrap();
        p.save_parm_atomic(&path).unwrap();
        let q = ParamSet::load_parm(&path).unwrap();
        assert_eq!(p, q);
        let leftovers: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
        assert_eq!(leftovers.len(), 1, "temporary file left behind");
    }

    #[test]
    fn a_name_the_table_does_not_know_is_skipped_with_file_line_and_name() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("old.parm");
        std::fs::write(&path, "BS_C_ALPHA 5\nRETIRED_P 1\n").unwrap();
        let mut loaded = None;
        let log = crate::link::log::captured(|| loaded = Some(ParamSet::load_parm(&path)));
        let p = loaded
            .unwrap()
            .expect("a retired name does not refuse the file");
        assert_eq!(p.get("BS_C_ALPHA"), Some(5.0));
        let line = log
            .lines()
            .find(|l| l.contains("RETIRED_P"))
            .unwrap_or_else(|| panic!("no warning naming RETIRED_P: {log:?}"));
        assert!(line.contains("WARN"), "{line}");
        assert!(line.contains(&format!("{}:2", path.display())), "{line}");
    }

    #[test]
    fn strict_loading_refuses_a_name_the_table_does_not_know() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("old.parm");
        std::fs::write(&path, "BS_C_ALPHA 5\nRETIRED_P 1\n").unwrap();
        let err = ParamSet::load_parm_with(&path, UnknownNames::Refuse).unwrap_err();
        assert_eq!(err.line, 2);
        assert!(matches!(
            err.kind,
            ParmErrorKind::Invalid(ParamError::Unknown(_))
        ));
        let (_, skipped) = ParamSet::load_parm_with(&path, UnknownNames::Skip).unwrap();
        assert_eq!(skipped.len(), 1);
        assert_eq!(
            (skipped[0].line, skipped[0].name.as_str()),
            (2, "RETIRED_P")
        );
    }

    #[test]
    fn unreadable_file_is_reported_not_defaulted() {
        let err = ParamSet::load_parm(Path::new("/nonexistent/x.parm")).unwrap_err();
        assert_eq!(err.line, 0);
        assert!(matches!(err.kind, ParmErrorKind::Io(_)));
    }
}
