//! The virtual servo bus: six [`VirtualServo`]s on one half-duplex Dynamixel Protocol 1.0 line.
//!
//! Pure: bytes come in with the time they were read ([`VirtualBus::receive`]), replies go out
//! with the time they are due ([`Reply::due_ns`]), and [`VirtualBus::advance`] moves the joints
//! to a given time. No I/O and no clock inside, so the lockstep mode can run it on a virtual
//! clock.
//!
//! Timing of a reply: the instruction's bytes occupy the wire from when they were read (or when
//! the wire is free) for their wire time at the baud; the servo waits its return delay
//! (register 5); its status packet takes its own wire time; `due_ns` is when its last byte has
//! arrived at the master. Instructions act when their bytes are read.
//!
//! No reply to: the broadcast id (except BULK_READ's listed servos), a bad checksum, a servo
//! whose status return level forbids it, an id nobody has, a servo whose baud-rate register does
//! not match the line.

mod faults;

pub use faults::{FaultConfig, FaultInjector, FaultStats, FractionError, Verdict};

use dynamixel::DecodeError;
use dynamixel::model::{Model, wire_time_ns};
use dynamixel::proto1::{
    BROADCAST_ID, BulkReadEntries, Decoder, Frame, Instruction, MAX_PACKET_LEN, Status,
    StatusErrors,
};
use kinematics::dynamics::ArmInertia;
use kinematics::{JOINTS, Joints};
use rt_config::JointConfig;

use crate::drive::{self, JointDrive};
use crate::guide::Guide;
use crate::servo::{CONTROL_STEP_S, Outcome, ServoSetup, VirtualServo};

/// Longest step of the motion integration, ns: the servos' control step
/// ([`CONTROL_STEP_S`]); the arm's dynamics and the guide hand are evaluated at least this often.
pub const MAX_STEP_NS: u64 = (CONTROL_STEP_S * 1e9) as u64;

/// One status packet and when its last byte reaches the master.
#[derive(Clone)]
pub struct Reply {
    /// When to hand the bytes to the master (CLOCK_MONOTONIC ns on the shell's clock).
    pub due_ns: u64,
    /// The answering servo's id.
    pub id: u8,
    len: usize,
    bytes: [u8; MAX_PACKET_LEN],
}

impl Reply {
    /// The packet as it goes on the wire (possibly corrupted by the fault injector).
    pub fn as_bytes(&self) -> &[u8] {
        self.bytes.get(..self.len).unwrap_or_default()
    }
}

impl std::fmt::Debug for Reply {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "Reply {{ due_ns: {}, id: {}, bytes: {:02X?} }}",
            self.due_ns,
            self.id,
            self.as_bytes()
        )
    }
}

/// Everything the bus is built from.
#[derive(Debug, Clone)]
pub struct BusSetup {
    /// The line's baud rate, bps (the cell's `bus.baud`).
    pub baud_bps: u32,
    /// The servos, in joint order (base first).
    pub servos: [ServoSetup; JOINTS],
    /// The joints, for the joint <-> servo angle conversions.
    pub joints: [JointConfig; JOINTS],
    /// The arm the servos carry: its links' inertia and weight on the joints (`None`: the servos
    /// turn only their own rotors, no gravity).
    pub arm: Option<ArmInertia>,
    /// Fault injection on the status packets.
    pub faults: FaultConfig,
    /// The scripted hand that moves the torque-off arm.
    pub guide: Option<Guide>,
}

/// Counters of the bus.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct BusStats {
    /// Instruction packets decoded with a good checksum.
    pub instructions: u64,
    /// Candidate packets with a bad checksum (never answered).
    pub checksum_errors: u64,
    /// Status packets produced (before fault injection).
    pub replies: u64,
    /// Instructions no servo answered (broadcast, unknown id, status return level, baud).
    pub unanswered: u64,
    /// Bytes that belonged to no packet.
    pub garbage_bytes: u64,
}

/// An active session of the guide hand.
#[derive(Debug, Clone, Copy, PartialEq)]
struct HandSession {
    start_ns: u64,
    start_joint_rad: Joints,
}

