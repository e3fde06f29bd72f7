//! The `.parm` writer (DESIGN.md §4 "Parameter files"): the one task that
//! changes parameters. It takes accepted PARAM_SETs and
//! MAV_CMD_PREFLIGHT_STORAGE (load, save, reset to the table's defaults) in
//! the order they came, writes the file atomically, and only then hands the
//! new set to the router and the control loop and answers. So the file,
//! the values in memory and the answers always agree: a set the file
//! cannot take is not applied, and its sender gets a PARAM_ERROR.
//!
//! The sets waiting in the queue are written together (one file write for
//! a burst), then each is answered with its PARAM_VALUE; a storage command
//! writes the sets before it first.

use std::path::PathBuf;
use std::sync::Arc;

use tokio::sync::mpsc;

use super::router::{ack, SharedParams};
use super::Inbox;
use crate::link::dialect::{apm, Msg};
use crate::link::param_server::{statustext, SetOutcome};
use crate::params::{self, ParamSet, UnknownNames};

/// Work for the writer.
#[derive(Debug)]
pub(super) enum PersistJob {
    /// A valid PARAM_SET: parameter `index` becomes `value`; a PARAM_ERROR
    /// goes to `from` if it cannot be saved.
    Set {
        index: usize,
        value: f32,
        from: (u8, u8),
    },
    /// MAV_CMD_PREFLIGHT_STORAGE param1: 0 load, 1 save, 2 reset; the ACK
    /// goes to `from`.
    Storage { action: u8, from: (u8, u8) },
}

/// Jobs written with one file write at most.
const BATCH: usize = 1024;

/// What the writer reads and updates.
pub(super) struct Persister {
    pub params: SharedParams,
    pub inbox: Arc<Inbox>,
    /// the answer queue (every GCS)
    pub out: mpsc::Sender<Msg>,
    /// `None`: nothing is written.
    pub parm_path: Option<PathBuf>,
}

/// Sets applied to the working copy and not yet saved: (index, sender).
type Pending = Vec<(usize, (u8, u8))>;

impl Persister {
    pub(super) async fn run(self, mut rx: mpsc::Receiver<PersistJob>) {
        while let Some(first) = rx.recv().await {
            let mut batch = vec![first];
            while batch.len() < BATCH {
                match rx.try_recv() {
                    Ok(job) => batch.push(job),
                    Err(_) => break,
                }
            }
            self.run_batch(batch).await;
        }
    }

    async fn run_batch(&self, batch: Vec<PersistJob>) {
        let mut working = self.params.current();
        let mut pending: Pending = Vec::new();
        for job in batch {
            match job {
                PersistJob::Set { index, value, from } => {
                    let name = params::specs().get(index).map_or("", |s| s.name);
                    match working.set(name, value) {
                        Ok(_) => pending.push((index, from)),
                        // the router checked it against the same table
                        Err(e) => self.refuse(name, e.to_string(), from).await,
                    }
                }
                PersistJob::Storage { action, from } => {
                    self.flush(&mut working, &mut pending).await;
                    let (result, text) = self.storage(action, &mut working).await;
                    self.send(ack(apm::MavCmd::MAV_CMD_PREFLIGHT_STORAGE, result, from))
                        .await;
                    for m in statustext(apm::MavSeverity::MAV_SEVERITY_INFO, &text) {
                        self.send(m).await;
                    }
                }
            }
        }
        self.flush(&mut working, &mut pending).await;
    }

    /// Saves `working` when sets wait on it; then they are applied and
    /// answered, or, if the file cannot take them, dropped and refused.
    async fn flush(&self, working: &mut ParamSet, pending: &mut Pending) {
        if pending.is_empty() {
            return;
        }
        match save(&self.parm_path, working.clone()).await {
            Ok(()) => {
                self.commit(working.clone());
                for (index, _) in pending.drain(..) {
                    if let Some(v) = self.params.with(|s| s.param_value(index)) {
                        self.send(v).await;
                    }
                }
            }
            Err(e) => {
                *working = self.params.current();
                tracing::error!("param save failed: {e}; {} sets refused", pending.len());
                for (index, from) in pending.drain(..) {
                    let name = params::specs().get(index).map_or("", |s| s.name);
                    self.refuse(name, format!("{name} not saved: {e}"), from)
                        .await;
                }
            }
        }
    }

    /// The current value, a PARAM_ERROR to `from` and a STATUSTEXT.
    async fn refuse(&self, name: &str, reason: String, from: (u8, u8)) {
        let outcome = self.params.with(|s| {
            s.refuse(
                name,
                reason,
                apm::MavParamError::MAV_PARAM_ERROR_PERMISSION_DENIED,
                from,
            )
        });
        if let SetOutcome::Refused { replies, .. } = outcome {
            for m in replies {
                self.send(m).await;
            }
        }
    }

    async fn send(&self, m: Msg) {
        let _ = self.out.send(m).await;
    }

    /// A saved or loaded set becomes the network side's and the control
    /// loop's at once.
    fn commit(&self, p: ParamSet) {
        self.params.replace(p.clone());
        self.inbox.put_params(p);
    }

    async fn storage(&self, action: u8, working: &mut ParamSet) -> (apm::MavResult, String) {
        let failed = |e: String| {
            (
                apm::MavResult::MAV_RESULT_FAILED,
                format!("param save failed: {e}"),
            )
        };
        match action {
            0 => {
                let Some(path) = self.parm_path.clone() else {
                    return (
                        apm::MavResult::MAV_RESULT_DENIED,
                        "no parameter file".into(),
                    );
                };
                let shown = path.display().to_string();
                let load = move || ParamSet::load_parm_with(&path, UnknownNames::Skip);
                match tokio::task::spawn_blocking(load).await {
                    Ok(Ok((p, skipped))) => {
                        for s in &skipped {
                            tracing::warn!("{s}");
                        }
                        *working = p.clone();
                        self.commit(p);
                        let skipped = match skipped.len() {
                            0 => String::new(),
                            n => format!(", {n} unknown names skipped"),
                        };
                        (
                            apm::MavResult::MAV_RESULT_ACCEPTED,
                            format!("params loaded from {shown}{skipped}"),
                        )
                    }
                    Ok(Err(e)) => (
                        apm::MavResult::MAV_RESULT_FAILED,
                        format!("param load failed: {e}"),
                    ),
                    Err(e) => (
                        apm::MavResult::MAV_RESULT_FAILED,
                        format!("param load failed: {e}"),
                    ),
                }
            }
            1 => match save(&self.parm_path, working.clone()).await {
                Ok(()) => (apm::MavResult::MAV_RESULT_ACCEPTED, "params saved".into()),
                Err(e) => failed(e),
            },
            2 => {
                let d = ParamSet::defaults();
                match save(&self.parm_path, d.clone()).await {
                    Ok(()) => {
                        *working = d.clone();
                        self.commit(d);
                        (
                            apm::MavResult::MAV_RESULT_ACCEPTED,
                            "params reset to defaults".into(),
                        )
                    }
                    Err(e) => failed(e),
                }
            }
            _ => (
                apm::MavResult::MAV_RESULT_DENIED,
                format!("PREFLIGHT_STORAGE param1={action} not supported"),
            ),
        }
    }
}

/// Writes `params` to `path` (temp file + rename), off the async threads.
async fn save(path: &Option<PathBuf>, params: ParamSet) -> Result<(), String> {
    let Some(path) = path.clone() else {
        return Ok(());
    };
    tokio::task::spawn_blocking(move || params.save_parm_atomic(&path))
        .await
        .map_err(|e| e.to_string())?
        .map_err(|e| e.to_string())
}
