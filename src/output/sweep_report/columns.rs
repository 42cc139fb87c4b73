//! The columns of a results file that the report reads, each reached
//! through the one place that names it: the statistics through the
//! `statistics!` table's [`STATISTIC_COLUMNS`] (one field per statistic, so a
//! renamed or removed statistic stops this compiling), the rest through
//! [`crate::montecarlo::results::columns`]. A column the report needs and
//! the file lacks is an error naming it, never a row of "–"; only what the
//! controller does not have (the robust controller's statistics and theory,
//! on a corrective run) is not looked up, and reads as NaN.

use crate::montecarlo::results::columns as names;
use crate::plant::PARAM_NAMES;
use crate::sim::stats::{Scope, Stats, STATISTIC_COLUMNS};
use crate::sim::STATISTICS;
use arrow_array::{Array, BooleanArray, Float64Array, RecordBatch, StringArray, UInt64Array};

/// A results file lacks a column the report needs.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("the results file lacks the column `{0}`, which the report needs")]
pub struct MissingColumn(pub String);

/// One f64 column of the file: its name, and its value per row (NaN where null).
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Column {
    pub name: String,
    pub values: Vec<f64>,
}

/// The theory columns the report reads (model.md §7), and the empirical-to-predicted ratios.
pub(crate) struct TheoryColumns {
    pub a: Column,
    pub lambda: Column,
    pub e_ult_pred: Column,
    pub v_ult_pred: Column,
    pub r_ratio: Column,
    pub e_ratio: Column,
    pub v_ratio: Column,
}

/// The families of sampled-input columns (`ResultsLayout::new`): the plant
/// parameters, the disturbance harmonics (`tl…`, `te…`), the initial errors.
const INPUT_PREFIXES: [&str; 5] = [names::PARAM_PREFIX, "tl", "te", "e0_", "ed0_"];

/// Whether a column of the file is a sampled input.
pub(crate) fn is_input(name: &str) -> bool {
    INPUT_PREFIXES.iter().any(|p| name.starts_with(p))
}

/// What the report reads of a results file, row by row.
pub(crate) struct ReportColumns {
    pub arm: Vec<u64>,
    /// The design of each row (0 in a plain sweep, which has no such column).
    pub design: Vec<u64>,
    pub status: Vec<String>,
    pub in_box: Vec<Option<bool>>,
    pub bounding_held: Vec<Option<bool>>,
    pub stats: Stats<Column>,
    pub theory: TheoryColumns,
    /// The sampled inputs, in file order.
    pub inputs: Vec<Column>,
    /// The sampled plant parameters, `p_<name>` in [`PARAM_NAMES`] order.
    pub params: Vec<Column>,
}

/// The batches of a file, read column by column.
struct Table<'a> {
    batches: &'a [RecordBatch],
}

impl Table<'_> {
    fn arrays<'b, A: Array + 'static>(&'b self, name: &str) -> Result<Vec<&'b A>, MissingColumn> {
        let missing = || MissingColumn(name.to_string());
        self.batches.iter().map(|b| b.column_by_name(name).and_then(|c| c.as_any().downcast_ref::<A>()).ok_or_else(missing)).collect()
    }

    fn f64(&self, name: &str) -> Result<Column, MissingColumn> {
        let values = self.arrays::<Float64Array>(name)?.into_iter().flat_map(|a| a.iter().map(|v| v.unwrap_or(f64::NAN))).collect();
        Ok(Column { name: name.to_string(), values })
    }

    /// A column the controller may not have: read where it has it, NaN (of
    /// `rows`) where it does not, without looking.
    fn f64_if(&self, present: bool, name: &str, rows: usize) -> Result<Column, MissingColumn> {
        if present {
            self.f64(name)
        } else {
            Ok(Column { name: name.to_string(), values: vec![f64::NAN; rows] })
        }
    }

    fn u64(&self, name: &str) -> Result<Vec<u64>, MissingColumn> {
        Ok(self.arrays::<UInt64Array>(name)?.into_iter().flat_map(|a| a.values().iter().copied()).collect())
    }

    fn bool(&self, name: &str) -> Result<Vec<Option<bool>>, MissingColumn> {
        Ok(self.arrays::<BooleanArray>(name)?.into_iter().flat_map(|a| a.iter()).collect())
    }

    fn str(&self, name: &str) -> Result<Vec<String>, MissingColumn> {
        Ok(self.arrays::<StringArray>(name)?.into_iter().flat_map(|a| a.iter().map(|s| s.unwrap_or("").to_string())).collect())
    }
}

impl ReportColumns {
    /// The columns of `batches` (whose columns are `fields`, in order), of a
    /// run of the robust controller or not, and of a design sweep or not.
    pub fn read<'f>(
        fields: impl IntoIterator<Item = &'f str>,
        batches: &[RecordBatch],
        robust: bool,
        design_sweep: bool,
    ) -> Result<ReportColumns, MissingColumn> {
        let table = Table { batches };
        let arm = table.u64(names::ARM)?;
        let rows = arm.len();
        let scopes = Stats::from_array(STATISTICS.map(|s| s.scope));
        let mut missing = None;
        let stats = STATISTIC_COLUMNS.zip(scopes).map(|(name, scope)| {
            table.f64_if(scope == Scope::All || robust, name, rows).unwrap_or_else(|e| {
                missing.get_or_insert(e);
                Column { name: name.to_string(), values: Vec::new() }
            })
        });
        if let Some(e) = missing {
            return Err(e);
        }
        let theory = |name| table.f64_if(robust, name, rows);
        let theory = TheoryColumns {
            a: theory(names::A)?,
            lambda: theory(names::LAMBDA)?,
            e_ult_pred: theory(names::E_ULT_PRED)?,
            v_ult_pred: theory(names::V_ULT_PRED)?,
            r_ratio: theory(names::R_RATIO)?,
            e_ratio: theory(names::E_RATIO)?,
            v_ratio: theory(names::V_RATIO)?,
        };
        let params = PARAM_NAMES.iter().map(|p| table.f64(&format!("{}{p}", names::PARAM_PREFIX))).collect::<Result<_, _>>()?;
        let inputs = fields.into_iter().filter(|n| is_input(n)).map(|n| table.f64(n)).collect::<Result<_, _>>()?;
        Ok(ReportColumns {
            design: if design_sweep { table.u64(names::DESIGN)? } else { vec![0; rows] },
            status: table.str(names::STATUS)?,
            in_box: table.bool(names::IN_BOX)?,
            bounding_held: table.bool(names::BOUNDING_HELD)?,
            arm,
            stats,
            theory,
            inputs,
            params,
        })
    }
}