/// The six servos on the line, the decoder, the wire's timing and the fault injector.
#[derive(Debug, Clone)]
pub struct VirtualBus {
    baud_bps: u32,
    servos: [VirtualServo; JOINTS],
    joints: [JointConfig; JOINTS],
    arm: Option<ArmInertia>,
    /// The face the arm's end bears on, from the world ([`crate::contact`]).
    support: Option<world::Support>,
    guide: Option<Guide>,
    hand: Option<HandSession>,
    decoder: Decoder,
    faults: FaultInjector,
    now_ns: u64,
    wire_free_ns: u64,
    stats: BusStats,
}

impl VirtualBus {
    /// The bus at time `now_ns`, every servo at its power-on state (torque off).
    pub fn new(setup: BusSetup, now_ns: u64) -> Self {
        Self {
            baud_bps: setup.baud_bps,
            servos: setup.servos.map(VirtualServo::new),
            joints: setup.joints,
            arm: setup.arm,
            support: None,
            guide: setup.guide,
            hand: None,
            decoder: Decoder::for_instructions(),
            faults: FaultInjector::new(setup.faults),
            now_ns,
            wire_free_ns: now_ns,
            stats: BusStats::default(),
        }
    }

    /// Bytes read from the line at `now_ns`: advances the joints to `now_ns`, executes every
    /// complete instruction and appends the replies to `out` (in the order they are due).
    pub fn receive(&mut self, now_ns: u64, bytes: &[u8], out: &mut Vec<Reply>) {
        self.advance(now_ns);
        let torque_before = self.torque_enabled();
        let start_ns = now_ns.max(self.wire_free_ns);
        let garbage_before = self.decoder.stats().garbage_bytes;
        // Bytes of the packets decoded so far in this call: where on the wire each one ends.
        let mut on_wire = 0usize;
        let mut rest = bytes;
        loop {
            let n = self.decoder.push(rest);
            rest = rest.get(n..).unwrap_or_default();
            while self.next_packet(start_ns, &mut on_wire, out) {}
            if rest.is_empty() || n == 0 {
                break;
            }
        }
        self.stats.garbage_bytes += self.decoder.stats().garbage_bytes - garbage_before;
        self.update_hand(now_ns, torque_before);
    }

    /// Decodes and executes one packet; `false` when more bytes are needed.
    fn next_packet(&mut self, start_ns: u64, on_wire: &mut usize, out: &mut Vec<Reply>) -> bool {
        let Self {
            decoder,
            servos,
            faults,
            stats,
            wire_free_ns,
            baud_bps,
            ..
        } = self;
        let Some(frame) = decoder.next_frame() else {
            return false;
        };
        *on_wire += match &frame {
            Ok(f) => f.wire_len(),
            // A bad candidate loses its first byte; the rest is scanned again.
            Err(_) => 1,
        };
        let frame_end_ns = start_ns + wire_time_ns(*on_wire, *baud_bps);
        let mut line = Line {
            servos,
            faults,
            stats,
            wire_free_ns,
            baud_bps: *baud_bps,
            at_ns: frame_end_ns,
            out,
        };
        match frame {
            Err(DecodeError::Checksum { .. }) => line.stats.checksum_errors += 1,
            Err(_) => line.stats.unanswered += 1,
            Ok(frame) => {
                line.stats.instructions += 1;
                line.execute(&frame);
            }
        }
        true
    }

    /// Moves every joint to `now_ns` (earlier times are ignored) on the servos' control grid:
    /// steps of [`MAX_STEP_NS`] from the bus's start, as a servo's firmware runs on its own clock,
    /// so where the calls fall never changes the motion. Each step: each servo's firmware sets its
    /// duty, the arm's dynamics move the six joints together ([`crate::drive`]), the guide hand
    /// moves the limp ones.
    pub fn advance(&mut self, now_ns: u64) {
        while self.now_ns + MAX_STEP_NS <= now_ns {
            let before = (self.servo_positions_rad(), self.servo_velocities_rad_s());
            self.step_joints(MAX_STEP_NS as f64 * 1e-9);
            self.now_ns += MAX_STEP_NS;
            self.drive_hand();
            // Limp, at rest, held by stiction, no hand: nothing moves until a command.
            let still = self.hand.is_none()
                && self.servos.iter().all(|s| !s.drives())
                && before == (self.servo_positions_rad(), self.servo_velocities_rad_s())
                && before.1.iter().all(|v| *v == 0.0);
            if still {
                self.now_ns += (now_ns - self.now_ns) / MAX_STEP_NS * MAX_STEP_NS;
            }
        }
    }

