//! File formats: column tables written as Parquet or CSV, always atomically.

pub mod atomic;
pub mod encode;
pub mod rtklib;
pub mod table;
pub mod units;

pub use atomic::write_atomic;
pub use table::{Column, Table, TableWriter};
