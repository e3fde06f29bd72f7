//! The campaign's results as a table (one [`Row`] per case, sorted by case
//! index) and its Parquet file, `results.parquet`, written and read with
//! the Arrow and Parquet crates.
//!
//! Columns, in order:
//!
//! | column | type | what |
//! |---|---|---|
//! | `case` | uint64 | the case index |
//! | `script` | string | the maneuver's name |
//! | one per dispersion, named as the parameter | float64 | the value flown (null: a draw that could not be flown) |
//! | `verdict` | string | `pass`, `fail`, or `error` (the case could not be flown) |
//! | `worst_ratio` | float64 | the largest measured / bound over the case's criteria (> 1 fails; ∞ for a figure that does not exist) |
//! | `worst_criterion` | string | which criterion that was (`script: name`) |
//! | `divergence` | string | why the flight stopped early (null: it did not) |
//! | `error` | string | why the case could not be flown (null: it was) |
//! | `sim_s` | float64 | simulated time flown |
//! | one per criterion of every script, `script: criterion name` | float64 | the measured value in the criterion's unit (null: the case flew another script) |
//!
//! Each criterion column's Arrow field metadata holds its `unit` and its
//! `bound`; each dispersion column's holds the parameter's `units`.

use std::fs::File;
use std::path::Path;
use std::sync::Arc;

use arrow_array::{
    Array, ArrayRef, Float64Array, RecordBatch, RecordBatchReader, StringArray, UInt64Array,
};
use arrow_schema::{DataType, Field, Schema};
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use parquet::arrow::ArrowWriter;

/// A case's verdict.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Verdict {
    Pass,
    Fail,
    /// not flown: a draw outside its parameter's range, a setup the plant or
    /// the parameters refuse
    Error,
}

impl Verdict {
    pub fn name(self) -> &'static str {
        match self {
            Verdict::Pass => "pass",
            Verdict::Fail => "fail",
            Verdict::Error => "error",
        }
    }

    fn from_name(s: &str) -> Option<Verdict> {
        [Verdict::Pass, Verdict::Fail, Verdict::Error]
            .into_iter()
            .find(|v| v.name() == s)
    }
}

/// A criterion column: which script's criterion, its unit and bound.
#[derive(Debug, Clone, PartialEq)]
pub struct CriterionColumn {
    pub script: String,
    pub name: String,
    pub unit: String,
    pub bound: f64,
}

impl CriterionColumn {
    /// The column's name: `script: criterion name`.
    pub fn column(&self) -> String {
        format!("{}: {}", self.script, self.name)
    }
}

/// A dispersed parameter's column.
#[derive(Debug, Clone, PartialEq)]
pub struct DispersionColumn {
    pub param: String,
    pub units: String,
}

/// One case's results.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    pub case: u64,
    pub script: String,
    /// one per dispersion column; `None`: a draw that could not be flown
    pub values: Vec<Option<f64>>,
    pub verdict: Verdict,
    pub worst_ratio: Option<f64>,
    pub worst_criterion: Option<String>,
    pub divergence: Option<String>,
    pub error: Option<String>,
    pub sim_s: f64,
    /// one per criterion column; `None` for another script's criteria
    pub criteria: Vec<Option<f64>>,
}

/// The whole results table.
#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    pub dispersions: Vec<DispersionColumn>,
    pub criteria: Vec<CriterionColumn>,
    pub rows: Vec<Row>,
}

/// Results that cannot be written or read.
#[derive(Debug, thiserror::Error)]
pub enum ResultsError {
    #[error("{path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: {message}")]
    Parquet { path: String, message: String },
}

const FIXED_BEFORE: [&str; 2] = ["case", "script"];
const FIXED_AFTER: [&str; 6] = [
    "verdict",
    "worst_ratio",
    "worst_criterion",
    "divergence",
    "error",
    "sim_s",
];

fn meta(pairs: &[(&str, String)]) -> std::collections::HashMap<String, String> {
    pairs
        .iter()
        .map(|(k, v)| (k.to_string(), v.clone()))
        .collect()
}

impl Table {
    fn schema(&self) -> Schema {
        let mut fields = vec![
            Field::new("case", DataType::UInt64, false),
            Field::new("script", DataType::Utf8, false),
        ];
        for d in &self.dispersions {
            fields.push(
                Field::new(&d.param, DataType::Float64, true)
                    .with_metadata(meta(&[("units", d.units.clone())])),
            );
        }
        fields.extend([
            Field::new("verdict", DataType::Utf8, false),
            Field::new("worst_ratio", DataType::Float64, true),
            Field::new("worst_criterion", DataType::Utf8, true),
            Field::new("divergence", DataType::Utf8, true),
            Field::new("error", DataType::Utf8, true),
            Field::new("sim_s", DataType::Float64, false),
        ]);
        for c in &self.criteria {
            fields.push(
                Field::new(c.column(), DataType::Float64, true).with_metadata(meta(&[
                    ("script", c.script.clone()),
                    ("criterion", c.name.clone()),
                    ("unit", c.unit.clone()),
                    ("bound", c.bound.to_string()),
                ])),
            );
        }
        Schema::new(fields)
    }

