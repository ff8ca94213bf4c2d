//! Reading TOML files with errors that name the file, the line and the field:
//! the one reader of scenario, parameter, fault and sweep files (the plant and
//! the ECU binaries share it).
//!
//! A file is parsed once into a [`Doc`]; each reader takes the typed view it
//! needs with [`Doc::read`] (serde, `deny_unknown_fields` where the reader owns
//! the whole table), then checks meaning (ranges, cross-field rules) with the
//! spans the view kept ([`toml::Spanned`]).

use std::io::Read as _;

use serde::Deserialize;
use toml::de::{DeTable, DeValue};
use toml::Spanned;

/// The largest scenario, parameter, fault or sweep file read, bytes (the largest of
/// `scenarios/` is a few kB): a larger one is refused before it is read, so that
/// `--params /dev/zero` is one sentence, not an exhausted memory.
pub const MAX_FILE_BYTES: u64 = 1 << 20;

/// Read a text of at most `max` bytes from `r` (an opened file); a larger one (or an
/// endless one, as a device) is refused once `max + 1` bytes have been read. The error
/// is one sentence. (The node libraries open no file: the binaries open it.)
pub fn read_capped(r: impl std::io::Read, max: u64) -> Result<String, String> {
    let mut buf = Vec::new();
    r.take(max + 1)
        .read_to_end(&mut buf)
        .map_err(|e| e.to_string())?;
    if buf.len() as u64 > max {
        return Err(format!(
            "larger than {max} bytes: not a file of this kind (refused unread)"
        ));
    }
    String::from_utf8(buf).map_err(|_| "not UTF-8 text".to_string())
}

/// A file that cannot be used: where and why.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FileError {
    /// File name as given.
    pub file: String,
    /// 1-based line (0 when unknown).
    pub line: usize,
    /// Dotted key, e.g. `outlet_valve.seat_diameter_m` (empty for syntax errors).
    pub field: String,
    /// What is wrong, one sentence.
    pub reason: String,
}

impl core::fmt::Display for FileError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        if self.field.is_empty() {
            write!(f, "{}:{}: {}", self.file, self.line, self.reason)
        } else {
            write!(
                f,
                "{}:{}: {}: {}",
                self.file, self.line, self.field, self.reason
            )
        }
    }
}

impl std::error::Error for FileError {}

/// 1-based line of a byte offset.
pub fn line_of(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())]
        .bytes()
        .filter(|&b| b == b'\n')
        .count()
        + 1
}

/// Parse a TOML text, or say where it is broken.
pub fn parse<'i>(text: &'i str, file: &str) -> Result<Spanned<DeTable<'i>>, FileError> {
    DeTable::parse(text).map_err(|e| FileError {
        file: file.to_string(),
        line: e.span().map_or(0, |s| line_of(text, s.start)),
        field: String::new(),
        reason: e.message().trim().to_string(),
    })
}

/// A TOML value as a number: a float, or an integer in any base (`_` allowed);
/// anything else is an error that says what was found.
pub fn number(v: &DeValue<'_>) -> Result<f64, String> {
    let parse = |s: &str, radix: u32| -> Result<f64, String> {
        let clean: String = s.chars().filter(|&c| c != '_').collect();
        let clean = clean.trim_start_matches('+');
        if radix == 10 {
            clean
                .parse::<f64>()
                .map_err(|_| format!("{s} is not a number"))
        } else {
            let digits = clean.get(2..).unwrap_or("");
            i64::from_str_radix(digits, radix)
                .map(|i| i as f64)
                .map_err(|_| format!("{s} is not a number"))
        }
    };
    match v {
        DeValue::Float(f) => parse(f.as_str(), 10),
        DeValue::Integer(i) => parse(i.as_str(), i.radix()),
        DeValue::String(s) => Err(format!(
            "expected a number, found the string {:?}",
            s.as_ref()
        )),
        DeValue::Boolean(b) => Err(format!("expected a number, found {b}")),
        DeValue::Datetime(_) => Err("expected a number, found a date".into()),
        DeValue::Array(_) => Err("expected a number, found an array".into()),
        DeValue::Table(_) => Err("expected a number, found a table".into()),
    }
}

/// A parsed TOML file: its text, its name and its tables.
#[derive(Clone, Debug)]
pub struct Doc<'i> {
    text: &'i str,
    file: String,
    root: Spanned<DeTable<'i>>,
}

impl<'i> Doc<'i> {
    /// Parse `text`; `file` names it in errors.
    pub fn parse(text: &'i str, file: &str) -> Result<Doc<'i>, FileError> {
        Ok(Doc {
            text,
            file: file.to_string(),
            root: parse(text, file)?,
        })
    }

    /// The file's text.
    pub fn text(&self) -> &'i str {
        self.text
    }

    /// The file's name as given.
    pub fn file(&self) -> &str {
        &self.file
    }

