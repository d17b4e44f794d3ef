//! `hil-cli model`: the walking model served to the transfer process, one model tick a
//! request.

use crate::Peer;
use vpp_model::{Model, ModelKind, Sample};

use super::{lost_of, realtime_start, Ended, ServeError};
use crate::proxy::{topic, MODEL_MESSAGES};
use crate::wire::{self, Kind, ModelReply, ModelRequest, State};
use crate::{IpcOptions, Link};
use hil_run::run_config::RunConfig;

/// The model process: the amputee model of `config`, stepped on the transfer process's
/// requests.
pub fn serve_model(options: &IpcOptions, config: &RunConfig) -> Result<Ended, ServeError> {
    let mut link = Link::new(options, Peer::Model)?;
    realtime_start(options, Peer::Model);
    let mut model = Model::new(&config.model, ModelKind::Amputee)?;
    let requests = link.pair_inbox::<ModelRequest>(topic::MODEL_REQUEST, MODEL_MESSAGES)?;
    let replies = link.pair_outbox::<ModelReply>(topic::MODEL_REPLY, MODEL_MESSAGES)?;
    link.status(State::Ready, 0, None)?;
    let mut reply = ModelReply::default();
    loop {
        let req = match link.wait_for(&requests, Peer::Transfer, &[], |_| true) {
            Ok(r) => r,
            Err(e) => {
                let ended = lost_of(e, model.tick())?;
                if let Ended::Safe { lost, tick, .. } = &ended {
                    link.status(State::Safe, *tick, Some(*lost))?;
                }
                return Ok(ended);
            }
        };
        reply.header = req.header.reply();
        match req.header.kind() {
            Ok(Kind::Hello) => {
                link.check_layout(Peer::Transfer, &req.header)?;
                reply.sample = Sample::default();
                reply.events = Default::default();
                reply.state = wire::ModelState::of(&model, None);
            }
            Ok(Kind::Step) => match model.step_into(&req.wrench, &mut reply.sample) {
                Ok(events) => {
                    reply.events = wire::encode_events(&events);
                    reply.state = wire::ModelState::of(&model, None);
                }
                Err(e) => {
                    reply.events = Default::default();
                    reply.state = wire::ModelState::of(&model, Some(&e));
                }
            },
            _ => {
                link.status(State::Done, model.tick(), None)?;
                return Ok(Ended::Done);
            }
        }
        replies.send(reply)?;
    }
}
