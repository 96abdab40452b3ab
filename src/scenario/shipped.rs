//! The scenarios of `scenarios/` compiled in, so the Python wheel carries them
//! (`insbench.scenario(name)`): a wheel has no repository beside it.

/// Every scenario file of `scenarios/` but the sweeps, by name (the file stem).
pub const SHIPPED: &[(&str, &str)] = &[
    (
        "paper-120s",
        include_str!("../../scenarios/paper-120s.toml"),
    ),
    (
        "paper-120s-table3",
        include_str!("../../scenarios/paper-120s-table3.toml"),
    ),
    (
        "paper-120s-zero-mean",
        include_str!("../../scenarios/paper-120s-zero-mean.toml"),
    ),
    (
        "random-120s",
        include_str!("../../scenarios/random-120s.toml"),
    ),
    (
        "tg6000-road",
        include_str!("../../scenarios/tg6000-road.toml"),
    ),
    (
        "crossbow-road",
        include_str!("../../scenarios/crossbow-road.toml"),
    ),
];

/// The text of shipped scenario `name`, or an error listing the names.
pub fn shipped(name: &str) -> crate::error::Result<&'static str> {
    let name = name.strip_suffix(".toml").unwrap_or(name);
    SHIPPED
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, t)| *t)
        .ok_or_else(|| {
            let names: Vec<&str> = SHIPPED.iter().map(|(n, _)| *n).collect();
            crate::error::Error::invalid(
                "scenario",
                "name",
                format!("no scenario `{name}`; shipped: {}", names.join(", ")),
            )
        })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    #[test]
    fn every_scenario_but_the_sweeps_is_shipped_and_parses() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
        let mut on_disk: Vec<String> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|x| x == "toml"))
            .map(|p| p.file_stem().unwrap().to_string_lossy().into_owned())
            .filter(|n| !n.starts_with("sweep-"))
            .collect();
        on_disk.sort();
        let mut names: Vec<String> = SHIPPED.iter().map(|(n, _)| n.to_string()).collect();
        names.sort();
        assert_eq!(on_disk, names);
        for (n, text) in SHIPPED {
            crate::scenario::Scenario::parse(text, &dir.join(format!("{n}.toml"))).unwrap();
        }
        let e = shipped_err("paper");
        assert!(e.contains("paper-120s-table3"), "{e}");
        assert_eq!(shipped("paper-120s.toml").unwrap(), SHIPPED[0].1);
    }

    fn shipped_err(name: &str) -> String {
        shipped(name).unwrap_err().to_string()
    }
}
