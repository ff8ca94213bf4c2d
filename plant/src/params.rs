//! The plant's parameters: every value of the model lives in a `params!`
//! struct (`hydraulics::params`, `vehicle::params`, `world`), each field with its
//! unit, its source (the paper's table or equation, or "proposed" with the
//! reading in model-notes.md) and its physical range. The loader, the errors and
//! the macro are `runtime::params`, shared with the ECUs' calibrations.

pub(crate) use runtime::params;
pub use runtime::params::{
    apply_table, apply_toml, line_at, parse, FieldInfo, ParamError, Range, Section,
};
