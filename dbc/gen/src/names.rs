//! Rust names for DBC names, and literals.

use crate::model::Signal;

pub(crate) fn snake(name: &str) -> String {
    let chars: Vec<char> = name.chars().collect();
    let mut out = String::new();
    for (i, &c) in chars.iter().enumerate() {
        if c == '_' {
            if !out.ends_with('_') && !out.is_empty() {
                out.push('_');
            }
            continue;
        }
        if c.is_ascii_uppercase() && i > 0 {
            let prev = chars[i - 1];
            let next_lower = chars.get(i + 1).is_some_and(|n| n.is_ascii_lowercase());
            if (prev.is_ascii_lowercase()
                || prev.is_ascii_digit()
                || (prev.is_ascii_uppercase() && next_lower))
                && !out.ends_with('_')
            {
                out.push('_');
            }
        }
        out.push(c.to_ascii_lowercase());
    }
    out
}

pub(crate) fn camel(name: &str) -> String {
    snake(name)
        .split('_')
        .filter(|p| !p.is_empty())
        .map(|p| {
            let mut c = p.chars();
            match c.next() {
                Some(f) => f.to_ascii_uppercase().to_string() + c.as_str(),
                None => String::new(),
            }
        })
        .collect()
}

pub(crate) fn variant(desc: &str) -> String {
    let cleaned: String = desc
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect();
    let v = camel(&cleaned);
    if v.chars().next().is_some_and(|c| c.is_ascii_digit()) || v.is_empty() {
        format!("V{v}")
    } else {
        v
    }
}

/// Field-name suffix per unit, so that every physical field names its unit.
pub(crate) fn unit_suffix(unit: &str) -> Option<&'static str> {
    Some(match unit {
        "" => "",
        "N" => "_n",
        "Nm" => "_nm",
        "MPa" => "_mpa",
        "km/h" => "_kmh",
        "%" => "_pct",
        "V" => "_v",
        "A" => "_a",
        "kW" => "_kw",
        "mm" => "_mm",
        "m/s^2" => "_mps2",
        "rpm" => "_rpm",
        "rad/s" => "_radps",
        "Hz" => "_hz",
        "rad" => "_rad",
        "cm^3" => "_cm3",
        _ => return None,
    })
}

pub(crate) fn field_name(s: &Signal) -> String {
    let base = snake(&s.name);
    if s.values.is_empty() {
        base + unit_suffix(&s.unit).unwrap_or("")
    } else {
        base
    }
}

pub(crate) fn f64_lit(v: f64) -> String {
    let s = format!("{v:?}");
    if s.contains('.') || s.contains('e') || s.contains("inf") || s.contains("NaN") {
        s
    } else {
        format!("{s}.0")
    }
}

pub(crate) fn esc(s: &str) -> String {
    s.replace('\\', "\\\\").replace('"', "\\\"")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dbc_names_become_rust_names() {
        assert_eq!(snake("HCU_WheelPressure"), "hcu_wheel_pressure");
        assert_eq!(snake("VCUStatus"), "vcu_status");
        assert_eq!(snake("AbsActiveFL"), "abs_active_fl");
        assert_eq!(camel("HCU_WheelPressure"), "HcuWheelPressure");
        assert_eq!(camel("AbsActiveFL"), "AbsActiveFl");
        assert_eq!(variant("Master cylinder"), "MasterCylinder");
        assert_eq!(variant("2nd"), "V2nd");
        assert_eq!(variant(""), "V");
        assert_eq!(unit_suffix("MPa"), Some("_mpa"));
        assert_eq!(unit_suffix("furlong"), None);
    }

    #[test]
    fn literals_are_floats_and_strings_are_escaped() {
        assert_eq!(f64_lit(5.0), "5.0");
        assert_eq!(f64_lit(0.005), "0.005");
        assert_eq!(f64_lit(1e20), "1e20");
        assert_eq!(esc(r#"a "b" \c"#), r#"a \"b\" \\c"#);
    }
}