    fn batch(&self) -> Result<RecordBatch, arrow_schema::ArrowError> {
        let r = &self.rows;
        let strings = |f: &dyn Fn(&Row) -> Option<&str>| -> ArrayRef {
            Arc::new(r.iter().map(f).collect::<StringArray>())
        };
        let floats = |f: &dyn Fn(&Row) -> Option<f64>| -> ArrayRef {
            Arc::new(r.iter().map(f).collect::<Float64Array>())
        };
        let mut cols: Vec<ArrayRef> = vec![
            Arc::new(r.iter().map(|x| x.case).collect::<UInt64Array>()),
            strings(&|x| Some(x.script.as_str())),
        ];
        for k in 0..self.dispersions.len() {
            cols.push(floats(&|x| x.values[k]));
        }
        cols.extend([
            strings(&|x| Some(x.verdict.name())),
            floats(&|x| x.worst_ratio),
            strings(&|x| x.worst_criterion.as_deref()),
            strings(&|x| x.divergence.as_deref()),
            strings(&|x| x.error.as_deref()),
            floats(&|x| Some(x.sim_s)),
        ]);
        for k in 0..self.criteria.len() {
            cols.push(floats(&|x| x.criteria[k]));
        }
        RecordBatch::try_new(Arc::new(self.schema()), cols)
    }

    /// Write the table as Parquet (uncompressed, one row group).
    ///
    /// # Errors
    /// The file cannot be created or written.
    pub fn write_parquet(&self, path: &Path) -> Result<(), ResultsError> {
        let pq = |message: String| ResultsError::Parquet {
            path: path.display().to_string(),
            message,
        };
        let batch = self.batch().map_err(|e| pq(e.to_string()))?;
        let file = File::create(path).map_err(|source| ResultsError::Io {
            path: path.display().to_string(),
            source,
        })?;
        let mut w =
            ArrowWriter::try_new(file, batch.schema(), None).map_err(|e| pq(e.to_string()))?;
        w.write(&batch).map_err(|e| pq(e.to_string()))?;
        w.close().map_err(|e| pq(e.to_string()))?;
        Ok(())
    }

