//! The `virtual` source: the virtual cell's rendered Kinect on `sim/kinect`, republished as a
//! real Kinect would be.

use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use shared_types::services::{self, ServiceNames};
use shared_types::{CameraFrameV1, FrameSource};

use crate::source::{Fill, FrameMeta, Pace, Source, SourceError};

/// Poll period of the subscriber, ns: frames are republished within about this of arriving.
pub const POLL_NS: u64 = 1_000_000;

/// Subscribes `sim/kinect` and copies each new frame into the caller's (loaned) frame.
#[derive(Debug)]
pub struct VirtualSource {
    service: String,
    subscriber: Subscriber<ipc::Service, CameraFrameV1, ()>,
}

impl VirtualSource {
    /// Opens (or creates, if the virtual cell is not up yet) `sim/kinect` under `names` on
    /// `node` and subscribes to it.
    pub fn open(node: &Node<ipc::Service>, names: &ServiceNames) -> Result<Self, SourceError> {
        let name = names.sim_kinect();
        let service_name = name.as_str().to_owned();
        let ipc_error = |what: &'static str, reason: String| SourceError::Ipc {
            what,
            service: service_name.clone(),
            reason,
        };
        let qos = services::SIM_KINECT_QOS;
        let service = qos
            .apply(
                node.service_builder(name)
                    .publish_subscribe::<CameraFrameV1>(),
            )
            .open_or_create()
            .map_err(|e| ipc_error("open service", format!("{e:?}")))?;
        let subscriber = qos
            .apply_subscriber(service.subscriber_builder())
            .create()
            .map_err(|e| ipc_error("create subscriber", format!("{e:?}")))?;
        Ok(Self {
            service: service_name,
            subscriber,
        })
    }
}

impl Source for VirtualSource {
    fn name(&self) -> &'static str {
        "virtual"
    }

    fn frame_source(&self) -> FrameSource {
        FrameSource::VirtualCell
    }

    fn pace(&self) -> Pace {
        Pace::Source { poll_ns: POLL_NS }
    }

    fn fill(&mut self, frame: &mut CameraFrameV1) -> Result<Fill, SourceError> {
        let received = self.subscriber.receive().map_err(|e| SourceError::Ipc {
            what: "receive",
            service: self.service.clone(),
            reason: format!("{e:?}"),
        })?;
        let Some(sample) = received else {
            return Ok(Fill::NotYet);
        };
        let upstream: &CameraFrameV1 = &sample;
        upstream
            .validate()
            .map_err(|reason| SourceError::BadUpstreamFrame {
                service: self.service.clone(),
                seq: upstream.seq,
                reason,
            })?;
        frame.rgb.copy_from_slice(&upstream.rgb);
        frame.depth_raw.copy_from_slice(&upstream.depth_raw);
        Ok(Fill::Frame(FrameMeta {
            capture_ns: Some(upstream.stamp_ns),
            upstream_seq: Some(upstream.seq),
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_on_sim_kinect_are_copied_with_their_stamp_and_seq() {
        let names = ServiceNames::isolated("camera-virtual-unit").expect("names");
        let node = proc_shell::node().expect("node");
        let mut source = VirtualSource::open(&node, &names).expect("opens");
        let qos = services::SIM_KINECT_QOS;
        let service = qos
            .apply(
                node.service_builder(names.sim_kinect())
                    .publish_subscribe::<CameraFrameV1>(),
            )
            .open_or_create()
            .expect("service");
        let publisher = qos
            .apply_publisher(service.publisher_builder())
            .create()
            .expect("pub");
        let mut frame = CameraFrameV1::new_boxed(0, 0, FrameSource::VirtualCell);
        assert_eq!(source.pace(), Pace::Source { poll_ns: POLL_NS });
        assert!(matches!(source.fill(&mut frame), Ok(Fill::NotYet)));

        let uninit = publisher.loan_uninit().expect("loan");
        let mut sample = CameraFrameV1::init_sample(uninit, 41, 123_456, FrameSource::VirtualCell);
        sample.rgb[..3].copy_from_slice(&[1, 2, 3]);
        sample.depth_raw[FRAME_PIXELS_LAST] = 720;
        sample.send().expect("send");

        let fill = source.fill(&mut frame).expect("fills");
        assert_eq!(
            fill,
            Fill::Frame(FrameMeta {
                capture_ns: Some(123_456),
                upstream_seq: Some(41)
            })
        );
        assert_eq!(frame.rgb_at(0, 0), Some([1, 2, 3]));
        assert_eq!(frame.depth_raw[FRAME_PIXELS_LAST], 720);
        assert_eq!(frame.depth_raw[0], shared_types::DEPTH_NO_DATA);
        assert!(
            matches!(source.fill(&mut frame), Ok(Fill::NotYet)),
            "each frame once"
        );

        // A malformed frame (bad geometry) is refused, naming its seq.
        let uninit = publisher.loan_uninit().expect("loan");
        let mut sample = CameraFrameV1::init_sample(uninit, 42, 0, FrameSource::VirtualCell);
        sample.width = 320;
        sample.send().expect("send");
        let e = source.fill(&mut frame).unwrap_err();
        assert!(
            matches!(e, SourceError::BadUpstreamFrame { seq: 42, .. }),
            "{e}"
        );
    }

    const FRAME_PIXELS_LAST: usize = shared_types::FRAME_PIXELS - 1;
}
