//! The model's channels: its state, the legs, the interface wrench and command, the events;
//! and their reading back into a [`vpp_model::Sample`].

use super::{f2, n2, FiniteOrNull, Scales};
use serde::{Deserialize, Serialize};
use vpp_model::{EventKind, GaitEvent, InterfaceCommand, InterfaceWrench, Leg, LegSample, Sample};

/// Energies, J.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, Default)]
pub struct EnergyMsg {
    /// Kinetic energy, J.
    pub kinetic_j: FiniteOrNull,
    /// Potential energy, J.
    pub potential_j: FiniteOrNull,
    /// Spring energy, J.
    pub spring_j: FiniteOrNull,
    /// Cumulative damper dissipation, J.
    pub damper_dissipated_j: FiniteOrNull,
    /// Kinetic + potential + spring, J.
    pub mechanical_j: FiniteOrNull,
}

/// `/model/state`: the trunk (CoM, pitch, hip, VPP), the residual leg, the energies.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, Default)]
pub struct ModelStateMsg {
    /// Model tick (time = tick * time step).
    pub tick: u64,
    /// Model time, s.
    pub time_s: FiniteOrNull,
    /// CoM position `[x, y]`, m.
    pub com_m: [FiniteOrNull; 2],
    /// CoM velocity `[x, y]`, m/s.
    pub com_velocity_mps: [FiniteOrNull; 2],
    /// Forward speed (CoM x velocity), m/s.
    pub speed_mps: FiniteOrNull,
    /// Trunk pitch phi_VPP, rad (positive forward).
    pub pitch_rad: FiniteOrNull,
    /// Trunk pitch rate, rad/s.
    pub pitch_rate_radps: FiniteOrNull,
    /// Hip position, m.
    pub hip_m: [FiniteOrNull; 2],
    /// VPP position, m.
    pub vpp_m: [FiniteOrNull; 2],
    /// Residual leg length l_u, m (amputee only).
    pub upper_length_m: FiniteOrNull,
    /// dl_u/dt, m/s.
    pub upper_rate_mps: FiniteOrNull,
    /// Energies.
    pub energy: EnergyMsg,
    /// The body weight m g, N (constant: the reference line of the GRF plots).
    pub body_weight_n: FiniteOrNull,
}

/// `/model/leg/left`, `/model/leg/right`: one leg of the model.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, Default)]
pub struct LegMsg {
    /// Model tick.
    pub tick: u64,
    /// Model time, s.
    pub time_s: FiniteOrNull,
    /// In stance.
    pub stance: bool,
    /// x_FP (null in swing), m.
    pub foot_point_x_m: FiniteOrNull,
    /// x_CoP (null in swing), m.
    pub cop_x_m: FiniteOrNull,
    /// Hip -> foot point distance, m.
    pub length_m: FiniteOrNull,
    /// Leg axis, foot point -> hip.
    pub axis_up: [FiniteOrNull; 2],
    /// CoP -> VPP unit vector (null in swing).
    pub cop_to_vpp: [FiniteOrNull; 2],
    /// Axial leg force, compression positive, N.
    pub axial_force_n: FiniteOrNull,
    /// Ground reaction force `[x, y]`, N.
    pub grf_n: [FiniteOrNull; 2],
    /// GRF in % of the body weight.
    pub grf_pct_bw: [FiniteOrNull; 2],
    /// Hip torque on the trunk, N m.
    pub hip_torque_n_m: FiniteOrNull,
    /// Hip torque / (m g l_0), dimensionless (Figure 10).
    pub hip_torque_normalised: FiniteOrNull,
    /// Leg angle alpha, rad.
    pub angle_rad: FiniteOrNull,
    /// gamma_VPP, rad (null in swing).
    pub gamma_rad: FiniteOrNull,
}

/// `/model/interface_wrench`: the interface wrench the model took at this tick (the replay's
/// input), leg frame.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, Default)]
pub struct InterfaceWrenchMsg {
    /// Model tick.
    pub tick: u64,
    /// Model time, s.
    pub time_s: FiniteOrNull,
    /// F_int,par, N.
    pub force_parallel_n: FiniteOrNull,
    /// F_int,perp, N.
    pub force_perpendicular_n: FiniteOrNull,
    /// M_int, N m.
    pub moment_n_m: FiniteOrNull,
    /// Contact flag.
    pub contact: bool,
}

