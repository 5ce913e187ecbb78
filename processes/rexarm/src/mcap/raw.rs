//! The raw channels: each recorded iceoryx2 sample as its bytes, so `rexarm replay` can publish
//! it again exactly as it was.
//!
//! A raw channel's schema names the payload's iceoryx2 type name and size
//! ([`raw_schema`](super::schemas::raw_schema)); a reader refuses a channel whose type it does
//! not know or whose size is not this build's, and a message of any other size.

use iceoryx2::prelude::ZeroCopySend;
use shared_types::services::{self, Qos};
use shared_types::{
    ArmStateV1, ArmStatusV2, BlockDetectionsV1, CameraFrameV1, TaskStatusV2, WireError,
};

/// A wire sample that is recorded and replayed as its bytes.
///
/// # Safety
///
/// The implementing type is `#[repr(C)]` with no implicit padding (every byte of a value is
/// initialised, so its bytes may be read) and every bit pattern of its size is a valid value (it
/// holds only integers, floats and arrays of them: no `bool`, enum, reference or pointer), so
/// bytes may be copied into it. shared_types' layout rules promise both for every message.
pub unsafe trait RawSample: ZeroCopySend + core::fmt::Debug + 'static {
    /// The sample's own checks (`validate()`).
    fn check(&self) -> Result<(), WireError>;
}

// SAFETY (all five): shared_types messages are `#[repr(C)]`, pad every gap with explicit zeroed
// fields (layout tests pin their sizes) and hold only u8..u64, f64 and arrays of them, WireText
// being a byte array.
unsafe impl RawSample for ArmStateV1 {
    fn check(&self) -> Result<(), WireError> {
        self.validate()
    }
}
// SAFETY: see above.
unsafe impl RawSample for ArmStatusV2 {
    fn check(&self) -> Result<(), WireError> {
        self.validate()
    }
}
// SAFETY: see above.
unsafe impl RawSample for TaskStatusV2 {
    fn check(&self) -> Result<(), WireError> {
        self.validate()
    }
}
// SAFETY: see above.
unsafe impl RawSample for BlockDetectionsV1 {
    fn check(&self) -> Result<(), WireError> {
        self.validate()
    }
}
// SAFETY: see above.
unsafe impl RawSample for CameraFrameV1 {
    fn check(&self) -> Result<(), WireError> {
        self.validate()
    }
}

/// The bytes of a sample, as iceoryx2 carries them.
pub fn bytes_of<T: RawSample>(value: &T) -> &[u8] {
    // SAFETY: `RawSample` promises no padding, so all `size_of::<T>()` bytes are initialised;
    // the slice borrows `value`.
    unsafe { core::slice::from_raw_parts((value as *const T).cast::<u8>(), size_of::<T>()) }
}

/// A raw message that does not make a sample.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RawError {
    /// The message is not the payload's size.
    #[error("{len_bytes} bytes, but {type_name} is {size_bytes}")]
    Size {
        /// The payload's type name.
        type_name: &'static str,
        /// The message's length.
        len_bytes: usize,
        /// The payload's size.
        size_bytes: usize,
    },
    /// The bytes make a sample that fails its own checks.
    #[error("{type_name} fails its checks: {reason}")]
    Invalid {
        /// The payload's type name.
        type_name: &'static str,
        /// What `validate()` said.
        reason: WireError,
    },
}