    /// One control step of `dt_s` for all six servos and the arm.
    fn step_joints(&mut self, dt_s: f64) {
        let q = self.joint_positions_rad();
        let qd: Joints =
            std::array::from_fn(|i| self.joints[i].sign() * self.servos[i].velocity_rad_s());
        let (mass, external) = match &self.arm {
            Some(arm) => {
                let t = arm.terms(&q, &qd);
                let mut ext: Joints = std::array::from_fn(|j| t.gravity_nm[j] + t.bias_nm[j]);
                let mut mass = t.mass_kg_m2;
                if let Some(s) = &self.support {
                    crate::contact::bear(arm, s, &q, &qd, dt_s, &mut mass, &mut ext);
                }
                (mass, ext)
            }
            None => ([[0.0; JOINTS]; JOINTS], [0.0; JOINTS]),
        };
        let drives: [JointDrive; JOINTS] = std::array::from_fn(|i| {
            let (joint, servo) = (&self.joints[i], &mut self.servos[i]);
            let (lo, hi) = servo.range_rad();
            let (a, b) = (
                joint.joint_from_servo_rad(lo),
                joint.joint_from_servo_rad(hi),
            );
            JointDrive {
                motor: servo.motor(),
                // joint = sign * (servo - offset): the joint-frame duty is sign * duty.
                duty: servo.control(dt_s).map(|d| joint.sign() * d),
                range_rad: (a.min(b), a.max(b)),
            }
        });
        let s = drive::step(&mass, &external, &drives, &q, &qd, dt_s);
        for (i, (servo, joint)) in self.servos.iter_mut().zip(&self.joints).enumerate() {
            servo.settle(
                joint.servo_from_joint_rad(s.q_rad[i]),
                joint.sign() * s.qd_rad_s[i],
                joint.sign() * s.motor_nm[i],
                dt_s,
            );
        }
    }

    /// The face the arm's end bears on from now on (the world's [`world::World::support`]), or
    /// none: it pushes back on the joints when the end presses into it.
    pub fn set_support(&mut self, support: Option<world::Support>) {
        self.support = support;
    }

    /// A block held at the cup from now on (`kg`, its centre `beyond_mm` past the cup face), or
    /// none: its weight and inertia load the joints.
    pub fn set_payload(&mut self, payload: Option<(f64, f64)>) {
        if let Some(arm) = &mut self.arm {
            arm.set_payload(payload);
        }
    }

    /// Starts the guide hand when a servo's torque goes from on to off (not at power-on, when
    /// every servo is off), stops it when every servo's torque is on again.
    fn update_hand(&mut self, now_ns: u64, torque_before: [bool; JOINTS]) {
        if self.guide.is_none() {
            return;
        }
        let now = self.torque_enabled();
        let disabled = torque_before.iter().zip(&now).any(|(was, is)| *was && !*is);
        if self.hand.is_none() && disabled {
            self.hand = Some(HandSession {
                start_ns: now_ns,
                start_joint_rad: self.joint_positions_rad(),
            });
        } else if self.hand.is_some() && now.iter().all(|on| *on) {
            self.hand = None;
        }
    }

    fn drive_hand(&mut self) {
        let (Some(guide), Some(hand)) = (&self.guide, self.hand) else {
            return;
        };
        let t_ns = self.now_ns.saturating_sub(hand.start_ns);
        let (q, dq) = guide.sample(&hand.start_joint_rad, t_ns);
        for (i, (servo, joint)) in self.servos.iter_mut().zip(&self.joints).enumerate() {
            servo.move_by_hand(joint.servo_from_joint_rad(q[i]), joint.sign() * dq[i]);
        }
    }

