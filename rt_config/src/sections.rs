//! The sections of `cell.toml` after `[arm]`. Each has a documented `Default` with the figures of
//! `docs/rexarm-cell.md` and the seed, so a missing key takes a known value; the shipped file still
//! writes every key out.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};
pub use trajectory::TimeScaling as Scaling;

/// `[motion]`: how the planner and the servo loop's follower move the arm.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MotionConfig {
    /// Time scaling of the segments.
    pub scaling: Scaling,
    /// How far down the trajectory the follower puts the servos' setpoint, ms (seed III-C: the
    /// servos' proportional controller then saturates at the commanded speed).
    pub lookahead_ms: u32,
    /// The least moving speed the follower commands, rad/s. Must be above zero and at least one
    /// register unit: a Dynamixel reads a moving speed of 0 as "full speed, uncontrolled".
    pub min_speed_rad_s: f64,
    /// The shortest segment the planner produces, ms.
    pub min_segment_ms: u32,
    /// Dwell with the pump on before lifting, for the suction to build up, ms.
    pub pump_dwell_ms: u32,
    /// Dwell after the pump stops before moving away, ms; at least `gripper.release_delay_ms`.
    pub release_dwell_ms: u32,
    /// Acceleration bound of every joint the planner keeps, rad/s² (a vacuum grip peels under a
    /// hard swing; a cubic accelerates this hard at its ends, a trapezoid along its ramps). It
    /// bounds every segment that starts with the pump on.
    pub max_accel_rad_s2: f64,
    /// Acceleration bound of a segment that starts with the pump off (the cup holds nothing),
    /// rad/s²; at least `max_accel_rad_s2`.
    pub max_accel_empty_rad_s2: f64,
}

impl Default for MotionConfig {
    fn default() -> Self {
        Self {
            scaling: Scaling::Trapezoid,
            lookahead_ms: 60,
            min_speed_rad_s: 0.05,
            min_segment_ms: 40,
            pump_dwell_ms: 300,
            release_dwell_ms: 500,
            max_accel_rad_s2: 30.0,
            max_accel_empty_rad_s2: 120.0,
        }
    }
}

/// `[bus]`: the servos' half-duplex TTL Dynamixel bus.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BusConfig {
    /// Serial device (USB2AX: `/dev/ttyACM0`; USB2Dynamixel: `/dev/ttyUSB0`).
    pub port: String,
    /// Baud rate; one every servo model on the bus supports.
    pub baud: u32,
    /// Dynamixel protocol version, 1 or 2 (the AX-12A speaks 1 only).
    pub protocol: i64,
    /// How long the driver waits for a status packet, us; below one cycle (`realtime.period_us`).
    pub status_timeout_us: u32,
    /// Consecutive unanswered round-robin turns after which a servo is declared faulted.
    pub silent_turns_to_fault: u32,
    /// Return delay the driver writes to each servo at start-up, us (register 5, 2 us units;
    /// the factory value is 500 us).
    pub return_delay_us: u32,
}

impl Default for BusConfig {
    fn default() -> Self {
        Self {
            port: "/dev/ttyACM0".into(),
            baud: 1_000_000,
            protocol: 1,
            status_timeout_us: 400,
            silent_turns_to_fault: 8,
            return_delay_us: 0,
        }
    }
}

/// `[gripper]`: the Arduino that switches the vacuum pump.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GripperConfig {
    /// Serial device of the Arduino.
    pub port: String,
    /// Baud rate of the Arduino's sketch.
    pub baud: u32,
    /// How long to wait for `READY\n` after opening the port (which resets an Uno on the first
    /// open; the driver clears HUPCL, so its later opens find the board running), ms.
    pub ready_timeout_ms: u32,
    /// How long to wait for the answer to `'?'`, ms.
    pub answer_timeout_ms: u32,
    /// How long a block takes to fall after the pump stops, ms (0.2 to 0.5 s, seed VIII-A).
    pub release_delay_ms: u32,
    /// Effective diameter of the suction cup's sealed area (the lip's inner diameter), mm: the
    /// vacuum pulls on `pi d^2 / 4`.
    pub cup_diameter_mm: f64,
}

impl Default for GripperConfig {
    fn default() -> Self {
        Self {
            port: "/dev/ttyUSB1".into(),
            baud: 115_200,
            ready_timeout_ms: 3_000,
            answer_timeout_ms: 50,
            release_delay_ms: 350,
            cup_diameter_mm: 16.0,
        }
    }
}

/// Where camera frames come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CameraSource {
    /// The virtual cell's renderer.
    #[default]
    Virtual,
    /// A Kinect v1 through libfreenect.
    Freenect,
    /// Recorded frames from `camera.files_dir`.
    Files,
}

/// The Kinect frame size: the wire frame (`shared_types`) is fixed at 640x480.
pub const FRAME_WIDTH_PX: u32 = 640;
/// See [`FRAME_WIDTH_PX`].
pub const FRAME_HEIGHT_PX: u32 = 480;

