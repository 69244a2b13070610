//! Where a swarm's steps spend their time on the device (`magswarm bench swarm --breakdown`):
//! each dispatch of a step submitted and waited for alone, its wall time added to its stage.
//! The sum is a little over a pipelined run's (one submit and wait per dispatch instead of one
//! per 64 steps); the shares are what the breakdown is for. docs/gpu.md, "Where a swarm step goes".

use super::kernel::Kernel;

/// One kind of dispatch of a swarm step (src/gpu/swarm.rs, `SwarmRun::step_dispatches`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StepStage {
    /// Clears the indirect dispatch arguments and counts the step.
    Reset,
    /// Picks, per group of 64 robots and magnet, the field kernel and its orders.
    Plan,
    /// Turns the plan's counts into the indirect workgroup counts of the work lists.
    Finalize,
    /// One magnet's field at the robots (or at the tile nodes) by one specialised kernel.
    Field(Kernel),
    /// Batched design runs: every robot's own design's field, in one dispatch.
    BatchedField,
    /// The field at the robots interpolated from the workspace tiles' nodes.
    TileInterpolation,
    /// The force, velocity and position of every robot (eq. 20).
    Step,
    /// Many steps in one dispatch: field and step of every robot, its state in registers.
    Fused,
}

impl std::fmt::Display for StepStage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Reset => write!(f, "reset (dispatch arguments)"),
            Self::Plan => write!(f, "plan (kernel per group and magnet)"),
            Self::Finalize => write!(f, "finalize (workgroup counts)"),
            Self::Field(k) => write!(f, "field: {k}"),
            Self::BatchedField => write!(f, "field: batched designs"),
            Self::TileInterpolation => write!(f, "tile interpolation"),
            Self::Step => write!(f, "step (force, velocity, position)"),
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

    /// Seconds of the field stages (the kernels and the tile interpolation).
    pub fn field_seconds(&self) -> f64 {
        self.stages
            .iter()
            .filter(|s| {
                matches!(
                    s.stage,
                    StepStage::Field(_) | StepStage::BatchedField | StepStage::TileInterpolation
                )
            })
            .map(|s| s.seconds)
            .sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stages_add_up_in_order_of_first_use() {
        let mut p = StepProfile::new(10);
        p.add(StepStage::Reset, 0.5);
        p.add(StepStage::Field(Kernel::Near), 2.0);
        p.add(StepStage::Field(Kernel::Far([3, 3, 2])), 1.0);
        p.add(StepStage::Reset, 0.25);
        p.add(StepStage::Step, 4.0);
        assert_eq!(p.stages.len(), 4);
        assert_eq!(p.stages[0].stage, StepStage::Reset);
        assert_eq!(p.stages[0].dispatches, 2);
        assert_eq!(p.stages[0].seconds, 0.75);
        assert_eq!(p.total(), 7.75);
        assert_eq!(p.field_seconds(), 3.0);
        assert_eq!(
            StepStage::Field(Kernel::Near).to_string(),
            "field: near (closed form)"
        );
    }
}
