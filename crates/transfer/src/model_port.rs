//! The numerical part as the HiL loop sees it: the walking model in this process, or a proxy
//! of one in another process.
//!
//! [`crate::HilLoop`] reads the interface command of the model's current state (Figure 2: the
//! motion the foot is given), hands it the interface wrench of the tick, and steps it. The
//! in-process model ([`vpp_model::Model`]) implements [`NumericalModel`] directly; hil-cli's
//! iceoryx2 proxy implements it by sending the wrench to the model process and waiting for the
//! new state, so one loop serves both and the two give the same trajectory bit for bit.

use vpp_model::{GaitEvent, InterfaceCommand, InterfaceWrench, Leg, LegPhase, Model, Sample};

/// Why a numerical model could not step.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ModelFault {
    /// The model itself refused the input or diverged.
    #[error(transparent)]
    Step(#[from] vpp_model::StepError),
    /// The model runs in another process, which died or stopped answering (its name).
    #[error("the {0} process died or stopped answering")]
    Lost(&'static str),
}

/// The walking model of a HiL run (the amputee model of Section 3.1).
pub trait NumericalModel {
    /// Integer tick of the model clock.
    fn tick(&self) -> u64;

    /// The model's time step dT_hat, s.
    fn time_step_s(&self) -> f64;

    /// The model's body weight m g, N.
    fn body_weight_n(&self) -> f64;

    /// The interface command of the current state (before the next step).
    fn interface_command(&self) -> InterfaceCommand;

    /// The phase of `leg` in the current state.
    fn phase(&self, leg: Leg) -> LegPhase;

    /// True once the model has fallen.
    fn has_fallen(&self) -> bool;

    /// One step with the interface wrench `input`: the sample of the step's start goes to
    /// `out`, the events of the tick are returned.
    fn step_into(
        &mut self,
        input: &InterfaceWrench,
        out: &mut Sample,
    ) -> Result<[Option<GaitEvent>; 4], ModelFault>;
}

impl NumericalModel for Model {
    fn tick(&self) -> u64 {
        Model::tick(self)
    }

    fn time_step_s(&self) -> f64 {
        Model::time_step_s(self)
    }

    fn body_weight_n(&self) -> f64 {
        self.mass_kg() * self.gravity_mps2()
    }

    fn interface_command(&self) -> InterfaceCommand {
        Model::interface_command(self)
    }

    fn phase(&self, leg: Leg) -> LegPhase {
        Model::phase(self, leg)
    }

    fn has_fallen(&self) -> bool {
        Model::has_fallen(self)
    }

    fn step_into(
        &mut self,
        input: &InterfaceWrench,
        out: &mut Sample,
    ) -> Result<[Option<GaitEvent>; 4], ModelFault> {
        Ok(Model::step_into(self, input, out)?)
    }
}

/// A borrowed model is a model (the loop can run over a proxy its caller keeps).
impl<M: NumericalModel + ?Sized> NumericalModel for &mut M {
    fn tick(&self) -> u64 {
        (**self).tick()
    }

    fn time_step_s(&self) -> f64 {
        (**self).time_step_s()
    }

    fn body_weight_n(&self) -> f64 {
        (**self).body_weight_n()
    }

    fn interface_command(&self) -> InterfaceCommand {
        (**self).interface_command()
    }

    fn phase(&self, leg: Leg) -> LegPhase {
        (**self).phase(leg)
    }

    fn has_fallen(&self) -> bool {
        (**self).has_fallen()
    }

    fn step_into(
        &mut self,
        input: &InterfaceWrench,
        out: &mut Sample,
    ) -> Result<[Option<GaitEvent>; 4], ModelFault> {
        (**self).step_into(input, out)
    }
}
