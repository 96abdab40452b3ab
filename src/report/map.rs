//! The reproduction map: a heatmap of every sweep setting (rows) against
//! every de-noiser variant (columns), coloured by the median improvement of
//! the max horizontal error over the baseline, with the cells where the
//! paper's Table 3 pattern holds (FOS ≥ 80 % while WDN with the same
//! compensation stays ≤ 10 %) framed and starred (docs/reproduction.md).

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::style::{DrawResult, FONT, Plot, render};
use crate::error::Result;
use crate::io::{Column, Table};

/// FOS at or above this median improvement (%) is the paper's FOS row (86.4 %).
pub const FOS_AT_LEAST_PCT: f64 = 80.0;
/// WDN at or below this median improvement (%) is the paper's WDN row (5.6 %).
pub const WDN_AT_MOST_PCT: f64 = 10.0;

/// The map's cells.
#[derive(Debug, Clone, PartialEq)]
pub struct Map {
    /// Figure title.
    pub title: String,
    /// Row labels (sweep settings).
    pub rows: Vec<String>,
    /// Column labels (method variants).
    pub cols: Vec<String>,
    /// Median improvement (%) per [row][col].
    pub values: Vec<Vec<Option<f64>>>,
    /// Where Table 3's pattern holds, per [row][col].
    pub marks: Vec<Vec<bool>>,
}

fn strs(t: &Table, name: &str) -> Vec<String> {
    match t.column(name) {
        Some(Column::Str(v)) => v.clone(),
        _ => Vec::new(),
    }
}

fn param_of<'a>(params: &'a str, key: &str) -> Option<&'a str> {
    params
        .split(' ')
        .find_map(|p| p.strip_prefix(key).and_then(|r| r.strip_prefix('=')))
}

/// The map's rows (settings, in first-seen order) and columns (method variants but the
/// baseline, in first-seen order; a table without the `baseline` column takes the
/// variants with parameters).
fn rows_and_columns(
    setting: &[String],
    variant: &[String],
    params: &[String],
    baseline: Option<&[bool]>,
) -> (Vec<String>, Vec<String>) {
    let mut rows: Vec<String> = Vec::new();
    let mut cols: Vec<String> = Vec::new();
    for i in 0..setting.len() {
        if !rows.contains(&setting[i]) {
            rows.push(setting[i].clone());
        }
        let column = match baseline {
            Some(b) => !b[i],
            None => !params[i].is_empty(),
        };
        if column && !cols.contains(&variant[i]) {
            cols.push(variant[i].clone());
        }
    }
    (rows, cols)
}

impl Map {
    /// Build the map from a sweep table; the baseline's own column (all zeros) is left out.
    pub fn from_sweep(t: &Table, title: &str) -> Map {
        let (setting, variant, method, params) = (
            strs(t, "setting"),
            strs(t, "variant"),
            strs(t, "method"),
            strs(t, "params"),
        );
        let imp = match t.column(crate::results::sweep::MEDIAN_IMP_MAX) {
            Some(Column::F64(v)) => v.clone(),
            _ => Vec::new(),
        };
        let baseline = match t.column(crate::results::sweep::BASELINE) {
            Some(Column::Bool(b)) => Some(b.as_slice()),
            _ => None,
        };
        let (rows, cols) = rows_and_columns(&setting, &variant, &params, baseline);
        let mut values = vec![vec![None; cols.len()]; rows.len()];
        let find = |row: &str, m: &str, comp: Option<&str>| {
            (0..setting.len()).find(|&i| {
                setting[i] == row && method[i] == m && param_of(&params[i], "compensate") == comp
            })
        };
        let mut marks = vec![vec![false; cols.len()]; rows.len()];
        for i in 0..setting.len() {
            let (Some(r), Some(c)) = (
                rows.iter().position(|x| x == &setting[i]),
                cols.iter().position(|x| x == &variant[i]),
            ) else {
                continue;
            };
            values[r][c] = imp.get(i).copied().flatten();
            if method[i] == "FOS" {
                let wdn = find(&setting[i], "WDN", param_of(&params[i], "compensate"));
                let w = wdn.and_then(|j| imp.get(j).copied().flatten());
                marks[r][c] = matches!((values[r][c], w), (Some(f), Some(w)) if f >= FOS_AT_LEAST_PCT && w <= WDN_AT_MOST_PCT);
            }
        }
        // The reference-compensated variants use the truth: say so on the figure.
        let cols = cols
            .into_iter()
            .map(|c| {
                if c.contains("compensate=reference") {
                    format!("{c} (truth-compensated)")
                } else {
                    c
                }
            })
            .collect();
        Map {
            title: title.to_string(),
            rows,
            cols,
            values,
            marks,
        }
    }

    /// Write the map as `<stem>.png` and `<stem>.svg`.
    pub fn render(&self, stem: &Path) -> Result<()> {
        render(self, stem)
    }
}

/// Diverging colour: red for harm (−50 % and below), white at 0, blue at +100 %.
fn color(v: Option<f64>) -> RGBColor {
    let Some(v) = v else {
        return RGBColor(220, 220, 220);
    };
    let mix = |a: (f64, f64, f64), t: f64| {
        let t = t.clamp(0.0, 1.0);
        RGBColor(
            (255.0 + (a.0 - 255.0) * t) as u8,
            (255.0 + (a.1 - 255.0) * t) as u8,
            (255.0 + (a.2 - 255.0) * t) as u8,
        )
    };
    if v >= 0.0 {
        mix((33.0, 102.0, 172.0), v / 100.0)
    } else {
        mix((178.0, 24.0, 43.0), -v / 50.0)
    }
}