    /// The top-level table.
    pub fn table(&self) -> &DeTable<'i> {
        self.root.get_ref()
    }

    /// The value at a path of keys, if there is one.
    pub fn get(&self, path: &[&str]) -> Option<&Spanned<DeValue<'i>>> {
        let (first, rest) = path.split_first()?;
        let mut v = self.table().get(*first)?;
        for k in rest {
            v = v.get_ref().as_table()?.get(*k)?;
        }
        Some(v)
    }

    /// A finite number at a path of keys, if there is one (not range-checked).
    pub fn number(&self, path: &[&str]) -> Option<f64> {
        self.get(path)
            .and_then(|v| number(v.get_ref()).ok())
            .filter(|x| x.is_finite())
    }

    /// The typed view `T` of the file. A type error, a missing field or an unknown
    /// key (in a `deny_unknown_fields` table) is reported at its line with the
    /// field's dotted path (`fault[2].at_s`).
    pub fn read<T: Deserialize<'i>>(&self) -> Result<T, FileError> {
        T::deserialize(toml::de::Deserializer::from(self.root.clone())).map_err(|e| {
            let span = e.span().unwrap_or(0..0);
            let offset = span.start;
            // An error on the whole file (a missing top-level field) has no path.
            let mut field = if span == self.root.span() {
                String::new()
            } else {
                path_at(self.table(), offset)
            };
            let reason = plain(e.message(), &mut field);
            FileError {
                file: self.file.clone(),
                line: line_of(self.text, offset),
                field,
                reason,
            }
        })
    }

    /// An error at byte `offset`.
    pub fn err(&self, offset: usize, field: &str, reason: impl Into<String>) -> FileError {
        FileError {
            file: self.file.clone(),
            line: line_of(self.text, offset),
            field: field.to_string(),
            reason: reason.into(),
        }
    }

    /// An error at a spanned value.
    pub fn err_at<T>(&self, at: &Spanned<T>, field: &str, reason: impl Into<String>) -> FileError {
        self.err(at.span().start, field, reason)
    }

    /// A finite number, if given.
    pub fn finite(&self, v: Option<&Spanned<f64>>, path: &str) -> Result<Option<f64>, FileError> {
        match v {
            None => Ok(None),
            Some(x) if x.get_ref().is_finite() => Ok(Some(*x.get_ref())),
            Some(x) => Err(self.err_at(x, path, format!("{} is not a finite number", x.get_ref()))),
        }
    }

    /// A number within `[lo, hi]`, or `default` when absent.
    pub fn in_range(
        &self,
        v: Option<&Spanned<f64>>,
        path: &str,
        lo: f64,
        hi: f64,
        default: f64,
    ) -> Result<f64, FileError> {
        match (self.finite(v, path)?, v) {
            (Some(x), Some(at)) if !(lo..=hi).contains(&x) => {
                Err(self.err_at(at, path, format!("{x} is outside [{lo}, {hi}]")))
            }
            (Some(x), _) => Ok(x),
            (None, _) => Ok(default),
        }
    }
}

/// The dotted path (`run.seed`, `fault[1].node`) of the deepest key, value or
/// array element at byte `offset` (a table's span is its header's).
pub fn path_at(t: &DeTable<'_>, offset: usize) -> String {
    table_path(t, offset).unwrap_or_default()
}

fn inside(s: core::ops::Range<usize>, offset: usize) -> bool {
    s.start <= offset && offset < s.end.max(s.start + 1)
}

fn table_path(t: &DeTable<'_>, offset: usize) -> Option<String> {
    t.iter().find_map(|(k, v)| {
        let key = k.get_ref();
        match value_path(v, offset) {
            Some(rest) => Some(format!("{key}{rest}")),
            None => (inside(k.span(), offset) || inside(v.span(), offset)).then(|| key.to_string()),
        }
    })
}

/// The path below a value (`.key`, `[i]`, …) to `offset`, if it lies inside.
fn value_path(v: &Spanned<DeValue<'_>>, offset: usize) -> Option<String> {
    match v.get_ref() {
        DeValue::Table(t) => table_path(t, offset).map(|p| format!(".{p}")),
        DeValue::Array(a) => a
            .iter()
            .enumerate()
            .find_map(|(i, e)| match value_path(e, offset) {
                Some(rest) => Some(format!("[{i}]{rest}")),
                None => inside(e.span(), offset).then(|| format!("[{i}]")),
            }),
        _ => None,
    }
}