/// `/model/interface_command`: what the model asks of the transfer system.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, Default)]
pub struct InterfaceCommandMsg {
    /// Model tick.
    pub tick: u64,
    /// Model time, s.
    pub time_s: FiniteOrNull,
    /// Interface point, m.
    pub position_m: [FiniteOrNull; 2],
    /// Interface point velocity, m/s.
    pub velocity_mps: [FiniteOrNull; 2],
    /// Leg axis, hip -> foot.
    pub axis_down: [FiniteOrNull; 2],
    /// alpha_R, rad.
    pub leg_angle_rad: FiniteOrNull,
    /// d alpha_R / dt, rad/s.
    pub leg_angle_rate_radps: FiniteOrNull,
    /// l_u, m.
    pub upper_length_m: FiniteOrNull,
    /// Hip -> foot point, m.
    pub leg_length_m: FiniteOrNull,
    /// Right leg in stance.
    pub stance: bool,
    /// x_FP,R, m.
    pub foot_point_x_m: FiniteOrNull,
    /// x_CoP,R, m.
    pub cop_x_m: FiniteOrNull,
}

/// One gait event.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct EventMsg {
    /// `left` or `right`.
    pub leg: String,
    /// `touch_down` or `take_off`.
    pub kind: String,
}

/// `/model/events`: the gait events of a tick (only ticks with events).
#[derive(Debug, Clone, Serialize, Deserialize, Default)]
pub struct EventsMsg {
    /// Model tick.
    pub tick: u64,
    /// Model time, s.
    pub time_s: FiniteOrNull,
    /// The events, in the model's order.
    pub events: Vec<EventMsg>,
}

/// The model channels of one sample.
pub fn model_state(s: &Sample, k: &Scales) -> ModelStateMsg {
    ModelStateMsg {
        tick: s.tick,
        time_s: FiniteOrNull(s.time_s),
        com_m: n2(s.com_m),
        com_velocity_mps: n2(s.com_velocity_mps),
        speed_mps: FiniteOrNull(s.com_velocity_mps[0]),
        pitch_rad: FiniteOrNull(s.pitch_rad),
        pitch_rate_radps: FiniteOrNull(s.pitch_rate_radps),
        hip_m: n2(s.hip_m),
        vpp_m: n2(s.vpp_m),
        upper_length_m: FiniteOrNull(s.upper_length_m),
        upper_rate_mps: FiniteOrNull(s.upper_rate_mps),
        energy: EnergyMsg {
            kinetic_j: FiniteOrNull(s.energy.kinetic_j),
            potential_j: FiniteOrNull(s.energy.potential_j),
            spring_j: FiniteOrNull(s.energy.spring_j),
            damper_dissipated_j: FiniteOrNull(s.energy.damper_dissipated_j),
            mechanical_j: FiniteOrNull(s.energy.mechanical_j()),
        },
        body_weight_n: FiniteOrNull(k.body_weight_n),
    }
}

/// A leg's channel.
pub fn leg(s: &Sample, l: &LegSample, k: &Scales) -> LegMsg {
    LegMsg {
        tick: s.tick,
        time_s: FiniteOrNull(s.time_s),
        stance: l.stance,
        foot_point_x_m: FiniteOrNull(l.foot_point_x_m),
        cop_x_m: FiniteOrNull(l.cop_x_m),
        length_m: FiniteOrNull(l.length_m),
        axis_up: n2(l.axis_up),
        cop_to_vpp: n2(l.cop_to_vpp),
        axial_force_n: FiniteOrNull(l.axial_force_n),
        grf_n: n2(l.grf_n),
        grf_pct_bw: n2(l.grf_n.map(|f| 100.0 * f / k.body_weight_n)),
        hip_torque_n_m: FiniteOrNull(l.hip_torque_n_m),
        hip_torque_normalised: FiniteOrNull(l.hip_torque_n_m / k.torque_scale_n_m),
        angle_rad: FiniteOrNull(l.angle_rad()),
        gamma_rad: FiniteOrNull(l.gamma_rad()),
    }
}

/// The interface wrench's channel.
pub fn interface_wrench(s: &Sample) -> InterfaceWrenchMsg {
    let w = &s.interface;
    InterfaceWrenchMsg {
        tick: s.tick,
        time_s: FiniteOrNull(s.time_s),
        force_parallel_n: FiniteOrNull(w.force_parallel_n),
        force_perpendicular_n: FiniteOrNull(w.force_perpendicular_n),
        moment_n_m: FiniteOrNull(w.moment_n_m),
        contact: w.contact,
    }
}