const LEFT: i32 = 430;
const TOP: i32 = 150;
const CELL_H: i32 = 24;
const CELL_W: i32 = 124;

impl Plot for Map {
    fn size(&self) -> (u32, u32) {
        let w = LEFT + CELL_W * self.cols.len() as i32 + 20;
        let h = TOP + CELL_H * self.rows.len() as i32 + 60;
        // Wide enough for the caption, however few the columns.
        (w.max(840) as u32, h as u32)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        let font = |size: f64| TextStyle::from((FONT, size).into_font()).color(&BLACK);
        root.draw(&Text::new(self.title.clone(), (10, 10), font(18.0)))?;
        let caption = format!(
            "median improvement of the max horizontal error over NSY (%); ★ framed: FOS ≥ {FOS_AT_LEAST_PCT} % while WDN (same compensation) ≤ {WDN_AT_MOST_PCT} %"
        );
        root.draw(&Text::new(caption, (10, 34), font(12.0)))?;
        for (c, name) in self.cols.iter().enumerate() {
            let x = LEFT + c as i32 * CELL_W + CELL_W / 2;
            for (l, part) in name.split(' ').enumerate() {
                let style = font(11.0).pos(Pos::new(HPos::Center, VPos::Bottom));
                root.draw(&Text::new(part.to_string(), (x, 70 + l as i32 * 14), style))?;
            }
        }
        for (r, name) in self.rows.iter().enumerate() {
            let y = TOP + r as i32 * CELL_H;
            let style = font(11.0).pos(Pos::new(HPos::Right, VPos::Center));
            root.draw(&Text::new(name.clone(), (LEFT - 6, y + CELL_H / 2), style))?;
            for c in 0..self.cols.len() {
                let x = LEFT + c as i32 * CELL_W;
                let v = self.values[r][c];
                root.draw(&Rectangle::new(
                    [(x, y), (x + CELL_W - 2, y + CELL_H - 2)],
                    color(v).filled(),
                ))?;
                if self.marks[r][c] {
                    root.draw(&Rectangle::new(
                        [(x, y), (x + CELL_W - 2, y + CELL_H - 2)],
                        BLACK.stroke_width(3),
                    ))?;
                }
                // An improvement that rounds to nothing is 0, not "−0".
                let v0 = v.map(|x| if x.round() == 0.0 { 0.0 } else { x });
                let text = match v0 {
                    Some(v) if self.marks[r][c] => format!("★ {v:.0}"),
                    Some(v) => format!("{v:.0}"),
                    None => "–".into(),
                };
                let style = font(12.0).pos(Pos::new(HPos::Center, VPos::Center));
                root.draw(&Text::new(text, (x + CELL_W / 2, y + CELL_H / 2), style))?;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sweep_table() -> Table {
        let mut t = Table::new();
        let s = |v: &[&str]| Column::Str(v.iter().map(|x| x.to_string()).collect());
        t.push("setting", s(&["a", "a", "a", "b", "b", "b"]));
        t.push("method", s(&["NSY", "WDN", "FOS", "NSY", "WDN", "FOS"]));
        t.push(
            "variant",
            s(&[
                "NSY",
                "WDN compensate=nav",
                "FOS compensate=nav",
                "NSY",
                "WDN compensate=nav",
                "FOS compensate=nav",
            ]),
        );
        t.push(
            "params",
            s(&[
                "",
                "compensate=nav",
                "compensate=nav",
                "",
                "compensate=nav",
                "compensate=nav",
            ]),
        );
        t.push(
            "median_improvement_max_horiz_pct",
            Column::F64(vec![
                Some(0.0),
                Some(4.0),
                Some(85.0),
                Some(0.0),
                Some(30.0),
                Some(90.0),
            ]),
        );
        t
    }

    #[test]
    fn marks_only_where_fos_wins_and_wavelet_does_not() {
        let m = Map::from_sweep(&sweep_table(), "t");
        assert_eq!(m.rows, ["a", "b"]);
        assert_eq!(m.cols, ["WDN compensate=nav", "FOS compensate=nav"]);
        assert_eq!(m.marks, vec![vec![false, true], vec![false, false]]);
        assert_eq!(m.values[1][1], Some(90.0));
    }

    #[test]
    fn a_sweep_of_scenario_settings_only_maps_every_method_but_the_baseline() {
        let mut t = sweep_table();
        let s = |v: &[&str]| Column::Str(v.iter().map(|x| x.to_string()).collect());
        t.columns[2] = s(&["NSY", "WDN", "FOS", "NSY", "WDN", "FOS"]);
        t.columns[3] = s(&["", "", "", "", "", ""]);
        let b = [true, false, false, true, false, false];
        t.push("baseline", Column::Bool(b.to_vec()));
        let m = Map::from_sweep(&t, "t");
        assert_eq!(m.cols, ["WDN", "FOS"]);
        assert_eq!(m.values[0], [Some(4.0), Some(85.0)]);
    }

    #[test]
    fn renders_svg() {
        let m = Map::from_sweep(&sweep_table(), "t");
        let svg = super::super::style::svg_string(&m).unwrap();
        assert!(svg.contains("★ 85"));
    }
}
