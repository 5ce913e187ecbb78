use super::*;
use crate::setup::{SimOptions, bus_setup};
use dynamixel::SyncWriteEntries;
use dynamixel::control_table::{self as ct, goal_and_speed};
use dynamixel::proto1::{BulkReadEntries, BulkReadEntry};

fn cell() -> rt_config::CellConfig {
    rt_config::CellConfig::load(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../config/cell.toml"
    ))
    .unwrap()
}

fn bus_with(faults: FaultConfig, guide: Option<Guide>) -> VirtualBus {
    let options = SimOptions {
        start_joint_deg: [0.0; JOINTS],
        return_delay_us: 0,
        faults,
        guide,
    };
    VirtualBus::new(bus_setup(&cell(), &options).unwrap(), 0)
}

fn bus() -> VirtualBus {
    bus_with(FaultConfig::default(), None)
}

fn send(bus: &mut VirtualBus, now_ns: u64, i: Instruction<'_>) -> Vec<Reply> {
    let p = i.to_packet().unwrap();
    let mut out = Vec::new();
    bus.receive(now_ns, p.as_bytes(), &mut out);
    out
}

fn status(r: &Reply) -> Status<'_> {
    Status::decode(r.as_bytes()).unwrap()
}

#[test]
fn ping_answers_with_the_right_id_and_timing() {
    let mut b = bus();
    for id in 1..=6u8 {
        let r = send(&mut b, 1_000_000 * u64::from(id), Instruction::Ping { id });
        assert_eq!(r.len(), 1);
        assert_eq!(status(&r[0]).id, id);
        // 6 bytes each way at 1 Mbps.
        assert_eq!(r[0].due_ns, 1_000_000 * u64::from(id) + 120_000);
    }
    assert!(send(&mut b, 10_000_000, Instruction::Ping { id: 7 }).is_empty());
    assert!(send(&mut b, 11_000_000, Instruction::Ping { id: BROADCAST_ID }).is_empty());
    assert_eq!(b.stats().unanswered, 2);
}

#[test]
fn read_returns_model_numbers_and_the_return_delay_counts() {
    let mut b = bus();
    let r = send(
        &mut b,
        0,
        Instruction::Read {
            id: 3,
            address: 0,
            length: 2,
        },
    );
    assert_eq!(status(&r[0]).word(0), Some(29));
    let r = send(
        &mut b,
        1_000_000,
        Instruction::Read {
            id: 6,
            address: 0,
            length: 2,
        },
    );
    assert_eq!(status(&r[0]).word(0), Some(12));
    // 250 units = 500 us of return delay on servo 6.
    send(
        &mut b,
        2_000_000,
        Instruction::Write {
            id: 6,
            address: 5,
            data: &[250],
        },
    );
    let r = send(
        &mut b,
        3_000_000,
        Instruction::Read {
            id: 6,
            address: 36,
            length: 2,
        },
    );
    assert_eq!(r[0].due_ns, 3_000_000 + 80_000 + 500_000 + 80_000);
    assert_eq!(status(&r[0]).word(0), Some(512));
}

#[test]
fn bad_checksum_and_broadcast_get_no_reply() {
    let mut b = bus();
    let mut p = Instruction::Ping { id: 1 }
        .to_packet()
        .unwrap()
        .as_bytes()
        .to_vec();
    *p.last_mut().unwrap() ^= 0x55;
    let mut out = Vec::new();
    b.receive(0, &p, &mut out);
    assert!(out.is_empty());
    assert_eq!(b.stats().checksum_errors, 1);
    // Broadcast write: applied everywhere, answered by nobody.
    let r = send(
        &mut b,
        1_000_000,
        Instruction::Write {
            id: BROADCAST_ID,
            address: 24,
            data: &[1],
        },
    );
    assert!(r.is_empty());
    assert_eq!(b.torque_enabled(), [true; JOINTS]);
    // A good packet right after garbage is still answered.
    let mut bytes = vec![0x00, 0xFF, 0x13];
    bytes.extend_from_slice(Instruction::Ping { id: 2 }.to_packet().unwrap().as_bytes());
    b.receive(2_000_000, &bytes, &mut out);
    assert_eq!(out.len(), 1);
}

