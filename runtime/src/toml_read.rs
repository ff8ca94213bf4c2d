//! Reading TOML files with errors that name the file, the line and the field:
//! the one reader of scenario, parameter and fault files (the plant and the
//! ECU binaries share it).

use toml::de::{DeTable, DeValue};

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
pub fn parse<'i>(text: &'i str, file: &str) -> Result<toml::Spanned<DeTable<'i>>, FileError> {
    DeTable::parse(text).map_err(|e| FileError {
        file: file.to_string(),
        line: e.span().map_or(0, |s| line_of(text, s.start)),
        field: String::new(),
        reason: e.message().trim().to_string(),
    })
}

/// A TOML value as a number (integers in base 10 and floats, `_` allowed).
pub fn as_number(v: &DeValue<'_>) -> Option<f64> {
    match v {
        DeValue::Float(f) => f.as_str().replace('_', "").parse().ok(),
        DeValue::Integer(i) if i.radix() == 10 => i
            .as_str()
            .replace('_', "")
            .parse::<i64>()
            .ok()
            .map(|x| x as f64),
        _ => None,
    }
}

/// Reads fields out of a parsed document, with file/line/field errors.
#[derive(Clone, Copy, Debug)]
pub struct Reader<'a> {
    /// The file's text (for line numbers).
    pub text: &'a str,
    /// The file's name as given.
    pub file: &'a str,
}

impl Reader<'_> {
    /// An error at byte `offset`.
    pub fn err(&self, offset: usize, field: &str, reason: impl Into<String>) -> FileError {
        FileError {
            file: self.file.to_string(),
            line: line_of(self.text, offset),
            field: field.to_string(),
            reason: reason.into(),
        }
    }

    /// Refuse keys not in `allowed`; `prefix` goes before the key in the error.
    pub fn check_keys(
        &self,
        t: &DeTable<'_>,
        allowed: &[&str],
        prefix: &str,
    ) -> Result<(), FileError> {
        for (k, _) in t {
            let name = k.get_ref().as_ref();
            if !allowed.contains(&name) {
                return Err(self.err(
                    k.span().start,
                    &format!("{prefix}{name}"),
                    format!("unknown key; expected one of {}", allowed.join(", ")),
                ));
            }
        }
        Ok(())
    }

    /// A sub-table, if present.
    pub fn table<'t, 'i>(
        &self,
        t: &'t DeTable<'i>,
        key: &str,
    ) -> Result<Option<&'t DeTable<'i>>, FileError> {
        match t.get(key) {
            None => Ok(None),
            Some(v) => v
                .get_ref()
                .as_table()
                .map(Some)
                .ok_or_else(|| self.err(v.span().start, key, "must be a table")),
        }
    }

    /// A finite number, if present, with its offset.
    pub fn number(
        &self,
        t: &DeTable<'_>,
        key: &str,
        path: &str,
    ) -> Result<Option<(f64, usize)>, FileError> {
        let Some(v) = t.get(key) else { return Ok(None) };
        let off = v.span().start;
        let x = as_number(v.get_ref()).ok_or_else(|| self.err(off, path, "expected a number"))?;
        if !x.is_finite() {
            return Err(self.err(off, path, format!("{x} is not a finite number")));
        }
        Ok(Some((x, off)))
    }

    /// A string, if present.
    pub fn string(
        &self,
        t: &DeTable<'_>,
        key: &str,
        path: &str,
    ) -> Result<Option<String>, FileError> {
        let Some(v) = t.get(key) else { return Ok(None) };
        v.get_ref()
            .as_str()
            .map(|s| Some(s.to_string()))
            .ok_or_else(|| self.err(v.span().start, path, "expected a string"))
    }

    /// A number from [`Reader::number`] within `[lo, hi]`, or `default` when absent.
    pub fn in_range(
        &self,
        v: Option<(f64, usize)>,
        path: &str,
        lo: f64,
        hi: f64,
        default: f64,
    ) -> Result<f64, FileError> {
        match v {
            None => Ok(default),
            Some((x, _)) if x >= lo && x <= hi => Ok(x),
            Some((x, off)) => Err(self.err(off, path, format!("{x} is outside [{lo}, {hi}]"))),
        }
    }
}