/// Copies `bytes` into `dst` after checking their length, then checks the sample.
///
/// `dst` is left as the bytes made it even when the check fails; the caller must then not use
/// it.
pub fn fill_from<'a, T: RawSample>(
    bytes: &[u8],
    dst: &'a mut core::mem::MaybeUninit<T>,
    type_name: &'static str,
) -> Result<&'a mut T, RawError> {
    if bytes.len() != size_of::<T>() {
        return Err(RawError::Size {
            type_name,
            len_bytes: bytes.len(),
            size_bytes: size_of::<T>(),
        });
    }
    // SAFETY: `dst` is valid for `size_of::<T>()` bytes, which is `bytes.len()`, and the two do
    // not overlap (`dst` is exclusively borrowed). `RawSample` promises that every bit pattern
    // is a valid `T`, so after the copy `dst` is initialised.
    let value = unsafe {
        core::ptr::copy_nonoverlapping(bytes.as_ptr(), dst.as_mut_ptr().cast::<u8>(), bytes.len());
        dst.assume_init_mut()
    };
    value
        .check()
        .map_err(|reason| RawError::Invalid { type_name, reason })?;
    Ok(value)
}

/// The services a recording carries raw, one channel each.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum RawKind {
    /// `arm/state`, [`ArmStateV1`].
    ArmState,
    /// `arm/status`, [`ArmStatusV2`].
    ArmStatus,
    /// `task/status`, [`TaskStatusV2`].
    TaskStatus,
    /// `camera/frame`, [`CameraFrameV1`].
    CameraFrame,
    /// `vision/blocks`, [`BlockDetectionsV1`].
    VisionBlocks,
    /// `sim/truth`, [`BlockDetectionsV1`] (the virtual cell's truth).
    SimTruth,
}

impl RawKind {
    /// Every raw service, in channel order.
    pub const ALL: [Self; 6] = [
        Self::ArmState,
        Self::ArmStatus,
        Self::TaskStatus,
        Self::CameraFrame,
        Self::VisionBlocks,
        Self::SimTruth,
    ];

