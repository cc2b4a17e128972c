//! Key expressions, all under the per-run namespace `skein/<run-id>/…`, built in one place.

/// Key builder for one run.
#[derive(Debug, Clone)]
pub struct Keys {
    root: String,
}

impl Keys {
    pub fn new(run_id: &str) -> Self {
        Self {
            root: format!("skein/{run_id}"),
        }
    }
    /// Every key of the run (what a router between hosts forwards).
    pub fn all(&self) -> String {
        format!("{}/**", self.root)
    }
    /// World → agent sensed state.
    pub fn state(&self, id: &str) -> String {
        format!("{}/state/{id}", self.root)
    }
    /// Agent → world actuator command.
    pub fn cmd(&self, id: &str) -> String {
        format!("{}/cmd/{id}", self.root)
    }
    /// All command keys (world subscription).
    pub fn cmd_all(&self) -> String {
        format!("{}/cmd/*", self.root)
    }
    /// Agent → out-neighbours shared state.
    pub fn share(&self, id: &str) -> String {
        format!("{}/share/{id}", self.root)
    }
    /// Leader → world and pinned agents.
    pub fn leader(&self) -> String {
        format!("{}/leader/state", self.root)
    }
    /// World → leader tick requests.
    pub fn clock(&self) -> String {
        format!("{}/clock", self.root)
    }
    /// World → everyone, end of run.
    pub fn end(&self) -> String {
        format!("{}/end", self.root)
    }
    /// Agent → world: events an agent observed (edges dropped and restored).
    pub fn event(&self, id: &str) -> String {
        format!("{}/event/{id}", self.root)
    }
    /// All agent event keys.
    pub fn event_all(&self) -> String {
        format!("{}/event/*", self.root)
    }
    /// Launcher → world: injected faults.
    pub fn fault(&self) -> String {
        format!("{}/fault", self.root)
    }
    /// Liveliness token of a process (`role` is `world`, `leader` or `agent`).
    pub fn alive(&self, role: &str, id: &str) -> String {
        format!("{}/alive/{role}/{id}", self.root)
    }
    /// All liveliness tokens of one role.
    pub fn alive_all(&self, role: &str) -> String {
        format!("{}/alive/{role}/*", self.root)
    }
    /// Last path segment of a key (the id).
    pub fn last(key: &str) -> &str {
        key.rsplit('/').next().unwrap_or(key)
    }
}