#[test]
fn error_bits_come_back_in_the_status() {
    let mut b = bus();
    // Shoulder goal beyond its CCW limit (125 deg = tick 3470).
    let r = send(
        &mut b,
        0,
        Instruction::Write {
            id: 2,
            address: 30,
            data: &[0xFF, 0x0F],
        },
    );
    assert_eq!(status(&r[0]).errors, StatusErrors::ANGLE_LIMIT);
    let r = send(
        &mut b,
        1_000_000,
        Instruction::Write {
            id: 2,
            address: 32,
            data: &[0xFF, 0x07],
        },
    );
    assert_eq!(status(&r[0]).errors, StatusErrors::RANGE);
    let r = send(&mut b, 2_000_000, Instruction::Action { id: 2 });
    assert_eq!(status(&r[0]).errors, StatusErrors::INSTRUCTION);
    // A SYNC_WRITE addressed to one servo decodes but is not a valid instruction: the
    // instruction bit from that servo.
    let mut frame = vec![0xFF, 0xFF, 0x02, 0x06, 0x83, 0x1E, 0x01, 0x02, 0x05];
    frame.push(dynamixel::proto1::checksum(&frame[2..]));
    let mut out = Vec::new();
    b.receive(3_000_000, &frame, &mut out);
    assert_eq!(out.len(), 1);
    assert_eq!(status(&out[0]).errors, StatusErrors::INSTRUCTION);
    // A READ with three parameters never frames (the decoder drops it as garbage): silence.
    let mut frame = vec![0xFF, 0xFF, 0x02, 0x05, 0x02, 0x24, 0x02, 0x00];
    frame.push(dynamixel::proto1::checksum(&frame[2..]));
    out.clear();
    b.receive(4_000_000, &frame, &mut out);
    assert!(out.is_empty());
}

#[test]
fn status_return_level_mutes_writes_then_reads() {
    let mut b = bus();
    send(
        &mut b,
        0,
        Instruction::Write {
            id: 1,
            address: 16,
            data: &[1],
        },
    );
    assert!(
        send(
            &mut b,
            1_000_000,
            Instruction::Write {
                id: 1,
                address: 25,
                data: &[1]
            }
        )
        .is_empty()
    );
    assert_eq!(
        send(
            &mut b,
            2_000_000,
            Instruction::Read {
                id: 1,
                address: 25,
                length: 1
            }
        )
        .len(),
        1
    );
    send(
        &mut b,
        3_000_000,
        Instruction::Write {
            id: 1,
            address: 16,
            data: &[0],
        },
    );
    assert!(
        send(
            &mut b,
            4_000_000,
            Instruction::Read {
                id: 1,
                address: 25,
                length: 1
            }
        )
        .is_empty()
    );
    assert_eq!(
        send(&mut b, 5_000_000, Instruction::Ping { id: 1 }).len(),
        1
    );
}

#[test]
fn sync_write_moves_the_joints_by_the_servos_law() {
    let mut b = bus();
    send(
        &mut b,
        0,
        Instruction::Write {
            id: BROADCAST_ID,
            address: 24,
            data: &[1],
        },
    );
    let speed = Model::Mx28.moving_speed_from_rad_s(1.0).unwrap();
    let data: Vec<[u8; 4]> = (0..6)
        .map(|i| {
            let model = if i < 3 { Model::Mx28 } else { Model::Ax12a };
            let s = model.moving_speed_from_rad_s(1.0).unwrap();
            goal_and_speed(model.rad_to_ticks(0.5).unwrap(), s)
        })
        .collect();
    let pairs: Vec<(u8, &[u8])> = data
        .iter()
        .enumerate()
        .map(|(i, d)| (i as u8 + 1, &d[..]))
        .collect();
    let r = send(
        &mut b,
        1_000_000,
        Instruction::SyncWrite {
            address: ct::GOAL_POSITION.address,
            data_len: 4,
            entries: SyncWriteEntries::new(&pairs),
        },
    );
    assert!(r.is_empty());
    b.advance(201_000_000);
    let q = b.joint_positions_rad();
    let v = f64::from(speed) * Model::Mx28.speed_unit_rad_s();
    // The setpoints walk at 1 rad/s; the shafts follow a few hundredths behind.
    let setpoint = b.servos()[1].setpoint_rad();
    assert!((setpoint - 0.2 * v).abs() < 1e-9, "{setpoint}");
    assert!(q[1] < setpoint && q[1] > setpoint - 0.05, "{q:?}");
    b.advance(3_000_000_000);
    let q = b.joint_positions_rad();
    for (j, qi) in q.iter().enumerate() {
        // Within the friction band of the goal, and the shoulder and elbow sag under the arm's
        // weight by the P term's error (0.158 * 32 duty per rad).
        assert!((qi - 0.5).abs() < 0.06, "joint {j}: {q:?}");
    }
    // The shoulder leans: gravity shows in its load, CW (bit 10) for a forward lean.
    let load = b.servos()[1].register(ct::PRESENT_LOAD);
    let frac = dynamixel::model::present_load_fraction(load).unwrap();
    assert!(frac.abs() > 0.02, "{load:#x}");
}