/// serde's message in this project's words; a missing field's name joins `field`.
fn plain(message: &str, field: &mut String) -> String {
    let message = message.trim();
    let names = |list: &str| list.replace('`', "");
    if let Some(rest) = message.strip_prefix("missing field `") {
        let name = rest.trim_end_matches('`');
        if !field.is_empty() {
            field.push('.');
        }
        field.push_str(name);
        return "missing".into();
    }
    if let Some(rest) = message.strip_prefix("unknown field `") {
        return match rest.split_once(", expected ") {
            Some((_, list)) => format!("unknown key; expected {}", names(list)),
            None => "unknown key".into(),
        };
    }
    if let Some(rest) = message.strip_prefix("unknown variant `") {
        let (name, list) = rest.split_once("`, expected ").unwrap_or((rest, ""));
        return format!("{name:?} is not one of {}", names(list));
    }
    if let Some(rest) = message.strip_prefix("invalid type: ") {
        let (found, want) = rest
            .split_once(", expected ")
            .unwrap_or((rest, "another type"));
        let want = match want {
            "f64" | "f32" => "a number",
            "a boolean" => "true or false",
            "a sequence" => "an array",
            "a map" => "a table",
            w if w.starts_with("struct ") => "a table",
            w => w,
        };
        return format!("expected {want}, found {found}");
    }
    message.to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_endless_or_oversized_file_is_refused_unread() {
        let e = read_capped(std::io::repeat(0), MAX_FILE_BYTES).expect_err("endless");
        assert_eq!(
            e,
            format!("larger than {MAX_FILE_BYTES} bytes: not a file of this kind (refused unread)")
        );
        assert_eq!(read_capped(&b"a = 1\n"[..], 6).as_deref(), Ok("a = 1\n"));
        assert!(read_capped(&b"a = 1\n"[..], 5).is_err(), "one byte over");
        assert_eq!(
            read_capped(&[0xFFu8][..], 5),
            Err("not UTF-8 text".to_string())
        );
    }

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)]
    struct File {
        name: String,
        run: Option<Run>,
        #[serde(default)]
        fault: Vec<Entry>,
    }

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)]
    struct Run {
        max_time_s: Option<Spanned<f64>>,
        hold: Option<bool>,
    }

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)]
    struct Entry {
        node: String,
        at_s: f64,
    }

    fn read(text: &str) -> Result<File, String> {
        Doc::parse(text, "t.toml")
            .and_then(|d| d.read::<File>())
            .map_err(|e| e.to_string())
    }

    #[test]
    fn serde_errors_name_line_and_field() {
        for (text, want) in [
            ("name = \"x\"\ncolour = 1\n", "t.toml:2: colour: unknown key; expected one of name, run, fault"),
            ("\n[run]\nmax_time_s = 1\n", "t.toml:1: name: missing"),
            ("name = \"x\"\n[run]\n\nmax_time_s = \"7\"\n", "t.toml:4: run.max_time_s: expected a number, found string \"7\""),
            ("name = \"x\"\n[run]\nhold = 1\n", "t.toml:3: run.hold: expected true or false, found integer `1`"),
            ("name = \"x\"\n[run]\nspeed = 1\n", "t.toml:3: run.speed: unknown key; expected max_time_s or hold"),
            ("name = \"x\"\n[[fault]]\nnode = \"VCU\"\nat_s = 1\n[[fault]]\nnode = \"HCU\"\nat_s = true\n", "t.toml:7: fault[1].at_s: expected a number, found boolean `true`"),
            ("name = \"x\"\n[[fault]]\nnode = \"VCU\"\nat_s = 1\n[[fault]]\nnode = \"HCU\"\ncolour = 1\n", "t.toml:7: fault[1].colour: unknown key; expected node or at_s"),
            ("name = \"x\"\n[[fault]]\nnode = \"VCU\"\n", "fault[0].at_s: missing"),
            ("name = 3\n", "t.toml:1: name: expected a string, found integer `3`"),
            ("name = \"x\"\nrun = 3\n", "t.toml:2: run: expected a table, found integer `3`"),
        ] {
            let e = read(text).expect_err(text);
            assert!(e.contains(want), "{text:?}\n  got:  {e}\n  want: {want}");
        }
        let f = read("name = \"x\"\n[run]\nmax_time_s = 12\n").expect("integers are numbers");
        assert_eq!(
            f.run.and_then(|r| r.max_time_s).map(|x| *x.get_ref()),
            Some(12.0)
        );
    }

    #[test]
    fn ranges_and_finiteness_are_checked_at_the_value() {
        let d = Doc::parse("a = 1\n\nb = nan\nc = 3.5\n", "t.toml").expect("parses");
        #[derive(Deserialize)]
        struct V {
            a: Spanned<f64>,
            b: Spanned<f64>,
            c: Spanned<f64>,
        }
        let v: V = d.read().expect("reads");
        assert_eq!(d.in_range(Some(&v.a), "a", 0.0, 2.0, 9.0), Ok(1.0));
        assert_eq!(d.in_range(None, "a", 0.0, 2.0, 9.0), Ok(9.0));
        let e = d.in_range(Some(&v.b), "b", 0.0, 2.0, 9.0).expect_err("NaN");
        assert_eq!(e.to_string(), "t.toml:3: b: NaN is not a finite number");
        let e = d.in_range(Some(&v.c), "c", 0.0, 2.0, 9.0).expect_err("3.5");
        assert_eq!(e.to_string(), "t.toml:4: c: 3.5 is outside [0, 2]");
        assert_eq!(d.number(&["c"]), Some(3.5));
        assert_eq!(d.number(&["b"]), None);
    }
}
