//! The columns of a results file that the report reads, each reached
//! through the one place that names it: the statistics through the
//! `statistics!` table's [`STATISTIC_COLUMNS`] (one field per statistic, so a
//! renamed or removed statistic stops this compiling), the rest through
//! [`crate::montecarlo::results::columns`]. A column the report needs and
//! the file lacks is an error naming it, never a row of "–"; only what the
//! controller does not have (the robust controller's statistics and theory,
//! on a corrective run) is not looked up, and reads as NaN.

use crate::montecarlo::results::columns as names;
use crate::sim::stats::{Scope, Stats, STATISTIC_COLUMNS};
use crate::sim::STATISTICS;
use arrow_array::{Array, BooleanArray, Float64Array, RecordBatch, StringArray, UInt64Array};

/// A results file lacks a column the report needs.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("the results file lacks the column `{0}`, which the report needs")]
pub struct MissingColumn(pub(crate) String);

/// One f64 column of the file: its name, and its value per row (NaN where null).
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Column {
    pub(crate) name: String,
    pub(crate) values: Vec<f64>,
}

/// The theory columns the report reads (model.md §7), and the empirical-to-predicted ratios.
pub(crate) struct TheoryColumns {
    pub(crate) a: Column,
    pub(crate) lambda: Column,
    pub(crate) e_ult_pred: Column,
    pub(crate) v_ult_pred: Column,
    pub(crate) r_ratio: Column,
    pub(crate) e_ratio: Column,
    pub(crate) v_ratio: Column,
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
    pub(crate) arm: Vec<u64>,
    /// The design of each row (0 in a plain sweep, which has no such column).
    pub(crate) design: Vec<u64>,
    pub(crate) status: Vec<String>,
    pub(crate) in_box: Vec<Option<bool>>,
    pub(crate) bounding_held: Vec<Option<bool>>,
    pub(crate) stats: Stats<Column>,
    pub(crate) theory: TheoryColumns,
    /// The sampled inputs, in file order.
    pub(crate) inputs: Vec<Column>,
    /// The sampled plant parameters, `p_<name>` in the order of the names
    /// given to [`ReportColumns::read`].
    pub(crate) params: Vec<Column>,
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
    /// run of the robust controller or not, and of a design sweep or not;
    /// `param_names` are the arm's parameters (the paper arm's
    /// [`crate::plant::PARAM_NAMES`], an n-link arm's `chain_columns`).
    pub(crate) fn read<'f>(
        fields: impl IntoIterator<Item = &'f str>,
        batches: &[RecordBatch],
        robust: bool,
        design_sweep: bool,
        param_names: &[String],
    ) -> Result<ReportColumns, MissingColumn> {
        let fields: Vec<&str> = fields.into_iter().collect();
        let table = Table { batches };
        let arm = table.u64(names::ARM)?;
        let rows = arm.len();
        let scopes = Stats::from_array(STATISTICS.map(|s| s.scope));
        let mut missing = None;
        let stats = STATISTIC_COLUMNS.zip(scopes).map(|(name, scope)| {
            // The drive's statistics where the file has them (a file
            // written before the drive has none: it ran the ideal loop).
            let wanted = match scope {
                Scope::All => true,
                Scope::Robust => robust,
                Scope::Drive | Scope::RobustDrive => fields.contains(&name),
            };
            table.f64_if(wanted, name, rows).unwrap_or_else(|e| {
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
        let params = param_names.iter().map(|p| table.f64(&format!("{}{p}", names::PARAM_PREFIX))).collect::<Result<_, _>>()?;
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::montecarlo::results::ResultsLayout;
    use crate::plant::PARAM_NAMES;
    use arrow_array::ArrayRef;
    use arrow_schema::{DataType, Field, Schema};
    use std::collections::HashMap;
    use std::sync::Arc;

    const ROWS: usize = 3;

    /// The schema of a results file as `rled sweep` writes it (one harmonic
    /// per disturbance), with `design` added for a design sweep.
    fn written_schema(design_sweep: bool) -> Vec<Field> {
        let schema = ResultsLayout::new(1, 1).schema(HashMap::new());
        let mut fields: Vec<Field> = schema.fields().iter().map(|f| f.as_ref().clone()).collect();
        if design_sweep {
            fields.insert(2, Field::new(names::DESIGN, DataType::UInt64, false));
        }
        fields
    }

    /// A batch of `fields` whose f64 column k holds 100k + row, so that a
    /// column read under the wrong name shows.
    fn batch(fields: &[Field]) -> RecordBatch {
        let columns: Vec<ArrayRef> = fields
            .iter()
            .enumerate()
            .map(|(k, f)| -> ArrayRef {
                match f.data_type() {
                    DataType::Float64 => Arc::new(Float64Array::from_iter_values((0..ROWS).map(|r| (100 * k + r) as f64))),
                    DataType::UInt64 => Arc::new(UInt64Array::from_iter_values(0..ROWS as u64)),
                    DataType::Utf8 => Arc::new(StringArray::from_iter_values(["ok", "diverged", "ok"])),
                    DataType::Boolean => Arc::new(BooleanArray::from(vec![true, false, true])),
                    other => panic!("a results file has no {other} column"),
                }
            })
            .collect();
        RecordBatch::try_new(Arc::new(Schema::new(fields.to_vec())), columns).unwrap()
    }

    /// The columns in table order (`map` visits the fields in that order).
    fn in_table_order(stats: Stats<Column>) -> Vec<Column> {
        let mut out = Vec::new();
        stats.map(|c| out.push(c));
        out
    }

    fn read(fields: &[Field], robust: bool, design_sweep: bool) -> Result<ReportColumns, MissingColumn> {
        let params: Vec<String> = PARAM_NAMES.iter().map(|p| p.to_string()).collect();
        ReportColumns::read(fields.iter().map(|f| f.name().as_str()), &[batch(fields)], robust, design_sweep, &params)
    }

    /// The values a column of [`batch`] holds, by name.
    fn expected(fields: &[Field], name: &str) -> Vec<f64> {
        let k = fields.iter().position(|f| f.name() == name).unwrap_or_else(|| panic!("no column `{name}` is written"));
        (0..ROWS).map(|r| (100 * k + r) as f64).collect()
    }

    /// Every statistic of the table has its column in a written results
    /// file, under the name `STATISTIC_COLUMNS` gives it, and the report
    /// reads each from that column; so do the theory columns and the
    /// sampled parameters.
    #[test]
    fn the_report_reads_every_statistic_from_its_written_column() {
        assert_eq!(STATISTIC_COLUMNS.to_array(), STATISTICS.map(|s| s.column));
        let fields = written_schema(false);
        let c = read(&fields, true, false).unwrap();
        for (column, statistic) in in_table_order(c.stats).iter().zip(&STATISTICS) {
            assert_eq!(column.name, statistic.column);
            assert_eq!(column.values, expected(&fields, statistic.column), "`{}`", statistic.column);
        }
        let t = &c.theory;
        for column in [&t.a, &t.lambda, &t.e_ult_pred, &t.v_ult_pred, &t.r_ratio, &t.e_ratio, &t.v_ratio].into_iter().chain(&c.params) {
            assert_eq!(column.values, expected(&fields, &column.name), "`{}`", column.name);
        }
        assert_eq!(c.params.len(), PARAM_NAMES.len());
        assert_eq!((c.arm, c.design), (vec![0, 1, 2], vec![0; ROWS]));
        assert_eq!(c.status, ["ok", "diverged", "ok"]);
    }

    /// The sampled inputs the report correlates are exactly the layout's.
    #[test]
    fn the_sampled_inputs_are_the_layouts_input_columns() {
        let layout = ResultsLayout::new(2, 3);
        let fields = written_schema(false);
        let inputs: Vec<&str> = fields.iter().map(|f| f.name().as_str()).filter(|n| is_input(n)).collect();
        assert_eq!(inputs, ResultsLayout::new(1, 1).input_names());
        assert!(layout.input_names().iter().all(|n| is_input(n)));
        assert!(!STATISTICS.iter().any(|s| is_input(s.column)));
        assert!(!ResultsLayout::objective_names().iter().any(|n| is_input(n)));
    }

    /// A file that lacks a column the report reads is an error naming that
    /// column, for each such column, and only for those.
    #[test]
    fn a_missing_column_is_an_error_naming_it() {
        let required = |name: &str, robust: bool, design_sweep: bool| {
            let theory = [names::A, names::LAMBDA, names::E_ULT_PRED, names::V_ULT_PRED, names::R_RATIO, names::E_RATIO, names::V_RATIO];
            let statistic = STATISTICS.iter().find(|s| s.column == name);
            [names::ARM, names::STATUS, names::IN_BOX, names::BOUNDING_HELD].contains(&name)
                || (name == names::DESIGN && design_sweep)
                || name.starts_with(names::PARAM_PREFIX)
                || statistic.is_some_and(|s| s.scope == Scope::All || (s.scope == Scope::Robust && robust))
                || (theory.contains(&name) && robust)
        };
        for (robust, design_sweep) in [(true, false), (false, false), (true, true)] {
            let fields = written_schema(design_sweep);
            assert!(read(&fields, robust, design_sweep).is_ok());
            for k in 0..fields.len() {
                let mut lacking = fields.clone();
                let name = lacking.remove(k).name().clone();
                match read(&lacking, robust, design_sweep) {
                    Err(e) => {
                        assert!(required(&name, robust, design_sweep), "`{name}` is not needed, yet: {e}");
                        assert_eq!(e, MissingColumn(name.clone()));
                        assert!(e.to_string().contains(&format!("`{name}`")), "{e}");
                    }
                    Ok(c) => {
                        assert!(!required(&name, robust, design_sweep), "a file without `{name}` was read (robust: {robust})");
                        // What the controller does not have reads as NaN.
                        if let Some(i) = STATISTICS.iter().position(|s| s.column == name) {
                            assert!(in_table_order(c.stats)[i].values.iter().all(|v| v.is_nan()), "`{name}`");
                        }
                    }
                }
            }
        }
    }
}
