//! A method computed outside insbench (`kind = "external"`): its de-noised samples come
//! from a file, one set per run (docs/external.md). In the engine it is the identity
//! applied to those samples instead of the noise, so it is navigated and measured by
//! the same code as every other method, and a file holding the noise itself scores as NSY.

use std::path::Path;

use super::{Compensate, Denoiser, Segmentation, raw::Raw};
use crate::error::{Error, Result};

/// The identity: the file's samples go on as they are.
pub fn build(table: &toml::Table, context: &str) -> Result<Box<dyn Denoiser>> {
    if let Some(key) = table.keys().next() {
        return Err(Error::invalid(
            context,
            format!("params.{key}"),
            "an external method takes no parameters: its samples are de-noised before insbench reads them",
        ));
    }
    Ok(Box::new(Raw::default()))
}

/// Refuse what an external entry cannot have (`context` names the method): a
/// compensation or segmentation insbench would not apply, and a missing `path`.
pub fn check_entry(
    context: &str,
    path: Option<&Path>,
    compensate: Compensate,
    segmentation: &Segmentation,
) -> Result<()> {
    if path.is_none() {
        return Err(Error::invalid(
            context,
            "path",
            "kind = \"external\" needs `path`, the file of de-noised samples (relative to the scenario file)",
        ));
    }
    if compensate != Compensate::None {
        return Err(Error::invalid(
            context,
            "compensate",
            "must be \"none\" for an external method: its samples are used as given",
        ));
    }
    if *segmentation != Segmentation::default() {
        return Err(Error::invalid(
            context,
            "segmentation",
            "an external method is segmented by whoever computed it; leave segmentation out",
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parameters_and_a_missing_path_are_refused() {
        let mut t = toml::Table::new();
        t.insert("order".into(), toml::Value::Integer(2));
        let e = build(&t, "s.toml").err().unwrap().to_string();
        assert!(e.contains("params.order"), "{e}");
        let seg = Segmentation::default();
        let e = check_entry("m", None, Compensate::None, &seg).unwrap_err();
        assert!(e.to_string().contains("`path`"), "{e}");
        let p = Some(Path::new("x.parquet"));
        assert!(check_entry("m", p, Compensate::Nav, &seg).is_err());
        assert!(check_entry("m", p, Compensate::None, &Segmentation::every(15.0)).is_err());
        assert!(check_entry("m", p, Compensate::None, &seg).is_ok());
    }
}