    /// The line was cut (bus outage): bytes half received are lost.
    pub fn link_lost(&mut self) {
        self.decoder.clear();
    }

    /// The time the joints have been advanced to, ns.
    pub fn now_ns(&self) -> u64 {
        self.now_ns
    }

    /// The servos, joint order.
    pub fn servos(&self) -> &[VirtualServo; JOINTS] {
        &self.servos
    }

    /// Shaft speeds, servo frame rad/s, joint order.
    pub fn servo_velocities_rad_s(&self) -> Joints {
        std::array::from_fn(|i| self.servos[i].velocity_rad_s())
    }

    /// Shaft angles, servo frame rad (0 at the centre tick), joint order, unquantised.
    pub fn servo_positions_rad(&self) -> Joints {
        std::array::from_fn(|i| self.servos[i].position_rad())
    }

    /// Joint angles in the motor frame (what `rexarm fk` takes), rad, unquantised.
    pub fn joint_positions_rad(&self) -> Joints {
        std::array::from_fn(|i| self.joints[i].joint_from_servo_rad(self.servos[i].position_rad()))
    }

    /// Torque enable of each servo, joint order.
    pub fn torque_enabled(&self) -> [bool; JOINTS] {
        std::array::from_fn(|i| self.servos[i].torque_enabled())
    }

    /// Whether the guide hand is moving the limp servos.
    pub fn hand_active(&self) -> bool {
        self.hand.is_some()
    }

    /// Overload alarms tripped, all servos.
    pub fn overload_trips(&self) -> u32 {
        self.servos.iter().map(VirtualServo::overload_trips).sum()
    }

    /// Bus counters.
    pub fn stats(&self) -> BusStats {
        self.stats
    }

    /// Fault-injection counters.
    pub fn fault_stats(&self) -> FaultStats {
        self.faults.stats()
    }
}

/// The servos as one instruction sees them, and where their replies go.
struct Line<'a> {
    servos: &'a mut [VirtualServo; JOINTS],
    faults: &'a mut FaultInjector,
    stats: &'a mut BusStats,
    wire_free_ns: &'a mut u64,
    baud_bps: u32,
    at_ns: u64,
    out: &'a mut Vec<Reply>,
}