    /// Read a results file this module wrote (or one merged from shards).
    ///
    /// # Errors
    /// The file cannot be read, or is not a campaign's results.
    pub fn read_parquet(path: &Path) -> Result<Table, ResultsError> {
        let pq = |message: String| ResultsError::Parquet {
            path: path.display().to_string(),
            message,
        };
        let file = File::open(path).map_err(|source| ResultsError::Io {
            path: path.display().to_string(),
            source,
        })?;
        let reader = ParquetRecordBatchReaderBuilder::try_new(file)
            .and_then(|b| b.build())
            .map_err(|e| pq(e.to_string()))?;
        let schema = reader.schema();
        let fields = schema.fields();
        let n_fixed = FIXED_BEFORE.len() + FIXED_AFTER.len();
        let first_after = fields
            .iter()
            .position(|f| f.name() == "verdict")
            .ok_or_else(|| pq("no `verdict` column".to_string()))?;
        if fields.len() < n_fixed || first_after < FIXED_BEFORE.len() {
            return Err(pq("not a campaign's results".to_string()));
        }
        for (k, name) in FIXED_BEFORE.iter().enumerate() {
            if fields[k].name() != name {
                return Err(pq(format!(
                    "column {k} is `{}`, not `{name}`",
                    fields[k].name()
                )));
            }
        }
        for (k, name) in FIXED_AFTER.iter().enumerate() {
            let f = &fields[first_after + k];
            if f.name() != name {
                return Err(pq(format!("column `{}` where `{name}` belongs", f.name())));
            }
        }
        let md = |f: &Field, key: &str| f.metadata().get(key).cloned().unwrap_or_default();
        let dispersions: Vec<DispersionColumn> = fields[FIXED_BEFORE.len()..first_after]
            .iter()
            .map(|f| DispersionColumn {
                param: f.name().clone(),
                units: md(f, "units"),
            })
            .collect();
        let crit_start = first_after + FIXED_AFTER.len();
        let criteria = fields[crit_start..]
            .iter()
            .map(|f| {
                Ok(CriterionColumn {
                    script: md(f, "script"),
                    name: md(f, "criterion"),
                    unit: md(f, "unit"),
                    bound: md(f, "bound")
                        .parse()
                        .map_err(|_| pq(format!("`{}`: no bound in its metadata", f.name())))?,
                })
            })
            .collect::<Result<Vec<_>, ResultsError>>()?;
        let mut rows = Vec::new();
        for batch in reader {
            let b = batch.map_err(|e| pq(e.to_string()))?;
            let col = |k: usize| b.column(k);
            let floats = |k: usize| {
                col(k)
                    .as_any()
                    .downcast_ref::<Float64Array>()
                    .ok_or_else(|| pq(format!("column `{}` is not float64", fields[k].name())))
            };
            let strings = |k: usize| {
                col(k)
                    .as_any()
                    .downcast_ref::<StringArray>()
                    .ok_or_else(|| pq(format!("column `{}` is not a string", fields[k].name())))
            };
            let opt_f = |a: &Float64Array, i: usize| (!a.is_null(i)).then(|| a.value(i));
            let opt_s = |a: &StringArray, i: usize| (!a.is_null(i)).then(|| a.value(i).to_string());
            let case = col(0)
                .as_any()
                .downcast_ref::<UInt64Array>()
                .ok_or_else(|| pq("column `case` is not uint64".to_string()))?;
            let script = strings(1)?;
            let values: Vec<&Float64Array> = (FIXED_BEFORE.len()..first_after)
                .map(floats)
                .collect::<Result<_, _>>()?;
            let verdict = strings(first_after)?;
            let worst_ratio = floats(first_after + 1)?;
            let worst_criterion = strings(first_after + 2)?;
            let divergence = strings(first_after + 3)?;
            let error = strings(first_after + 4)?;
            let sim_s = floats(first_after + 5)?;
            let crits: Vec<&Float64Array> = (crit_start..fields.len())
                .map(floats)
                .collect::<Result<_, _>>()?;
            for i in 0..b.num_rows() {
                rows.push(Row {
                    case: case.value(i),
                    script: script.value(i).to_string(),
                    values: values.iter().map(|a| opt_f(a, i)).collect(),
                    verdict: Verdict::from_name(verdict.value(i))
                        .ok_or_else(|| pq(format!("verdict `{}`", verdict.value(i))))?,
                    worst_ratio: opt_f(worst_ratio, i),
                    worst_criterion: opt_s(worst_criterion, i),
                    divergence: opt_s(divergence, i),
                    error: opt_s(error, i),
                    sim_s: sim_s.value(i),
                    criteria: crits.iter().map(|a| opt_f(a, i)).collect(),
                });
            }
        }
        Ok(Table {
            dispersions,
            criteria,
            rows,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table() -> Table {
        Table {
            dispersions: vec![DispersionColumn {
                param: "SIM_DELAY".to_string(),
                units: "s".to_string(),
            }],
            criteria: vec![
                CriterionColumn {
                    script: "a".to_string(),
                    name: "rise".to_string(),
                    unit: "s".to_string(),
                    bound: 0.6,
                },
                CriterionColumn {
                    script: "b".to_string(),
                    name: "max |β|".to_string(),
                    unit: "deg".to_string(),
                    bound: 6.0,
                },
            ],
            rows: vec![
                Row {
                    case: 0,
                    script: "a".to_string(),
                    values: vec![Some(0.02)],
                    verdict: Verdict::Pass,
                    worst_ratio: Some(0.5),
                    worst_criterion: Some("a: rise".to_string()),
                    divergence: None,
                    error: None,
                    sim_s: 9.0,
                    criteria: vec![Some(0.3), None],
                },
                Row {
                    case: 1,
                    script: "b".to_string(),
                    values: vec![None],
                    verdict: Verdict::Error,
                    worst_ratio: None,
                    worst_criterion: None,
                    divergence: None,
                    error: Some("SIM_DELAY: -0.01 outside 0..0.5".to_string()),
                    sim_s: 0.0,
                    criteria: vec![None, None],
                },
                Row {
                    case: 2,
                    script: "b".to_string(),
                    values: vec![Some(0.04)],
                    verdict: Verdict::Fail,
                    worst_ratio: Some(f64::INFINITY),
                    worst_criterion: Some("b: max |β|".to_string()),
                    divergence: Some("t = 3 s: |α| > 60°".to_string()),
                    error: None,
                    sim_s: 3.0,
                    criteria: vec![None, Some(f64::INFINITY)],
                },
            ],
        }
    }

    #[test]
    fn a_table_survives_parquet() {
        let dir = tempfile::tempdir().expect("tempdir");
        let p = dir.path().join("r.parquet");
        let t = table();
        t.write_parquet(&p).expect("written");
        assert_eq!(Table::read_parquet(&p).expect("read"), t);
    }

    #[test]
    fn a_file_that_is_not_results_is_refused() {
        let dir = tempfile::tempdir().expect("tempdir");
        let p = dir.path().join("r.parquet");
        std::fs::write(&p, b"not parquet").expect("written");
        let e = Table::read_parquet(&p).expect_err("refused");
        assert!(e.to_string().contains("r.parquet"), "{e}");
    }
}