/// The interface command's channel.
pub fn interface_command(s: &Sample) -> InterfaceCommandMsg {
    let c = &s.command;
    InterfaceCommandMsg {
        tick: s.tick,
        time_s: FiniteOrNull(s.time_s),
        position_m: n2(c.position_m),
        velocity_mps: n2(c.velocity_mps),
        axis_down: n2(c.axis_down),
        leg_angle_rad: FiniteOrNull(c.leg_angle_rad),
        leg_angle_rate_radps: FiniteOrNull(c.leg_angle_rate_radps),
        upper_length_m: FiniteOrNull(c.upper_length_m),
        leg_length_m: FiniteOrNull(c.leg_length_m),
        stance: c.stance,
        foot_point_x_m: FiniteOrNull(c.foot_point_x_m),
        cop_x_m: FiniteOrNull(c.cop_x_m),
    }
}

/// The events' channel, `None` without events.
pub fn events(s: &Sample, e: &[Option<GaitEvent>; 4]) -> Option<EventsMsg> {
    if e.iter().all(Option::is_none) {
        return None;
    }
    Some(EventsMsg {
        tick: s.tick,
        time_s: FiniteOrNull(s.time_s),
        events: e
            .iter()
            .flatten()
            .map(|e| EventMsg {
                leg: leg_name(e.leg).to_string(),
                kind: match e.kind {
                    EventKind::TouchDown => "touch_down",
                    EventKind::TakeOff => "take_off",
                }
                .to_string(),
            })
            .collect(),
    })
}

/// `left` or `right`.
pub fn leg_name(l: Leg) -> &'static str {
    match l {
        Leg::Left => "left",
        Leg::Right => "right",
    }
}

/// The gait events of an events message.
pub fn parse_events(m: &EventsMsg) -> Option<[Option<GaitEvent>; 4]> {
    let mut out = [None; 4];
    if m.events.len() > 4 {
        return None;
    }
    for (o, e) in out.iter_mut().zip(&m.events) {
        let leg = match e.leg.as_str() {
            "left" => Leg::Left,
            "right" => Leg::Right,
            _ => return None,
        };
        let kind = match e.kind.as_str() {
            "touch_down" => EventKind::TouchDown,
            "take_off" => EventKind::TakeOff,
            _ => return None,
        };
        *o = Some(GaitEvent {
            tick: m.tick,
            leg,
            kind,
        });
    }
    Some(out)
}

fn leg_sample(m: &LegMsg) -> LegSample {
    LegSample {
        stance: m.stance,
        foot_point_x_m: m.foot_point_x_m.0,
        cop_x_m: m.cop_x_m.0,
        length_m: m.length_m.0,
        axis_up: f2(m.axis_up),
        cop_to_vpp: f2(m.cop_to_vpp),
        axial_force_n: m.axial_force_n.0,
        grf_n: f2(m.grf_n),
        hip_torque_n_m: m.hip_torque_n_m.0,
    }
}

/// The model sample back from its five channels (the derived fields are not read).
pub fn sample_from(
    st: &ModelStateMsg,
    left: &LegMsg,
    right: &LegMsg,
    w: &InterfaceWrenchMsg,
    c: &InterfaceCommandMsg,
) -> Sample {
    Sample {
        tick: st.tick,
        time_s: st.time_s.0,
        com_m: f2(st.com_m),
        com_velocity_mps: f2(st.com_velocity_mps),
        pitch_rad: st.pitch_rad.0,
        pitch_rate_radps: st.pitch_rate_radps.0,
        hip_m: f2(st.hip_m),
        vpp_m: f2(st.vpp_m),
        left: leg_sample(left),
        right: leg_sample(right),
        upper_length_m: st.upper_length_m.0,
        upper_rate_mps: st.upper_rate_mps.0,
        interface: interface_wrench_from(w),
        command: InterfaceCommand {
            position_m: f2(c.position_m),
            velocity_mps: f2(c.velocity_mps),
            axis_down: f2(c.axis_down),
            leg_angle_rad: c.leg_angle_rad.0,
            leg_angle_rate_radps: c.leg_angle_rate_radps.0,
            upper_length_m: c.upper_length_m.0,
            leg_length_m: c.leg_length_m.0,
            stance: c.stance,
            foot_point_x_m: c.foot_point_x_m.0,
            cop_x_m: c.cop_x_m.0,
        },
        energy: vpp_model::Energy {
            kinetic_j: st.energy.kinetic_j.0,
            potential_j: st.energy.potential_j.0,
            spring_j: st.energy.spring_j.0,
            damper_dissipated_j: st.energy.damper_dissipated_j.0,
        },
    }
}

/// The model's input back from its channel.
pub fn interface_wrench_from(w: &InterfaceWrenchMsg) -> InterfaceWrench {
    InterfaceWrench {
        force_parallel_n: w.force_parallel_n.0,
        force_perpendicular_n: w.force_perpendicular_n.0,
        moment_n_m: w.moment_n_m.0,
        contact: w.contact,
    }
}