/// `[camera]`: the Kinect v1 above the board.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CameraConfig {
    /// Frame source.
    pub source: CameraSource,
    /// Frame width, px; must be 640.
    pub width: u32,
    /// Frame height, px; must be 480.
    pub height: u32,
    /// Frame rate, Hz, 1..=30.
    pub rate_hz: u32,
    /// Distance from the depth lens to the board surface, mm.
    pub height_above_board_mm: f64,
    /// Offset of the depth lens from the RGB lens along the image x axis, mm.
    pub depth_lens_offset_mm: f64,
    /// Nominal RGB focal length along x, px.
    pub fx_px: f64,
    /// Nominal RGB focal length along y, px.
    pub fy_px: f64,
    /// Nominal RGB principal point x, px.
    pub cx_px: f64,
    /// Nominal RGB principal point y, px.
    pub cy_px: f64,
    /// `a` of the raw-disparity-to-depth formula `Z = a * tan(raw / b + c)`, metres.
    pub depth_a_m: f64,
    /// `b` of the formula, raw disparity units.
    pub depth_b_raw: f64,
    /// `c` of the formula, radians.
    pub depth_c_rad: f64,
    /// The raw value that means "no reading" (11-bit disparity: 2047).
    pub no_data_raw: u32,
    /// Directory of recorded frames for `source = "files"`; relative paths are relative to the
    /// directory of the config file.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub files_dir: Option<PathBuf>,
}

impl Default for CameraConfig {
    fn default() -> Self {
        Self {
            source: CameraSource::Virtual,
            width: FRAME_WIDTH_PX,
            height: FRAME_HEIGHT_PX,
            rate_hz: 30,
            height_above_board_mm: 940.0,
            depth_lens_offset_mm: 25.0,
            fx_px: 523.0,
            fy_px: 523.0,
            cx_px: 308.0,
            cy_px: 255.0,
            depth_a_m: 0.1236,
            depth_b_raw: 2842.5,
            depth_c_rad: 1.1863,
            no_data_raw: 2047,
            files_dir: None,
        }
    }
}

impl CameraConfig {
    /// Depth in metres of a raw disparity reading by the configured formula (no check for
    /// `no_data_raw`).
    pub fn depth_m(&self, raw: f64) -> f64 {
        self.depth_a_m * (raw / self.depth_b_raw + self.depth_c_rad).tan()
    }

    /// The raw reading the formula gives for a depth in metres (its inverse on the monotonic
    /// branch).
    pub fn raw_for_depth_m(&self, depth_m: f64) -> f64 {
        self.depth_b_raw * ((depth_m / self.depth_a_m).atan() - self.depth_c_rad)
    }
}

/// `[board]`: the white board the arm stands on, its base at the centre.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BoardConfig {
    /// Side of the square board, mm.
    pub size_mm: f64,
    /// Diameter of the board's reference marks (matt black discs), mm.
    pub fiducial_diameter_mm: f64,
    /// Centres of the reference marks in the world frame (x, y on the board surface), mm. At
    /// least four, on the board, outside the arm's reach; the layout must not be symmetric,
    /// so an image of the marks fixes the board's orientation.
    pub fiducials_mm: Vec<[f64; 2]>,
}

impl Default for BoardConfig {
    fn default() -> Self {
        Self {
            size_mm: 608.0,
            fiducial_diameter_mm: 20.0,
            fiducials_mm: vec![
                [-270.0, -270.0],
                [270.0, -270.0],
                [270.0, 270.0],
                [230.0, 270.0],
                [-270.0, 270.0],
            ],
        }
    }
}

/// The block colours the detector knows, in the tasks' colour order.
pub const BLOCK_COLORS: [&str; 8] = [
    "black", "red", "orange", "yellow", "green", "blue", "violet", "pink",
];

/// `[blocks]`: the wooden cubes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BlocksConfig {
    /// Edge of a cube, mm (the seed's 35; the armlab kits and the real frames use 38.1).
    pub size_mm: f64,
    /// Mass of a cube, g.
    pub mass_g: f64,
    /// Coulomb friction coefficient, block on block and block on board.
    pub friction: f64,
    /// Colour names, in the order tasks 2 and 3 line up and stack them; each one of
    /// [`BLOCK_COLORS`], no repeats.
    pub colors: Vec<String>,
}

impl Default for BlocksConfig {
    fn default() -> Self {
        Self {
            size_mm: 35.0,
            mass_g: 25.0,
            friction: 0.5,
            colors: BLOCK_COLORS.iter().map(|c| (*c).to_owned()).collect(),
        }
    }
}

/// `[task]`: where the tasks build and park, world frame (board surface, base axis, mm).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TaskConfig {
    /// Stack location `p_s` (seed VII-A), x, mm.
    pub stack_x_mm: f64,
    /// Stack location, y, mm.
    pub stack_y_mm: f64,
    /// Lift-up distance `h_l` above a block before picking it (seed Eq. 13), mm.
    pub lift_mm: f64,
    /// Holding pose `p_h` of the cup face between picks (seed VII-B), x, mm.
    pub hold_x_mm: f64,
    /// Holding pose, y, mm.
    pub hold_y_mm: f64,
    /// Holding pose, z above the board, mm.
    pub hold_z_mm: f64,
    /// Layers placed from the top; higher layers are placed from the side through a pre-place
    /// pose (seed VII-B, Eq. 14).
    pub top_place_layers: u32,
    /// Buffer area where stacked inputs are unstacked (task 3), lower x, mm.
    pub buffer_min_x_mm: f64,
    /// Buffer area, upper x, mm.
    pub buffer_max_x_mm: f64,
    /// Buffer area, lower y, mm.
    pub buffer_min_y_mm: f64,
    /// Buffer area, upper y, mm.
    pub buffer_max_y_mm: f64,
}