#[test]
fn bulk_read_answers_mx_servos_in_order_and_stops_at_a_silent_one() {
    let mut b = bus();
    let entries = [
        BulkReadEntry {
            id: 1,
            address: 36,
            length: 2,
        },
        BulkReadEntry {
            id: 3,
            address: 0,
            length: 2,
        },
        BulkReadEntry {
            id: 4,
            address: 36,
            length: 2,
        },
        BulkReadEntry {
            id: 2,
            address: 36,
            length: 2,
        },
    ];
    let r = send(
        &mut b,
        0,
        Instruction::BulkRead {
            entries: BulkReadEntries::new(&entries),
        },
    );
    assert_eq!(r.len(), 2);
    assert_eq!(status(&r[0]).id, 1);
    assert_eq!(status(&r[1]).word(0), Some(29));
    assert!(r[1].due_ns > r[0].due_ns);
    assert_eq!(r[1].due_ns - r[0].due_ns, 80_000);
}

#[test]
fn a_read_behind_a_sync_write_waits_for_the_wire() {
    let mut b = bus();
    let d = [0u8, 8, 100, 0];
    let pairs: Vec<(u8, &[u8])> = (1..=6).map(|i| (i as u8, &d[..])).collect();
    let mut bytes = Instruction::SyncWrite {
        address: 30,
        data_len: 4,
        entries: SyncWriteEntries::new(&pairs),
    }
    .to_packet()
    .unwrap()
    .as_bytes()
    .to_vec();
    bytes.extend_from_slice(
        Instruction::Read {
            id: 2,
            address: 36,
            length: 2,
        }
        .to_packet()
        .unwrap()
        .as_bytes(),
    );
    let mut out = Vec::new();
    b.receive(0, &bytes, &mut out);
    // 38 + 8 bytes out, 8 back: 540 us.
    assert_eq!(out.len(), 1);
    assert_eq!(out[0].due_ns, 540_000);
}

#[test]
fn faults_hit_the_configured_fractions_reproducibly() {
    let faults = FaultConfig {
        corrupt: 0.1,
        drop: 0.1,
        delay: 0.2,
        delay_ns: 2_000_000,
        seed: 7,
    };
    let run = || {
        let mut b = bus_with(faults, None);
        let mut outcome = Vec::new();
        for k in 0..3000u64 {
            let r = send(
                &mut b,
                k * 1_000_000,
                Instruction::Read {
                    id: 1 + (k % 6) as u8,
                    address: 36,
                    length: 2,
                },
            );
            outcome.push(r.first().map(|r| {
                (
                    r.due_ns - k * 1_000_000,
                    Status::decode(r.as_bytes()).is_ok(),
                )
            }));
        }
        (outcome, b.fault_stats())
    };
    let (a, stats) = run();
    assert_eq!(a, run().0);
    let dropped = a.iter().filter(|o| o.is_none()).count() as f64 / 3000.0;
    let corrupt = a.iter().filter(|o| matches!(o, Some((_, false)))).count() as f64 / 3000.0;
    let late = a
        .iter()
        .filter(|o| matches!(o, Some((d, _)) if *d > 1_000_000))
        .count() as f64
        / 3000.0;
    assert!((dropped - 0.1).abs() < 0.02, "{stats:?}");
    assert!((corrupt - 0.09).abs() < 0.02, "{stats:?}");
    assert!((late - 0.18).abs() < 0.03, "{stats:?}");
}