impl Line<'_> {
    fn execute(&mut self, frame: &Frame<'_>) {
        let id = frame.id();
        let instruction = match Instruction::from_frame(frame) {
            Ok(i) => i,
            Err(_) => {
                // A known opcode with parameters that do not fit: the instruction error bit.
                let answered = self.each_addressed(id, |servo, line| {
                    if servo_level(line, servo) >= 1 {
                        line.reply(
                            servo,
                            Outcome {
                                errors: StatusErrors::INSTRUCTION,
                                len: 0,
                            },
                            &[],
                        );
                    }
                });
                if !answered {
                    self.stats.unanswered += 1;
                }
                return;
            }
        };
        let replies_before = self.stats.replies;
        match instruction {
            Instruction::Ping { id } => {
                self.each_addressed(id, |servo, line| {
                    if id != BROADCAST_ID {
                        line.reply(
                            servo,
                            Outcome {
                                errors: StatusErrors::empty(),
                                len: 0,
                            },
                            &[],
                        );
                    }
                });
            }
            Instruction::Read {
                id,
                address,
                length,
            } if id != BROADCAST_ID => {
                self.each_addressed(id, |servo, line| {
                    let mut data = [0u8; MAX_PACKET_LEN];
                    let outcome = line.servos[servo].read(address, length, &mut data);
                    if servo_level(line, servo) >= 1 {
                        line.reply(servo, outcome, data.get(..outcome.len).unwrap_or_default());
                    }
                });
            }
            Instruction::Read { .. } => {}
            Instruction::Write { id, address, data } => {
                self.unicast_ack(id, |s| s.write(address, data));
            }
            Instruction::RegWrite { id, address, data } => {
                self.unicast_ack(id, |s| s.reg_write(address, data));
            }
            Instruction::Action { id } => self.unicast_ack(id, VirtualServo::action),
            Instruction::Reset { id } => {
                // The status goes out first (from the old id), then the table is reset.
                self.unicast_ack(id, |_| Outcome {
                    errors: StatusErrors::empty(),
                    len: 0,
                });
                self.each_addressed(id, |servo, line| line.servos[servo].factory_reset());
            }
            Instruction::SyncWrite {
                address, entries, ..
            } => {
                for (entry_id, data) in entries {
                    self.each_addressed(entry_id, |servo, line| {
                        line.servos[servo].write(address, data);
                    });
                }
            }
            Instruction::BulkRead { entries } => self.bulk_read(entries),
        }
        if self.stats.replies == replies_before {
            self.stats.unanswered += 1;
        }
    }

    /// BULK_READ: each listed servo answers in turn, after the one before it; a silent one
    /// (absent, an AX-12A, muted) leaves the rest of the list waiting forever.
    fn bulk_read(&mut self, entries: BulkReadEntries<'_>) {
        for entry in entries.iter() {
            let mut answered = false;
            self.each_addressed(entry.id, |servo, line| {
                if line.servos[servo].model() != Model::Mx28 || answered {
                    return;
                }
                let mut data = [0u8; MAX_PACKET_LEN];
                let outcome = line.servos[servo].read(entry.address, entry.length, &mut data);
                if servo_level(line, servo) >= 1 {
                    let params = data.get(..outcome.len).unwrap_or_default();
                    line.reply(servo, outcome, params);
                    answered = true;
                }
            });
            if !answered {
                break;
            }
        }
    }

    /// Calls `f` for every servo with this id (or every servo for broadcast) that hears the
    /// line; returns whether there was one.
    fn each_addressed(&mut self, id: u8, mut f: impl FnMut(usize, &mut Self)) -> bool {
        let mut any = false;
        for i in 0..JOINTS {
            let servo = &self.servos[i];
            if (id == BROADCAST_ID || servo.id() == id) && servo.hears(self.baud_bps) {
                any = true;
                f(i, self);
            }
        }
        any
    }

    /// A WRITE-like instruction: applied by every addressed servo, acknowledged by a unicast one
    /// whose status return level is 2.
    fn unicast_ack(&mut self, id: u8, mut apply: impl FnMut(&mut VirtualServo) -> Outcome) {
        self.each_addressed(id, |servo, line| {
            let level = servo_level(line, servo);
            let outcome = apply(&mut line.servos[servo]);
            if id != BROADCAST_ID && level >= 2 {
                line.reply(servo, outcome, &[]);
            }
        });
    }

    /// Encodes servo `index`'s status packet, times it, passes it through the fault injector.
    fn reply(&mut self, index: usize, outcome: Outcome, params: &[u8]) {
        let servo = &self.servos[index];
        let mut reply = Reply {
            due_ns: 0,
            id: servo.id(),
            len: 0,
            bytes: [0; MAX_PACKET_LEN],
        };
        let status = Status {
            id: servo.id(),
            // A latched alarm rides on every status packet.
            errors: outcome.errors | servo.alarms(),
            params,
        };
        let Ok(len) = status.encode(&mut reply.bytes) else {
            return;
        };
        reply.len = len;
        self.stats.replies += 1;
        let start = self.at_ns.max(*self.wire_free_ns) + servo.return_delay_ns();
        let end = start + wire_time_ns(len, self.baud_bps);
        *self.wire_free_ns = end;
        // The next servo of a BULK_READ answers after this one.
        self.at_ns = end;
        let verdict = self.faults.judge(len);
        if verdict.drop {
            return;
        }
        if let Some((i, mask)) = verdict.corrupt
            && let Some(b) = reply.bytes.get_mut(i)
        {
            *b ^= mask;
        }
        reply.due_ns = end + verdict.delay_ns;
        self.out.push(reply);
    }
}

fn servo_level(line: &Line<'_>, index: usize) -> u8 {
    line.servos[index].status_return_level()
}

#[cfg(test)]
mod tests;