impl Default for TaskConfig {
    fn default() -> Self {
        Self {
            stack_x_mm: -150.0,
            stack_y_mm: 0.0,
            lift_mm: 50.0,
            hold_x_mm: 0.0,
            hold_y_mm: 120.0,
            hold_z_mm: 150.0,
            top_place_layers: 3,
            buffer_min_x_mm: 100.0,
            buffer_max_x_mm: 200.0,
            buffer_min_y_mm: -100.0,
            buffer_max_y_mm: 100.0,
        }
    }
}

/// `[sort]`: pick 'n sort's two colour zones, each a grid of spots on the board (world frame,
/// mm): `columns` along x by `rows` along y, `spacing_mm` apart, centred on the zone's centre.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SortConfig {
    /// The warm zone's colours; every other colour of `[blocks] colors` goes to the cool zone.
    pub warm_colors: Vec<String>,
    /// The warm zone's centre, x, mm.
    pub warm_x_mm: f64,
    /// The warm zone's centre, y, mm.
    pub warm_y_mm: f64,
    /// The cool zone's centre, x, mm.
    pub cool_x_mm: f64,
    /// The cool zone's centre, y, mm.
    pub cool_y_mm: f64,
    /// Spots per zone along x.
    pub columns: u32,
    /// Spots per zone along y.
    pub rows: u32,
    /// Between neighbouring spots' centres, mm.
    pub spacing_mm: f64,
}

impl Default for SortConfig {
    fn default() -> Self {
        Self {
            warm_colors: ["red", "orange", "yellow", "pink"]
                .map(str::to_owned)
                .to_vec(),
            warm_x_mm: 0.0,
            warm_y_mm: 175.0,
            cool_x_mm: 0.0,
            cool_y_mm: -175.0,
            columns: 4,
            rows: 2,
            spacing_mm: 50.0,
        }
    }
}

impl SortConfig {
    /// The spots of the warm (`warm`) or the cool zone, world x, y, mm, row by row.
    pub fn spots_mm(&self, warm: bool) -> Vec<[f64; 2]> {
        let (cx, cy) = if warm {
            (self.warm_x_mm, self.warm_y_mm)
        } else {
            (self.cool_x_mm, self.cool_y_mm)
        };
        let offset = |k: u32, n: u32| f64::from(k) - f64::from(n.saturating_sub(1)) / 2.0;
        (0..self.rows)
            .flat_map(|r| {
                (0..self.columns).map(move |c| {
                    [
                        cx + offset(c, self.columns) * self.spacing_mm,
                        cy + offset(r, self.rows) * self.spacing_mm,
                    ]
                })
            })
            .collect()
    }
}

/// A Linux scheduling policy.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SchedPolicy {
    /// `SCHED_FIFO`: fixed priority, runs until it blocks or a higher priority preempts it.
    #[default]
    Fifo,
    /// `SCHED_RR`: fixed priority with round-robin time slices among equal priorities.
    Rr,
    /// `SCHED_OTHER`: the default time-sharing scheduler (priority 0).
    Other,
}

impl SchedPolicy {
    /// The name as written in the config.
    pub fn name(self) -> &'static str {
        match self {
            SchedPolicy::Fifo => "fifo",
            SchedPolicy::Rr => "rr",
            SchedPolicy::Other => "other",
        }
    }

    /// Whether the policy takes a realtime priority (1..=99).
    pub fn is_realtime(self) -> bool {
        !matches!(self, SchedPolicy::Other)
    }
}

impl std::fmt::Display for SchedPolicy {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// `[realtime]`: how the servo loop's thread runs (applied by [`crate::realtime::apply`]).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RealtimeConfig {
    /// CPU core the loop's thread is pinned to.
    pub core: usize,
    /// Scheduling policy.
    pub policy: SchedPolicy,
    /// Priority: 1..=99 for `fifo` and `rr`, 0 for `other`.
    pub priority: i64,
    /// Lock all current and future pages in RAM (`mlockall`), so the loop never page-faults.
    pub mlockall: bool,
    /// Loop period, us.
    pub period_us: u32,
}

impl Default for RealtimeConfig {
    fn default() -> Self {
        Self {
            core: 1,
            policy: SchedPolicy::Fifo,
            priority: 80,
            mlockall: true,
            period_us: 1_000,
        }
    }
}

impl RealtimeConfig {
    /// The loop period in nanoseconds, for [`crate::timer::PeriodicTimer::new`].
    pub fn period_ns(&self) -> u64 {
        u64::from(self.period_us) * 1_000
    }
}
