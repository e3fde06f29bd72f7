//! The `.parm` writer (DESIGN.md §4 "Parameter files"): one task that
//! writes accepted parameter sets in order, atomically, and answers
//! MAV_CMD_PREFLIGHT_STORAGE (load, save, reset to the table's defaults).

use std::path::PathBuf;
use std::sync::Arc;

use tokio::sync::mpsc;

use super::router::{ack, SharedParams};
use super::Inbox;
use crate::link::dialect::{apm, Msg};
use crate::link::param_server::statustext;
use crate::params::ParamSet;

/// Work for the writer.
#[derive(Debug)]
pub(super) enum PersistJob {
    /// Write `params`, then send `replies`.
    Save { params: ParamSet, replies: Vec<Msg> },
    /// MAV_CMD_PREFLIGHT_STORAGE param1: 0 load, 1 save, 2 reset; the ACK
    /// goes to `from`.
    Storage { action: u8, from: (u8, u8) },
}

/// What the writer reads and updates.
pub(super) struct Persister {
    pub params: SharedParams,
    pub inbox: Arc<Inbox>,
    /// the answer queue (every GCS)
    pub out: mpsc::Sender<Msg>,
    /// `None`: nothing is written.
    pub parm_path: Option<PathBuf>,
}

impl Persister {
    /// Serial writer of the `.parm` file: a reply that says "accepted" goes
    /// out only once the file holds the value.
    pub(super) async fn run(self, mut rx: mpsc::Receiver<PersistJob>) {
        while let Some(job) = rx.recv().await {
            match job {
                PersistJob::Save { params, replies } => {
                    if let Err(e) = save(&self.parm_path, params).await {
                        for m in statustext(
                            apm::MavSeverity::MAV_SEVERITY_ERROR,
                            &format!("param save failed: {e}"),
                        ) {
                            self.send(m).await;
                        }
                    }
                    for m in replies {
                        self.send(m).await;
                    }
                }
                PersistJob::Storage { action, from } => {
                    let (result, text) = self.storage(action).await;
                    self.send(ack(apm::MavCmd::MAV_CMD_PREFLIGHT_STORAGE, result, from))
                        .await;
                    for m in statustext(apm::MavSeverity::MAV_SEVERITY_INFO, &text) {
                        self.send(m).await;
                    }
                }
            }
        }
    }

    async fn send(&self, m: Msg) {
        let _ = self.out.send(m).await;
    }

    /// A loaded or reset set becomes the network side's and the control
    /// loop's at once.
    fn replace(&self, p: ParamSet) {
        self.params.replace(p.clone());
        self.inbox.put_params(p);
    }

    async fn storage(&self, action: u8) -> (apm::MavResult, String) {
        match action {
            0 => {
                let Some(path) = self.parm_path.clone() else {
                    return (
                        apm::MavResult::MAV_RESULT_DENIED,
                        "no parameter file".into(),
                    );
                };
                let shown = path.display().to_string();
                match tokio::task::spawn_blocking(move || ParamSet::load_parm(&path)).await {
                    Ok(Ok(p)) => {
                        self.replace(p);
                        (
                            apm::MavResult::MAV_RESULT_ACCEPTED,
                            format!("params loaded from {shown}"),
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
            1 => match save(&self.parm_path, self.params.current()).await {
                Ok(()) => (apm::MavResult::MAV_RESULT_ACCEPTED, "params saved".into()),
                Err(e) => (
                    apm::MavResult::MAV_RESULT_FAILED,
                    format!("param save failed: {e}"),
                ),
            },
            2 => {
                let d = ParamSet::defaults();
                self.replace(d.clone());
                match save(&self.parm_path, d).await {
                    Ok(()) => (
                        apm::MavResult::MAV_RESULT_ACCEPTED,
                        "params reset to defaults".into(),
                    ),
                    Err(e) => (
                        apm::MavResult::MAV_RESULT_FAILED,
                        format!("param save failed: {e}"),
                    ),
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
