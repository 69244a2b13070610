//! Where a swarm's steps spend their time on the device (`magswarm bench swarm --breakdown`):
//! each dispatch submitted and waited for alone, its wall time added to its stage (the tile
//! nodes' field once per actuator pose, then the fused dispatches). docs/gpu.md, "Where a swarm
//! step goes".

/// One kind of dispatch of a swarm's steps.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StepStage {
    /// The field at the workspace tiles' nodes for the fused steps, once per actuator pose.
    TileNodes,
    /// Many steps in one dispatch: field and step of every robot, its state in registers.
    Fused,
}

impl std::fmt::Display for StepStage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::TileNodes => write!(f, "tile nodes (their field, once per actuator pose)"),
            Self::Fused => write!(f, "fused steps (field and step, many per dispatch)"),
        }
    }
}

/// One stage's share of a [`StepProfile`].
#[derive(Debug, Clone, PartialEq)]
pub struct StageTime {
    /// The stage.
    pub stage: StepStage,
    /// Its dispatches over all profiled steps.
    pub dispatches: usize,
    /// Its workgroups in the last profiled step (indirect counts read back from the device;
    /// the plan changes them as robots move).
    pub workgroups_last_step: u64,
    /// Seconds, each dispatch submitted and waited for alone.
    pub seconds: f64,
}

/// Where `steps` steps of a swarm of `robots` robots spent their time, stage by stage, in the
/// order the stages first ran.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct StepProfile {
    /// Robots.
    pub robots: usize,
    /// Steps profiled.
    pub steps: u64,
    /// Per stage.
    pub stages: Vec<StageTime>,
}

impl StepProfile {
    /// An empty profile.
    pub fn new(robots: usize) -> Self {
        Self {
            robots,
            ..Self::default()
        }
    }

    /// One dispatch of `stage` took `seconds`.
    pub(super) fn add(&mut self, stage: StepStage, seconds: f64) {
        match self.stages.iter_mut().find(|s| s.stage == stage) {
            Some(s) => {
                s.dispatches += 1;
                s.seconds += seconds;
            }
            None => self.stages.push(StageTime {
                stage,
                dispatches: 1,
                workgroups_last_step: 0,
                seconds,
            }),
        }
    }

    /// Seconds of all stages.
    pub fn total(&self) -> f64 {
        self.stages.iter().map(|s| s.seconds).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stages_add_up_in_order_of_first_use() {
        let mut p = StepProfile::new(10);
        p.add(StepStage::TileNodes, 0.5);
        p.add(StepStage::Fused, 2.0);
        p.add(StepStage::Fused, 1.25);
        assert_eq!(p.stages.len(), 2);
        assert_eq!(p.stages[0].stage, StepStage::TileNodes);
        assert_eq!(p.stages[1].dispatches, 2);
        assert_eq!(p.stages[1].seconds, 3.25);
        assert_eq!(p.total(), 3.75);
    }
}