#[test]
fn the_guide_hand_moves_the_limp_arm_from_the_torque_off_moment() {
    let text = "[[pose]]\nt_ms = 1000\njoints_deg = [30, 20, -10, 0, 0, 0]\n";
    let guide = Guide::from_toml_str(text, "g.toml", cell().joints()).unwrap();
    let mut b = bus_with(FaultConfig::default(), Some(guide));
    // Limp at power-on: the hand waits for a torque-off.
    b.advance(2_000_000_000);
    assert_eq!(b.joint_positions_rad(), [0.0; JOINTS]);
    send(
        &mut b,
        2_000_000_000,
        Instruction::Write {
            id: BROADCAST_ID,
            address: 24,
            data: &[1],
        },
    );
    send(
        &mut b,
        3_000_000_000,
        Instruction::Write {
            id: BROADCAST_ID,
            address: 24,
            data: &[0],
        },
    );
    assert!(b.hand_active());
    b.advance(3_500_000_000);
    let q = b.joint_positions_rad();
    assert!((q[0] - 15f64.to_radians()).abs() < 1e-9, "{q:?}");
    b.advance(5_000_000_000);
    let q = b.joint_positions_rad();
    assert!((q[1] - 20f64.to_radians()).abs() < 1e-9, "{q:?}");
    // The present position register reads the hand's pose, quantised.
    let r = send(
        &mut b,
        5_000_000_000,
        Instruction::Read {
            id: 1,
            address: 36,
            length: 2,
        },
    );
    assert_eq!(
        status(&r[0]).word(0),
        Model::Mx28.rad_to_ticks(30f64.to_radians()).ok()
    );
    // Torque back on everywhere: the session ends and the arm holds.
    send(
        &mut b,
        6_000_000_000,
        Instruction::Write {
            id: BROADCAST_ID,
            address: 24,
            data: &[1],
        },
    );
    assert!(!b.hand_active());
}

#[test]
fn servos_on_another_baud_do_not_hear_the_line() {
    let mut b = bus();
    send(
        &mut b,
        0,
        Instruction::Write {
            id: 3,
            address: 4,
            data: &[34],
        },
    );
    assert!(send(&mut b, 1_000_000, Instruction::Ping { id: 3 }).is_empty());
    // RESET replies, then the servo is id 1 at 57 600: two servos answer id 1 no more.
    let r = send(&mut b, 2_000_000, Instruction::Reset { id: 2 });
    assert_eq!(r.len(), 1);
    assert_eq!(
        send(&mut b, 3_000_000, Instruction::Ping { id: 1 }).len(),
        1
    );
    assert!(send(&mut b, 4_000_000, Instruction::Ping { id: 2 }).is_empty());
}

/// Drives a bus with a fixed script: SYNC_WRITEs of moving goals every ms and a READ of six
/// bytes from 36 half a millisecond later, with extra `advance` calls every `advance_every_ns`.
fn scripted_run(faults: FaultConfig, advance_every_ns: u64) -> (Vec<(u64, Vec<u8>)>, Joints) {
    let mut b = bus_with(faults, None);
    send(
        &mut b,
        0,
        Instruction::Write {
            id: BROADCAST_ID,
            address: 24,
            data: &[1],
        },
    );
    let mut log = Vec::new();
    for k in 1..400u64 {
        let t = k * 1_000_000;
        let mut s = t - 1_000_000;
        while s < t {
            b.advance(s);
            s += advance_every_ns;
        }
        let goal = (2048 + (k % 50) * 8) as u16;
        let d = goal_and_speed(goal, 300);
        let pairs = [(1u8, &d[..]), (2u8, &d[..])];
        let sync = Instruction::SyncWrite {
            address: 30,
            data_len: 4,
            entries: SyncWriteEntries::new(&pairs),
        };
        send(&mut b, t, sync);
        let read = Instruction::Read {
            id: 1 + (k % 2) as u8,
            address: 36,
            length: 6,
        };
        for r in send(&mut b, t + 500_000, read) {
            log.push((r.due_ns, r.as_bytes().to_vec()));
        }
    }
    (log, b.servo_positions_rad())
}

