//! `oracle`: the world solves the scenario with full knowledge and sends each robot its
//! actions in `Setup`; the robot plays them.

use protocol::{Action, NodeId};

use super::{Policy, Solo};

pub struct Oracle {
    script: Vec<Action>,
}

impl Oracle {
    pub fn new(script: Vec<Action>) -> Oracle {
        Oracle { script }
    }
}

impl Policy for Oracle {
    fn subgoal(&mut self, _: Solo<'_>) -> Option<NodeId> {
        None
    }

    fn scripted(&mut self, step: u32) -> Option<Action> {
        Some(self.script.get(step as usize).copied().unwrap_or(Action::STAY))
    }
}