    /// The service's name below the namespace.
    pub const fn service(self) -> &'static str {
        match self {
            Self::ArmState => services::ARM_STATE,
            Self::ArmStatus => services::ARM_STATUS,
            Self::TaskStatus => services::TASK_STATUS,
            Self::CameraFrame => services::CAMERA_FRAME,
            Self::VisionBlocks => services::VISION_BLOCKS,
            Self::SimTruth => services::SIM_TRUTH,
        }
    }

    /// The payload's iceoryx2 type name (from the services' table).
    pub fn type_name(self) -> &'static str {
        services::TOPICS
            .iter()
            .find(|t| t.name == self.service())
            .map_or("?", |t| t.payload_type)
    }

    /// The payload's size, bytes.
    pub const fn size_bytes(self) -> usize {
        match self {
            Self::ArmState => size_of::<ArmStateV1>(),
            Self::ArmStatus => size_of::<ArmStatusV2>(),
            Self::TaskStatus => size_of::<TaskStatusV2>(),
            Self::CameraFrame => size_of::<CameraFrameV1>(),
            Self::VisionBlocks | Self::SimTruth => size_of::<BlockDetectionsV1>(),
        }
    }

    /// The service's QoS.
    pub const fn qos(self) -> Qos {
        match self {
            Self::ArmState => services::ARM_STATE_QOS,
            Self::ArmStatus => services::ARM_STATUS_QOS,
            Self::TaskStatus => services::TASK_STATUS_QOS,
            Self::CameraFrame => services::CAMERA_FRAME_QOS,
            Self::VisionBlocks => services::VISION_BLOCKS_QOS,
            Self::SimTruth => services::SIM_TRUTH_QOS,
        }
    }

    /// The raw channel's topic: `/raw/` and the service.
    pub fn topic(self) -> String {
        format!("/raw/{}", self.service())
    }

    /// The kind whose service is `service`.
    pub fn of_service(service: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|k| k.service() == service)
    }

    /// Checks `bytes` as one message of this kind without keeping the sample.
    pub fn check_bytes(self, bytes: &[u8]) -> Result<(), RawError> {
        fn check<T: RawSample>(bytes: &[u8], type_name: &'static str) -> Result<(), RawError> {
            if bytes.len() != size_of::<T>() {
                return Err(RawError::Size {
                    type_name,
                    len_bytes: bytes.len(),
                    size_bytes: size_of::<T>(),
                });
            }
            let mut slot = Box::<T>::new_uninit();
            fill_from(bytes, &mut slot, type_name).map(|_| ())
        }
        let name = self.type_name();
        match self {
            Self::ArmState => check::<ArmStateV1>(bytes, name),
            Self::ArmStatus => check::<ArmStatusV2>(bytes, name),
            Self::TaskStatus => check::<TaskStatusV2>(bytes, name),
            Self::CameraFrame => check::<CameraFrameV1>(bytes, name),
            Self::VisionBlocks | Self::SimTruth => check::<BlockDetectionsV1>(bytes, name),
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;
    use shared_types::{BlockColor, BlockV1, FrameSource};

    #[test]
    fn kinds_match_the_services_table_and_their_type_names() {
        assert_eq!(RawKind::ArmState.type_name(), "rexarm::ArmStateV1");
        assert_eq!(RawKind::SimTruth.type_name(), "rexarm::BlockDetectionsV1");
        assert_eq!(RawKind::CameraFrame.size_bytes(), 1_536_032);
        for k in RawKind::ALL {
            assert_eq!(RawKind::of_service(k.service()), Some(k));
            assert_ne!(k.type_name(), "?");
        }
        assert_eq!(RawKind::of_service("arm/command"), None);
        assert_eq!(RawKind::VisionBlocks.topic(), "/raw/vision/blocks");
    }

    #[test]
    fn a_sample_roundtrips_through_its_bytes() {
        let mut s = ArmStateV1 {
            seq: 7,
            stamp_ns: 123_456_789,
            plan_id: 3,
            pump_on: 1,
            ..ArmStateV1::default()
        };
        s.position_rad = [0.1, -0.2, 0.3, -0.4, 0.5, -0.6];
        let bytes = bytes_of(&s).to_vec();
        assert_eq!(bytes.len(), 296);
        assert_eq!(&bytes[..8], &7u64.to_le_bytes());
        let mut slot = core::mem::MaybeUninit::uninit();
        let back = fill_from::<ArmStateV1>(&bytes, &mut slot, "rexarm::ArmStateV1").unwrap();
        assert_eq!(*back, s);

        let mut d = BlockDetectionsV1::default();
        d.push_block(BlockV1 {
            color: BlockColor::Green.code(),
            layer: 2,
            confidence: 0.5,
            ..BlockV1::default()
        })
        .unwrap();
        RawKind::VisionBlocks.check_bytes(bytes_of(&d)).unwrap();
        let frame = CameraFrameV1::new_boxed(1, 2, FrameSource::VirtualCell);
        RawKind::CameraFrame.check_bytes(bytes_of(&*frame)).unwrap();
    }

    #[test]
    fn a_wrong_size_or_a_bad_field_is_refused() {
        let s = ArmStateV1::default();
        let bytes = bytes_of(&s);
        let e = RawKind::ArmState.check_bytes(&bytes[..295]).unwrap_err();
        assert_eq!(e.to_string(), "295 bytes, but rexarm::ArmStateV1 is 296");
        let mut bad = bytes.to_vec();
        bad.push(0);
        assert!(matches!(
            RawKind::ArmState.check_bytes(&bad),
            Err(RawError::Size { len_bytes: 297, .. })
        ));
        let bad_mode = ArmStateV1 {
            mode: 200,
            ..ArmStateV1::default()
        };
        let e = RawKind::ArmState
            .check_bytes(bytes_of(&bad_mode))
            .unwrap_err();
        assert!(matches!(e, RawError::Invalid { .. }), "{e}");
        assert!(e.to_string().contains("ArmStateV1.mode"), "{e}");
        let d = BlockDetectionsV1 {
            count: 65,
            ..BlockDetectionsV1::default()
        };
        assert!(RawKind::SimTruth.check_bytes(bytes_of(&d)).is_err());
    }
}