#[test]
fn the_same_inputs_give_the_same_replies_and_motion_bit_for_bit() {
    // What lockstep and replay rely on: the core depends on its inputs and times only.
    let faults = FaultConfig {
        corrupt: 0.2,
        drop: 0.1,
        delay: 0.3,
        delay_ns: 700_000,
        seed: 3,
    };
    let a = scripted_run(faults, 1_000_000);
    assert!(
        a == scripted_run(faults, 1_000_000),
        "two identical runs differ"
    );
    // Another cadence of advance calls: the same positions, speeds and loads (the servos step on
    // their own control grid, wherever the calls fall).
    let clean = FaultConfig::default();
    let (x, qx) = scripted_run(clean, 1_000_000);
    let (y, qy) = scripted_run(clean, 137_000);
    assert_eq!(x.len(), y.len());
    for ((tx, px), (ty, py)) in x.iter().zip(&y) {
        assert_eq!(tx, ty);
        assert_eq!(px[5..9], py[5..9], "position and speed at {tx}");
        let load = |p: &[u8]| i32::from(u16::from_le_bytes([p[9], p[10]]));
        assert_eq!(load(px), load(py), "load at {tx}: {px:?} {py:?}");
    }
    for (a, b) in qx.iter().zip(&qy) {
        assert!((a - b).abs() < 1e-9);
    }
}

/// Torque on, every joint sent to `goal_rad` at 1 rad/s.
fn send_goal(b: &mut VirtualBus, goal_rad: f64) {
    send(
        b,
        0,
        Instruction::Write {
            id: BROADCAST_ID,
            address: 24,
            data: &[1],
        },
    );
    let data: Vec<[u8; 4]> = (0..6)
        .map(|i| {
            let model = if i < 3 { Model::Mx28 } else { Model::Ax12a };
            let s = model.moving_speed_from_rad_s(1.0).unwrap();
            goal_and_speed(model.rad_to_ticks(goal_rad).unwrap(), s)
        })
        .collect();
    let pairs: Vec<(u8, &[u8])> = data
        .iter()
        .enumerate()
        .map(|(i, d)| (i as u8 + 1, &d[..]))
        .collect();
    send(
        b,
        1_000_000,
        Instruction::SyncWrite {
            address: ct::GOAL_POSITION.address,
            data_len: 4,
            entries: SyncWriteEntries::new(&pairs),
        },
    );
}

#[test]
fn a_face_in_the_way_stops_the_cup_on_its_lip_without_a_bounce() {
    let arm = cell().arm().clone();
    let (start, goal) = (arm.fk(&[0.0; JOINTS]), arm.fk(&[0.5; JOINTS]));
    // A face the cup meets 5 mm before its goal, square to its way in.
    let way = (start.translation_mm - goal.translation_mm).normalize();
    let face = goal.translation_mm + way * 5.0;
    let support = world::Support {
        tool_point_mm: [0.0; 3],
        face_point_mm: face.into(),
        normal: way.into(),
        soft_mm: 2.0,
        soft_n_per_mm: 1.6,
        rigid_n_per_mm: 200.0,
    };
    let depth = |b: &VirtualBus| support.depth_mm(&arm.fk(&b.joint_positions_rad()));
    let mut free = bus();
    send_goal(&mut free, 0.5);
    free.advance(3_000_000_000);
    assert!(depth(&free) > 4.0, "without the face: {}", depth(&free));
    let mut b = bus();
    b.set_support(Some(support));
    send_goal(&mut b, 0.5);
    b.advance(2_500_000_000);
    let mut seen = Vec::new();
    for k in 1..=500 {
        b.advance(2_500_000_000 + k * 1_000_000);
        seen.push(depth(&b));
    }
    let (lo, hi) = seen
        .iter()
        .fold((f64::MAX, f64::MIN), |(l, h), d| (l.min(*d), h.max(*d)));
    // It rests on the face: into the lip, not through the rigid stop, and still.
    assert!(lo > 0.0 && hi < 2.2, "depth {lo}..{hi} mm");
    assert!(hi - lo < 0.02, "depth {lo}..{hi} mm");
    assert_eq!(b.overload_trips(), 0);
}
