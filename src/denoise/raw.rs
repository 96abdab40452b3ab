//! The identity "method": the noisy data as is (the paper's NSY).

use serde::Deserialize;

use super::{Denoiser, SegmentDetail, params_from_table};
use crate::error::Result;

/// Leaves the signal untouched; the baseline every method is compared with.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Raw {}

impl Raw {
    /// Build from a (necessarily empty) parameter table.
    pub fn from_table(table: &toml::Table, context: &str) -> Result<Self> {
        params_from_table(table, context)
    }
}

impl Denoiser for Raw {
    fn denoise_segment(&self, segment: &[f64], _fs_hz: f64) -> Result<(Vec<f64>, SegmentDetail)> {
        Ok((segment.to_vec(), SegmentDetail::None))
    }

    fn pointwise(&self) -> bool {
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rejects_parameters() {
        let mut t = toml::Table::new();
        t.insert("order".into(), toml::Value::Integer(2));
        assert!(Raw::from_table(&t, "test").is_err());
    }
}
